<?xml version="1.0"?>
<!--
  FANUC M-900iA/260L, kinematics and limits only (no meshes).

  Joint origins, axes and tool0 follow ros-industrial/fanuc @ 8fee5e30,
  fanuc_m900ia_support/urdf/m900ia260l_macro.xacro (metres, radians):
  J1 z 0.950 above base_link; J2 x 0.370; J3 z 1.050; J4 z 0.200; J5 x 1.705;
  flange x 0.270.  Axes +z, +y, -y, -x, -y, -x, which build FANUC's own joint
  signs into the model.  At zero the upper arm is vertical, the forearm
  horizontal and the flange at (2.345, 0, 2.200) in base_link.

  joint_3 here is the URDF (link-relative) angle: J3_urdf = J3_fanuc + J2_fanuc
  (FANUC's J2/J3 linkage, fanuc_driver linkage_transform with J23_factor 1).
  Its limits below are wide (the coupled range spanned by the published J2 and
  J3 limits); gluekit checks the published limits in FANUC terms
  (robots/models.py).

  Frames: "base" = FANUC world frame (on the J1 axis at J2 height);
  "tool0" = the faceplate frame (z out of the flange, x up at zero);
  "flange" = link_6 orientation (x out of the flange).
  Collision: simple cylinders per link, metres.
-->
<robot name="fanuc_m900ia_260l">
  <link name="base_link">
    <collision><origin xyz="0 0 0.35" rpy="0 0 0"/><geometry><cylinder radius="0.45" length="0.70"/></geometry></collision>
  </link>
  <link name="link_1">
    <collision><origin xyz="0.2 0 0.75" rpy="0 0 0"/><geometry><cylinder radius="0.40" length="0.50"/></geometry></collision>
  </link>
  <link name="link_2">
    <collision><origin xyz="0 0 0.525" rpy="0 0 0"/><geometry><cylinder radius="0.22" length="1.05"/></geometry></collision>
  </link>
  <link name="link_3">
    <collision><origin xyz="0.45 0 0.2" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.25" length="1.00"/></geometry></collision>
  </link>
  <link name="link_4">
    <collision><origin xyz="0.95 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.14" length="1.30"/></geometry></collision>
  </link>
  <link name="link_5">
    <collision><origin xyz="0.10 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.13" length="0.30"/></geometry></collision>
  </link>
  <link name="link_6"/>
  <link name="base"/>
  <link name="flange"/>
  <link name="tool0"/>

  <joint name="base_link-base" type="fixed">
    <origin xyz="0 0 0.950" rpy="0 0 0"/>
    <parent link="base_link"/><child link="base"/>
  </joint>
  <joint name="joint_1" type="revolute">
    <origin xyz="0 0 0.950" rpy="0 0 0"/>
    <parent link="base_link"/><child link="link_1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1415926535897931" upper="3.1415926535897931" effort="0" velocity="1.7453292519943295"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <origin xyz="0.370 0 0" rpy="0 0 0"/>
    <parent link="link_1"/><child link="link_2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.3089969389957472" upper="1.3089969389957472" effort="0" velocity="1.8325957145940461"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <origin xyz="0 0 1.050" rpy="0 0 0"/>
    <parent link="link_2"/><child link="link_3"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.4260813216648690" upper="2.8797932657906435" effort="0" velocity="1.6580627893946132"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <origin xyz="0 0 0.200" rpy="0 0 0"/>
    <parent link="link_3"/><child link="link_4"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.2831853071795862" upper="6.2831853071795862" effort="0" velocity="2.0943951023931953"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <origin xyz="1.705 0 0" rpy="0 0 0"/>
    <parent link="link_4"/><child link="link_5"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.1816615649929116" upper="2.1816615649929116" effort="0" velocity="2.0943951023931953"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <origin xyz="0.270 0 0" rpy="0 0 0"/>
    <parent link="link_5"/><child link="link_6"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.2831853071795862" upper="6.2831853071795862" effort="0" velocity="3.4906585039886591"/>
  </joint>
  <joint name="link_6-flange" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_6"/><child link="flange"/>
  </joint>
  <joint name="link_6-tool0" type="fixed">
    <origin xyz="0 0 0" rpy="3.1415926535897931 -1.5707963267948966 0"/>
    <parent link="link_6"/><child link="tool0"/>
  </joint>
</robot>
