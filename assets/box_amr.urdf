<?xml version="1.0"?>
<!-- A box-shaped autonomous mobile robot (AMR): a 0.60 x 0.40 m body (length along x, the driving
     direction), 0.30 m high from z 0.01 to 0.31 m (1 cm of ground clearance), with a lidar mast on
     top: a cylinder of radius 0.04 m and 0.16 m long, its axis 0.15 m ahead of the body centre, from
     z 0.31 to 0.47 m. Floor at z = 0, body centre
     at the origin. Written for this project (our own work, no third-party source), under the
     project's licence. No meshes: every collision is a box or a cylinder. It is the shape-estimation
     robot: its footprint is not round, so the tracker's orientation is observable from its outline. -->
<robot name="box_amr">
  <link name="base_footprint"/>
  <link name="base_link">
    <collision name="body">
      <origin xyz="0 0 0.16" rpy="0 0 0"/>
      <geometry><box size="0.60 0.40 0.30"/></geometry>
    </collision>
  </link>
  <link name="mast_link">
    <collision name="mast">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.16"/></geometry>
    </collision>
  </link>
  <joint name="base_joint" type="fixed">
    <parent link="base_footprint"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="mast_joint" type="fixed">
    <parent link="base_link"/>
    <child link="mast_link"/>
    <origin xyz="0.15 0 0.39" rpy="0 0 0"/>
  </joint>
</robot>
