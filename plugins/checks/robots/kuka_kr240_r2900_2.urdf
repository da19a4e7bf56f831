<?xml version="1.0"?>
<!--
  KUKA KR 240 R2900-2, kinematics and limits only (no meshes).

  Dimensions from kroshu/kuka_robot_descriptions @ 7766e92a (Apache-2.0),
  kuka_quantec_support/urdf/kr240_r2900_2_macro.xacro and config/kr240_r2900_2_joint_limits.yaml,
  re-expressed in the ROS-Industrial kuka_experimental layout (metres):
  A2 axis 0.645 above and 0.330 in front of A1; upper arm 1.350;
  forearm offset 0.115 and A3 to wrist centre 1.220; wrist centre to flange 0.240.
  Axes -z, +y, +y, -x, +y, -x, so the controller's axis values (degrees to
  radians, no offsets) go straight in: A2 = 0 is the upper arm horizontal,
  home (0, -90, 90, 0, 0, 0) puts the flange at (1.790, 0, 2.110).
  Joint speeds (deg/s) 103, 94, 100, 170, 129, 206.
  Frames: "base_link" = $ROBROOT; "flange" = KUKA's FLANGE frame (x out of the
  flange, aligned with base_link at home); "tool0" = ROS-I tool0 (z out).
  Collision: simple cylinders per link, metres.
-->
<robot name="kr240_r2900_2">
  <link name="base_link">
    <collision><origin xyz="0 0 0.25" rpy="0 0 0"/><geometry><cylinder radius="0.45" length="0.50"/></geometry></collision>
  </link>
  <link name="link_1">
    <collision><origin xyz="0.15 0 0.55" rpy="0 0 0"/><geometry><cylinder radius="0.35" length="0.40"/></geometry></collision>
  </link>
  <link name="link_2">
    <collision><origin xyz="0.6750 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.20" length="1.350"/></geometry></collision>
  </link>
  <link name="link_3">
    <collision><origin xyz="0.55 0 0.115" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.18" length="1.10"/></geometry></collision>
  </link>
  <link name="link_4"/>
  <link name="link_5">
    <collision><origin xyz="0.05 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.12" length="0.25"/></geometry></collision>
  </link>
  <link name="link_6"/>
  <link name="flange"/>
  <link name="tool0"/>

  <joint name="joint_a1" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/><child link="link_1"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.2288591161895095" upper="3.2288591161895095" effort="0" velocity="1.7976891295541595"/>
  </joint>
  <joint name="joint_a2" type="revolute">
    <origin xyz="0.330 0 0.645" rpy="0 0 0"/>
    <parent link="link_1"/><child link="link_2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.443460952792061" upper="-0.08726646259971647" effort="0" velocity="1.6406094968746698"/>
  </joint>
  <joint name="joint_a3" type="revolute">
    <origin xyz="1.350 0 0" rpy="0 0 0"/>
    <parent link="link_2"/><child link="link_3"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951023931953" upper="2.9321531433504737" effort="0" velocity="1.7453292519943295"/>
  </joint>
  <joint name="joint_a4" type="revolute">
    <origin xyz="1.220 0 0.115" rpy="0 0 0"/>
    <parent link="link_3"/><child link="link_4"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.1086523819801535" upper="6.1086523819801535" effort="0" velocity="2.9670597283903604"/>
  </joint>
  <joint name="joint_a5" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_4"/><child link="link_5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.138028333693054" upper="2.138028333693054" effort="0" velocity="2.251474735072685"/>
  </joint>
  <joint name="joint_a6" type="revolute">
    <origin xyz="0.240 0 0" rpy="0 0 0"/>
    <parent link="link_5"/><child link="link_6"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.1086523819801535" upper="6.1086523819801535" effort="0" velocity="3.595378259108319"/>
  </joint>
  <joint name="link_6-flange" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_6"/><child link="flange"/>
  </joint>
  <joint name="link_6-tool0" type="fixed">
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
    <parent link="link_6"/><child link="tool0"/>
  </joint>
</robot>
