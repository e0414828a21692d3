<?xml version="1.0"?>
<!-- ABB IRB 120 for rthshil. Kinematics, limits and link masses: ros-industrial abb abb_irb120_support (irb120_3_58). Inertias are rthshil's approximation (each link a solid rod from its joint to the next), not the source's full tensors. -->
<robot name="abb_irb120">
  <link name="base_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.1000" rpy="0 0 0"/>
      <mass value="6.215"/>
      <inertia ixx="0.0828667" ixy="0" ixz="0" iyy="0.0828667" iyz="0" izz="0.1243"/>
    </inertial>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="0.0000 0.0000 0.1450" rpy="0 0 0"/>
      <mass value="3.067"/>
      <inertia ixx="0.0242549" ixy="0" ixz="0" iyy="0.0242549" iyz="0" izz="0.0055206"/>
    </inertial>
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.879790" upper="2.879790" velocity="4.36332" effort="100"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0.0000 0.0000 0.1350" rpy="0 0 0"/>
      <mass value="3.909"/>
      <inertia ixx="0.0261903" ixy="0" ixz="0" iyy="0.0261903" iyz="0" izz="0.00488625"/>
    </inertial>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 0.29" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.919860" upper="1.919860" velocity="4.36332" effort="100"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0350" rpy="0 0 0"/>
      <mass value="2.944"/>
      <inertia ixx="0.00304213" ixy="0" ixz="0" iyy="0.00304213" iyz="0" izz="0.00368"/>
    </inertial>
  </link>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0.27" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.919860" upper="1.221730" velocity="4.36332" effort="100"/>
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="0.1510 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="1.328"/>
      <inertia ixx="0.0010624" ixy="0" ixz="0" iyy="0.0106244" iyz="0" izz="0.0106244"/>
    </inertial>
  </link>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.07" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.792530" upper="2.792530" velocity="5.58505" effort="100"/>
  </joint>
  <link name="link_5">
    <inertial>
      <origin xyz="0.0360 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.546"/>
      <inertia ixx="0.0002457" ixy="0" ixz="0" iyy="0.000358722" iyz="0" izz="0.000358722"/>
    </inertial>
  </link>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.302 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094395" upper="2.094395" velocity="5.58505" effort="100"/>
  </joint>
  <link name="link_6">
    <inertial>
      <origin xyz="0.0050 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.137"/>
      <inertia ixx="2.74e-05" ixy="0" ixz="0" iyy="1.48417e-05" iyz="0" izz="1.48417e-05"/>
    </inertial>
  </link>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.072 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.981320" upper="6.981320" velocity="7.33038" effort="100"/>
  </joint>
  <link name="tool0"/>
  <joint name="link_6-tool0" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.5707963268 0"/>
  </joint>
</robot>
