<?xml version="1.0"?>
<!--
  The planar 2R arm of De Luca and Mattone (ICRA 2005), Section V, footnote 2.
  The arm moves in the x-z plane; gravity is -z. Joint axes are -y so that positive angles
  turn the arm from the downward vertical towards +x, as in sensorless.core.planar2r, whose
  base frame (x, y) is this file's (x, z). Link k points along -z of its frame; its centre of
  mass is at h_k. Inertias about the joint axis are the paper's I_k (about the centre of mass);
  the two other principal moments are the same I_k and 1e-9 kg m^2 (a thin rod), which do
  not enter planar motion and keep the inertia physically valid (triangle inequality).
-->
<robot name="planar_2r">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.1032" rpy="0 0 0"/>
      <mass value="0.193"/>
      <inertia ixx="0.0015" ixy="0" ixz="0" iyy="0.0015" iyz="0" izz="1e-9"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.0746" rpy="0 0 0"/>
      <geometry><cylinder radius="0.005" length="0.1492"/></geometry>
    </collision>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 -0.084" rpy="0 0 0"/>
      <mass value="0.073"/>
      <inertia ixx="1.949e-4" ixy="0" ixz="0" iyy="1.949e-4" iyz="0" izz="1e-9"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.1905" rpy="0 0 0"/>
      <geometry><cylinder radius="0.005" length="0.381"/></geometry>
    </collision>
  </link>
  <link name="tip"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.3" upper="6.3" effort="10" velocity="20"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 -0.1492" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.3" upper="6.3" effort="10" velocity="20"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0 0 -0.381" rpy="0 0 0"/>
  </joint>
</robot>
