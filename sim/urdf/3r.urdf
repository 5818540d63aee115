<?xml version="1.0"?>
<!-- Generated for isl_ros; numbers and sources: sim/README.md.
  Simplified human right arm: shoulder flexion (about -y), shoulder abduction (about -x),
  elbow flexion (about -y). Body frame x forward, y left, z up; q = 0 hangs straight down.
-->
<robot name="isl_3r">
  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
  <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
  <link name="base">
    <inertial><origin xyz="0 0 0"/><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><box size="0.08 0.08 0.08"/></geometry><material name="grey"/></visual>
  </link>
  <joint name="shoulder_flexion" type="revolute">
    <parent link="base"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.047198" upper="3.141593" effort="40" velocity="6"/>
    <dynamics damping="1" friction="0"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="8e-06" iyy="8e-06" izz="8e-06" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="shoulder_abduction" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.523599" upper="2.967060" effort="40" velocity="6"/>
    <dynamics damping="0.8" friction="0"/>
  </joint>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 -0.1308" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0160125" iyy="0.0160125" izz="0.002025" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.3"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.3"/></geometry>
    </collision>
  </link>
  <joint name="elbow_flexion" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.000000" upper="2.530727" effort="30" velocity="8"/>
    <dynamics damping="0.18" friction="0"/>
  </joint>
  <link name="forearm">
    <inertial>
      <origin xyz="0 0 -0.17" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0157719" iyy="0.0157719" izz="0.00091875" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.35"/></geometry>
      <material name="orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.175" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.35"/></geometry>
    </collision>
  </link>
  <joint name="hand_joint" type="fixed">
    <parent link="forearm"/>
    <child link="hand"/>
    <origin xyz="0 0 -0.35" rpy="0 0 0"/>
  </joint>
  <link name="hand">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
</robot>
