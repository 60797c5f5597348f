<?xml version="1.0"?>
<!--
  PA-10-like 7-DOF arm for the avs simulation (avs_cli.sim.world).

  Kinematics and limits follow the published Mitsubishi Heavy Industries PA10-7C
  specification sheet (PA10 "Portable General-Purpose Intelligent Arm", 7-axis model
  PA10-7C):
    base mounting surface to shoulder (S2 axis)  0.317 m
    upper arm (S2 axis to E1 axis)               0.450 m
    forearm   (E1 axis to W1 axis)               0.480 m
    wrist     (W1 axis to tool flange)           0.070 m
    joint ranges   S1 +-177 deg, S2 +-91 deg, S3 +-174 deg, E1 +-137 deg,
                   E2 +-255 deg, W1 +-165 deg, W2 +-360 deg (here +-2 pi rad)
    max speeds     S1, S2 1 rad/s (57 deg/s); S3, E1 2 rad/s (114 deg/s);
                   E2, W1, W2 2 pi rad/s (360 deg/s)
  Joint limits are the spec degrees converted to radians (rounded to 1e-6 rad).

  APPROXIMATE (not from the spec, chosen to be plausible for a ~40 kg arm with a 10 kg
  payload rating): link masses, inertias (solid cylinders), link radii and visuals, and the
  effort limits (232 / 232 / 100 / 100 / 14.5 / 14.5 / 14.5 N m: the right order for the
  PA-10's harmonic drives and several times the gravity load of these links).
  The position of S3 and E2 along their own axes is kinematically irrelevant; they are placed at the S2 and E1
  axes (spherical shoulder, coincident elbow axes), W2 at the W1 axis.

  Conventions: all joints 0 -> the arm points straight up (+z). Pitch joints S2, E1, W1
  turn about +y, so a positive angle tilts the arm toward +x: S2 20, E1 40, W1 30 deg
  make the tool z axis horizontal along world +x. The tool frame is the "flange" link;
  the camera (optical axis = tool z) is mounted in code at CameraConfig.offset_m along
  tool z, so the offset stays a scenario parameter.
-->
<robot name="pa10">
  <material name="arm_grey"><color rgba="0.55 0.57 0.6 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.1585"/>
      <mass value="10.0"/>
      <inertia ixx="0.10874" ixy="0" ixz="0" iyy="0.10874" iyz="0" izz="0.05000"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1585"/>
      <geometry><cylinder radius="0.1" length="0.317"/></geometry>
      <material name="arm_grey"/>
    </visual>
  </link>
  <link name="S1_link">
    <inertial>
      <origin xyz="0 0 0.0000"/>
      <mass value="9.0"/>
      <inertia ixx="0.02573" ixy="0" ixz="0" iyy="0.02573" iyz="0" izz="0.03645"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0000"/>
      <geometry><cylinder radius="0.09" length="0.1"/></geometry>
      <material name="arm_grey"/>
    </visual>
  </link>
  <link name="S2_link">
    <inertial>
      <origin xyz="0 0 0.0600"/>
      <mass value="3.0"/>
      <inertia ixx="0.00840" ixy="0" ixz="0" iyy="0.00840" iyz="0" izz="0.00960"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0600"/>
      <geometry><cylinder radius="0.08" length="0.12"/></geometry>
      <material name="arm_grey"/>
    </visual>
  </link>
  <link name="S3_link">
    <inertial>
      <origin xyz="0 0 0.2250"/>
      <mass value="8.0"/>
      <inertia ixx="0.14480" ixy="0" ixz="0" iyy="0.14480" iyz="0" izz="0.01960"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.2250"/>
      <geometry><cylinder radius="0.07" length="0.45"/></geometry>
      <material name="arm_grey"/>
    </visual>
  </link>
  <link name="E1_link">
    <inertial>
      <origin xyz="0 0 0.0000"/>
      <mass value="2.5"/>
      <inertia ixx="0.00515" ixy="0" ixz="0" iyy="0.00515" iyz="0" izz="0.00613"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0000"/>
      <geometry><cylinder radius="0.07" length="0.1"/></geometry>
      <material name="arm_grey"/>
    </visual>
  </link>
  <link name="E2_link">
    <inertial>
      <origin xyz="0 0 0.2400"/>
      <mass value="4.0"/>
      <inertia ixx="0.08040" ixy="0" ixz="0" iyy="0.08040" iyz="0" izz="0.00720"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.2400"/>
      <geometry><cylinder radius="0.06" length="0.48"/></geometry>
      <material name="arm_grey"/>
    </visual>
  </link>
  <link name="W1_link">
    <inertial>
      <origin xyz="0 0 0.0000"/>
      <mass value="1.5"/>
      <inertia ixx="0.00174" ixy="0" ixz="0" iyy="0.00174" iyz="0" izz="0.00188"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0000"/>
      <geometry><cylinder radius="0.05" length="0.08"/></geometry>
      <material name="arm_grey"/>
    </visual>
  </link>
  <link name="W2_link">
    <inertial>
      <origin xyz="0 0 0.0350"/>
      <mass value="0.5"/>
      <inertia ixx="0.00040" ixy="0" ixz="0" iyy="0.00040" iyz="0" izz="0.00040"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0350"/>
      <geometry><cylinder radius="0.04" length="0.07"/></geometry>
      <material name="arm_grey"/>
    </visual>
  </link>

  <joint name="S1" type="revolute">
    <parent link="base_link"/>
    <child link="S1_link"/>
    <origin xyz="0 0 0.317" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.089233" upper="3.089233" effort="232" velocity="1.0"/>
  </joint>
  <joint name="S2" type="revolute">
    <parent link="S1_link"/>
    <child link="S2_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.58825" upper="1.58825" effort="232" velocity="1.0"/>
  </joint>
  <joint name="S3" type="revolute">
    <parent link="S2_link"/>
    <child link="S3_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.036873" upper="3.036873" effort="100" velocity="2.0"/>
  </joint>
  <joint name="E1" type="revolute">
    <parent link="S3_link"/>
    <child link="E1_link"/>
    <origin xyz="0 0 0.450" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.391101" upper="2.391101" effort="100" velocity="2.0"/>
  </joint>
  <joint name="E2" type="revolute">
    <parent link="E1_link"/>
    <child link="E2_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.45059" upper="4.45059" effort="14.5" velocity="6.283185"/>
  </joint>
  <joint name="W1" type="revolute">
    <parent link="E2_link"/>
    <child link="W1_link"/>
    <origin xyz="0 0 0.480" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.879793" upper="2.879793" effort="14.5" velocity="6.283185"/>
  </joint>
  <joint name="W2" type="revolute">
    <parent link="W1_link"/>
    <child link="W2_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="14.5" velocity="6.283185"/>
  </joint>
  <link name="flange">
    <!-- tool frame; carries the camera body (0.2 kg, approximate) -->
    <inertial>
      <origin xyz="0 0 0.03"/>
      <mass value="0.2"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="flange_fixed" type="fixed">
    <parent link="W2_link"/>
    <child link="flange"/>
    <origin xyz="0 0 0.070" rpy="0 0 0"/>
  </joint>
</robot>
