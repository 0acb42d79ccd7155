<?xml version="1.0"?>
<!--
  KUKA KR 270 R2700 ultra - kinematics and limits for stiffmill.
  Written from the dimensions in shared/reference/robot-kr270.md (KUKA datasheet 0000-181-028 as cited
  by ROS-Industrial kuka_experimental #220/#259):
    c1 = 675 mm (floor to A2), a1 = 350 mm (A1 to A2), c2 = 1150 mm (A2 to A3), a2 = 41 mm (A4 axis below A3),
    c3 = 1200 mm (A3 to wrist centre), c4 = 240 mm (wrist centre to flange), b = 0.
  Conventions: joint values equal the controller values A1..A6 (rad here); all zeros = arm stretched
  horizontally along +x. Every link frame is parallel to base_link at all-zero joint values; its origin is
  the point of the joint axis named in the comment. A1, A4, A6 turn about -z, -x, -x; A2, A3, A5 about +y.
  tool0 = KUKA $FLANGE (z out of the flange).
  Inertial data are not carried here: stiffmill takes the link masses and centres of mass from the
  resource's mass table (paper Table A1), which states its own frame convention.
-->
<robot name="kuka_kr270_r2700_ultra">
  <link name="base_link"/>
  <link name="link_1"/>
  <link name="link_2"/>
  <link name="link_3"/>
  <link name="link_4"/>
  <link name="link_5"/>
  <link name="link_6"/>
  <link name="tool0"/>

  <!-- origin of link_1: on the A1 axis at the height of A2 -->
  <joint name="joint_a1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.675" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.228859" upper="3.228859" effort="0" velocity="1.832596"/>
  </joint>
  <!-- origin of link_2: on the A2 axis -->
  <joint name="joint_a2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.350 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.443461" upper="-0.087266" effort="0" velocity="1.762783"/>
  </joint>
  <!-- origin of link_3: on the A3 axis -->
  <joint name="joint_a3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="1.150 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094395" upper="2.705260" effort="0" velocity="1.867502"/>
  </joint>
  <!-- origin of link_4: on the A4 axis, at the foot of the perpendicular from A3 (41 mm below it) -->
  <joint name="joint_a4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 -0.041" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.108652" upper="6.108652" effort="0" velocity="2.129302"/>
  </joint>
  <!-- origin of link_5: the wrist centre -->
  <joint name="joint_a5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="1.200 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.138028" upper="2.138028" effort="0" velocity="1.972222"/>
  </joint>
  <!-- origin of link_6: the flange centre -->
  <joint name="joint_a6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.240 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.108652" upper="6.108652" effort="0" velocity="3.054326"/>
  </joint>
  <joint name="joint_a6-tool0" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
</robot>
