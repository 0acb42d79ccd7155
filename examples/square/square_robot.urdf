<?xml version='1.0' encoding='UTF-8'?>
<robot name="KUKA KR 270 R2700 ultra">
  <link name="base_link"/>
  <link name="link_1"/>
  <link name="link_2"/>
  <link name="link_3"/>
  <link name="link_4"/>
  <link name="link_5"/>
  <link name="link_6"/>
  <link name="tool0"/>
  <joint name="joint_a1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0.0 0.0 0.675" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 -1.0"/>
    <limit lower="-3.228859" upper="3.228859" effort="0" velocity="1.832596"/>
  </joint>
  <joint name="joint_a2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.35 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-2.443461" upper="-0.087266" effort="0" velocity="1.762783"/>
  </joint>
  <joint name="joint_a3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="1.15 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-2.094395" upper="2.70526" effort="0" velocity="1.867502"/>
  </joint>
  <joint name="joint_a4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.0 0.0 -0.041" rpy="0.0 -0.0 0.0"/>
    <axis xyz="-1.0 0.0 0.0"/>
    <limit lower="-6.108652" upper="6.108652" effort="0" velocity="2.129302"/>
  </joint>
  <joint name="joint_a5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="1.2 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit lower="-2.138028" upper="2.138028" effort="0" velocity="1.972222"/>
  </joint>
  <joint name="joint_a6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.24 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="-1.0 0.0 0.0"/>
    <limit lower="-6.108652" upper="6.108652" effort="0" velocity="3.054326"/>
  </joint>
  <joint name="joint_a6-tool0" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 1.5707963267948966 -0.0"/>
  </joint>
</robot>
