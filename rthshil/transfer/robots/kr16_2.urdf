<?xml version="1.0"?>
<!-- KUKA KR 16-2 for rthshil. Kinematics: ros-industrial kuka_experimental kuka_kr16_support (kr16_2). Masses: KUKA's own figures for the KR 16 R1610-2 (kuka_robot_descriptions), marked NOT VALIDATED by KUKA; wrist links about 0 (1 g here; the model adds armature 0.01 kg m^2 on A5 and A6). Centres of mass and inertias are rthshil's approximation: each link a solid rod (radius as given) from its joint to the next joint. Good enough for the PD and computed-torque motion models, not for identification. -->
<robot name="kuka_kr16_2">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.1000" rpy="0 0 0"/>
      <mass value="150.0"/>
      <inertia ixx="2" ixy="0" ixz="0" iyy="2" iyz="0" izz="3"/>
    </inertial>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="0.1300 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="84.207"/>
      <inertia ixx="2.63147" ixy="0" ixz="0" iyy="1.7901" iyz="0" izz="1.7901"/>
    </inertial>
  </link>
  <joint name="a1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.675" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.228859" upper="3.228859" velocity="3.49000" effort="1844"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0.3400 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="55.581"/>
      <inertia ixx="0.400183" ixy="0" ixz="0" iyy="2.34181" iyz="0" izz="2.34181"/>
    </inertial>
  </link>
  <joint name="a2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.26 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.705260" upper="0.610865" velocity="3.05000" effort="1635"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="0.3350 0.0000 -0.0175" rpy="0 0 0"/>
      <mass value="35.648"/>
      <inertia ixx="0.181637" ixy="0" ixz="0.0650193" iyy="1.42629" iyz="0" izz="1.42289"/>
    </inertial>
  </link>
  <joint name="a3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.68 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.268928" upper="2.687807" velocity="3.32000" effort="814"/>
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="14.628"/>
      <inertia ixx="0.0468096" ixy="0" ixz="0" iyy="0.0546112" iyz="0" izz="0.0546112"/>
    </inertial>
  </link>
  <joint name="a4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.67 0 -0.035" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.108652" upper="6.108652" velocity="7.50000" effort="252"/>
  </joint>
  <link name="link_5">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="8e-07" ixy="0" ixz="0" iyy="9.33333e-07" iyz="0" izz="9.33333e-07"/>
    </inertial>
  </link>
  <joint name="a5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.268928" upper="2.268928" velocity="7.50000" effort="241"/>
  </joint>
  <link name="link_6">
    <inertial>
      <origin xyz="0.0790 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="8e-07" ixy="0" ixz="0" iyy="2.48033e-06" iyz="0" izz="2.48033e-06"/>
    </inertial>
  </link>
  <joint name="a6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.108652" upper="6.108652" velocity="11.00000" effort="106"/>
  </joint>
  <link name="tool0"/>
  <joint name="link_6-tool0" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0.158 0 0" rpy="0 1.5707963268 0"/>
  </joint>
</robot>
