<?xml version="1.0"?>
<!--
  A 6-DOF arm with the kinematics of the Mitsubishi PA10-6C ("PA10-like"):
  base to shoulder 0.317 m, upper arm 0.450 m, forearm to wrist centre 0.480 m,
  wrist centre to flange 0.070 m, spherical wrist (E2, W1 and W2 meet at the wrist centre).
  Joint limits, masses and inertias are plausible values, not the manufacturer's data.

  Every link frame sits on the joint that moves it, with all link frames aligned at
  q = 0, where the arm points straight up (+z): the flange is 1.317 m above the base.
  Pitch joints (S2, E1, W1) turn about +y, so positive angles tip the arm toward +x;
  S1 turns about the base z axis, E2 and W2 about the arm axis.

  The camera frame is 0.05 m beyond the flange along the flange z axis: +z is the
  optical axis pointing out of the flange, +x and +y are the image axes.
  Units: m, kg, kg m^2, rad, rad/s, N m.
-->
<robot name="pa10">
  <material name="pa10_white">
    <color rgba="0.92 0.92 0.90 1"/>
  </material>
  <material name="pa10_blue">
    <color rgba="0.20 0.35 0.65 1"/>
  </material>
  <material name="pa10_dark">
    <color rgba="0.15 0.15 0.15 1"/>
  </material>

  <link name="base">
    <inertial>
      <origin xyz="0 0 0.075"/>
      <mass value="9.0"/>
      <inertia ixx="0.039375" ixy="0" ixz="0" iyy="0.039375" iyz="0" izz="0.045"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.075"/>
      <geometry>
        <cylinder radius="0.10" length="0.15"/>
      </geometry>
      <material name="pa10_blue"/>
    </visual>
  </link>

  <link name="turret">
    <inertial>
      <origin xyz="0 0 0.11"/>
      <mass value="8.0"/>
      <inertia ixx="0.058" ixy="0" ixz="0" iyy="0.058" iyz="0" izz="0.032"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0835"/>
      <geometry>
        <cylinder radius="0.08" length="0.167"/>
      </geometry>
      <material name="pa10_white"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.167" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.085" length="0.20"/>
      </geometry>
      <material name="pa10_white"/>
    </visual>
  </link>

  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 0.225"/>
      <mass value="7.0"/>
      <inertia ixx="0.1255" ixy="0" ixz="0" iyy="0.1255" iyz="0" izz="0.0148"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.225"/>
      <geometry>
        <cylinder radius="0.06" length="0.45"/>
      </geometry>
      <material name="pa10_white"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.45" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.07" length="0.16"/>
      </geometry>
      <material name="pa10_white"/>
    </visual>
  </link>

  <link name="elbow">
    <inertial>
      <origin xyz="0 0 0.09"/>
      <mass value="3.5"/>
      <inertia ixx="0.0121" ixy="0" ixz="0" iyy="0.0121" iyz="0" izz="0.0053"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.09"/>
      <geometry>
        <cylinder radius="0.055" length="0.18"/>
      </geometry>
      <material name="pa10_white"/>
    </visual>
  </link>

  <link name="forearm">
    <inertial>
      <origin xyz="0 0 0.15"/>
      <mass value="3.0"/>
      <inertia ixx="0.0244" ixy="0" ixz="0" iyy="0.0244" iyz="0" izz="0.00375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.15"/>
      <geometry>
        <cylinder radius="0.05" length="0.30"/>
      </geometry>
      <material name="pa10_white"/>
    </visual>
  </link>

  <link name="wrist">
    <inertial>
      <origin xyz="0 0 0.02"/>
      <mass value="2.0"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.002"/>
    </inertial>
    <visual>
      <geometry>
        <sphere radius="0.055"/>
      </geometry>
      <material name="pa10_white"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.0275"/>
      <geometry>
        <cylinder radius="0.04" length="0.055"/>
      </geometry>
      <material name="pa10_white"/>
    </visual>
  </link>

  <!-- The flange frame is on the tool flange face, at the W2 axis. -->
  <link name="flange">
    <inertial>
      <origin xyz="0 0 -0.0075"/>
      <mass value="0.6"/>
      <inertia ixx="0.000386" ixy="0" ixz="0" iyy="0.000386" iyz="0" izz="0.00075"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0075"/>
      <geometry>
        <cylinder radius="0.05" length="0.015"/>
      </geometry>
      <material name="pa10_dark"/>
    </visual>
  </link>

  <!-- The camera frame is the optical centre; the body sits between it and the flange. -->
  <link name="camera">
    <inertial>
      <origin xyz="0 0 -0.03"/>
      <mass value="0.25"/>
      <inertia ixx="0.0000667" ixy="0" ixz="0" iyy="0.000108" iyz="0" izz="0.000108"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.03"/>
      <geometry>
        <box size="0.06 0.04 0.04"/>
      </geometry>
      <material name="pa10_dark"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.005"/>
      <geometry>
        <cylinder radius="0.012" length="0.01"/>
      </geometry>
      <material name="pa10_blue"/>
    </visual>
  </link>

  <joint name="S1" type="revolute">
    <parent link="base"/>
    <child link="turret"/>
    <origin xyz="0 0 0.15"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.09" upper="3.09" velocity="1.0" effort="232"/>
  </joint>

  <joint name="S2" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.167"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.59" upper="1.59" velocity="1.0" effort="232"/>
  </joint>

  <joint name="E1" type="revolute">
    <parent link="upper_arm"/>
    <child link="elbow"/>
    <origin xyz="0 0 0.45"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.39" upper="2.39" velocity="2.0" effort="100"/>
  </joint>

  <joint name="E2" type="revolute">
    <parent link="elbow"/>
    <child link="forearm"/>
    <origin xyz="0 0 0.18"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.45" upper="4.45" velocity="2.0" effort="14.5"/>
  </joint>

  <joint name="W1" type="revolute">
    <parent link="forearm"/>
    <child link="wrist"/>
    <origin xyz="0 0 0.30"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.88" upper="2.88" velocity="2.0" effort="14.5"/>
  </joint>

  <joint name="W2" type="revolute">
    <parent link="wrist"/>
    <child link="flange"/>
    <origin xyz="0 0 0.07"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.45" upper="4.45" velocity="2.0" effort="14.5"/>
  </joint>

  <joint name="camera_mount" type="fixed">
    <parent link="flange"/>
    <child link="camera"/>
    <origin xyz="0 0 0.05"/>
  </joint>

  <transmission type="SimpleTransmission" name="S1_transmission">
    <actuator name="S1"/>
    <joint name="S1"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="S2_transmission">
    <actuator name="S2"/>
    <joint name="S2"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="E1_transmission">
    <actuator name="E1"/>
    <joint name="E1"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="E2_transmission">
    <actuator name="E2"/>
    <joint name="E2"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="W1_transmission">
    <actuator name="W1"/>
    <joint name="W1"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="W2_transmission">
    <actuator name="W2"/>
    <joint name="W2"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
</robot>
