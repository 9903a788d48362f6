<?xml version="1.0"?>
<!-- TurtleBot 4 (standard) collision model built from primitives, floor at z = 0, body centre at the
     origin. Dimensions from docs/sensors.md (the public turtlebot4 and create3 descriptions, with
     their meshes replaced by bounding cylinders). No meshes: every collision is a box or a cylinder. -->
<robot name="turtlebot4">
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
  <link name="rplidar_link">
    <collision name="rplidar">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.071 0.10 0.06"/></geometry>
    </collision>
  </link>
  <link name="oakd_link">
    <collision name="oakd">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.0225 0.097 0.03"/></geometry>
    </collision>
  </link>
  <link name="tower_link">
    <!-- four standoffs from z 0.139 to 0.344 -->
    <collision name="standoff_front_left">
      <origin xyz="0.031 0.114 0.2415" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.205"/></geometry>
    </collision>
    <collision name="standoff_front_right">
      <origin xyz="0.031 -0.114 0.2415" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.205"/></geometry>
    </collision>
    <collision name="standoff_rear_left">
      <origin xyz="-0.076 0.091 0.2415" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.205"/></geometry>
    </collision>
    <collision name="standoff_rear_right">
      <origin xyz="-0.076 -0.091 0.2415" rpy="0 0 0"/>
      <geometry><cylinder radius="0.006" length="0.205"/></geometry>
    </collision>
    <!-- sensor plate -->
    <collision name="plate">
      <origin xyz="0 0 0.3475" rpy="0 0 0"/>
      <geometry><cylinder radius="0.137" length="0.003"/></geometry>
    </collision>
  </link>
  <joint name="base_joint" type="fixed">
    <parent link="base_footprint"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="rplidar_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rplidar_link"/>
    <origin xyz="-0.04 0 0.174" rpy="0 0 0"/>
  </joint>
  <joint name="oakd_joint" type="fixed">
    <parent link="base_link"/>
    <child link="oakd_link"/>
    <origin xyz="-0.071 0 0.2385" rpy="0 0 0"/>
  </joint>
  <joint name="tower_joint" type="fixed">
    <parent link="base_link"/>
    <child link="tower_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
