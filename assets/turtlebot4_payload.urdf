<?xml version="1.0"?>
<!-- A 0.6 m tall robot: the TurtleBot 4's Create 3 base of assets/turtlebot4.urdf (bumper and body,
     top shell; floor at z = 0, body centre at the origin) carrying a 0.24 x 0.24 m payload box from the
     shell's top (z 0.147) to z 0.600 in place of the sensor tower. The box's half-diagonal (0.170 m)
     stays inside the 0.171 m footprint. No meshes: every collision is a box or a cylinder. It checks
     that the detector's limits follow the robot description (tests/robots.rs). -->
<robot name="turtlebot4_payload">
  <link name="base_footprint"/>
  <link name="base_link">
    <!-- Create 3 bumper and body -->
    <collision name="body">
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.171" length="0.09"/></geometry>
    </collision>
    <!-- Create 3 top shell -->
    <collision name="shell">
      <origin xyz="0 0 0.1205" rpy="0 0 0"/>
      <geometry><cylinder radius="0.137" length="0.053"/></geometry>
    </collision>
  </link>
  <link name="payload_link">
    <collision name="payload">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.24 0.24 0.453"/></geometry>
    </collision>
  </link>
  <joint name="base_joint" type="fixed">
    <parent link="base_footprint"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="payload_joint" type="fixed">
    <parent link="base_link"/>
    <child link="payload_link"/>
    <origin xyz="0 0 0.3735" rpy="0 0 0"/>
  </joint>
</robot>
