<?xml version="1.0"?>
<!--
  Links 2 and 3 of the Unimation PUMA 560 as a planar two-link arm in the
  vertical world x-z plane (world z up, gravity along -z), as in the paper
  "Hybrid impedance control of robot manipulators with neural networks
  compensation": m1 = 15.91 kg, m2 = 11.36 kg, l1 = l2 = 0.432 m.

  Joint axes are -y, so that a positive joint angle turns the link from +x
  towards +z (counter-clockwise as seen in the paper's Figure 5).

  Mass distribution (the paper gives none): each link is a uniform solid
  cylinder of length 0.432 m and radius 0.05 m along its local x axis, so the
  centre of mass lies at mid-length and, about the centre of mass,
    Ixx = m r^2 / 2,  Iyy = Izz = m (3 r^2 + l^2) / 12.
  These satisfy the triangle inequalities (a physically valid inertia).
  Effort limits are round numbers of the order of the PUMA 560's joint 2/3
  torques; velocity limits of the order of its joint speeds.
-->
<robot name="puma560_2dof">
  <material name="grey"><color rgba="0.6 0.6 0.65 1"/></material>
  <material name="orange"><color rgba="0.95 0.5 0.1 1"/></material>

  <link name="base_link">
    <visual>
      <geometry><cylinder radius="0.07" length="0.15"/></geometry>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="200" velocity="4.0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.216 0 0" rpy="0 0 0"/>
      <mass value="15.91"/>
      <inertia ixx="0.0198875" ixy="0" ixz="0" iyy="0.25737607" iyz="0" izz="0.25737607"/>
    </inertial>
    <visual>
      <origin xyz="0.216 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.05" length="0.432"/></geometry>
      <material name="orange"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.432 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="100" velocity="4.0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.216 0 0" rpy="0 0 0"/>
      <mass value="11.36"/>
      <inertia ixx="0.0142" ixy="0" ixz="0" iyy="0.18377072" iyz="0" izz="0.18377072"/>
    </inertial>
    <visual>
      <origin xyz="0.216 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.04" length="0.432"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.432 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tool">
    <visual>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
</robot>
