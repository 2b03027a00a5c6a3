<?xml version="1.0"?>
<!--
  A 7-DOF redundant arm built from primitives ("arm7"), in the layout of today's
  lightweight arms: alternating roll (z) and pitch (y) joints, A1 to A7, with a
  shoulder, an elbow and a wrist, each of two joints, and a flange roll.
  Base to A2 0.35 m, A2 to A4 0.40 m, A4 to A6 0.39 m, A6 to flange 0.08 m.
  Limits, masses and inertias are plausible values, not a maker's data.

  Every link frame sits on the joint that moves it, with all link frames aligned at
  q = 0, where the arm points straight up (+z): the flange is 1.22 m above the base.
  Pitch joints (A2, A4, A6) turn about +y, the others about the arm axis (+z).

  The camera frame is 0.05 m beyond the flange along the flange z axis: +z is the
  optical axis pointing out of the flange, +x and +y are the image axes.
  Units: m, kg, kg m^2, rad, rad/s, N m.
-->
<robot name="arm7">
  <material name="arm7_grey">
    <color rgba="0.35 0.36 0.38 1"/>
  </material>
  <material name="arm7_orange">
    <color rgba="0.92 0.62 0.32 1"/>
  </material>
  <material name="arm7_dark">
    <color rgba="0.15 0.15 0.15 1"/>
  </material>

  <link name="base">
    <inertial>
      <origin xyz="0 0 0.075"/>
      <mass value="5"/>
      <inertia ixx="0.021875" ixy="0" ixz="0" iyy="0.021875" iyz="0" izz="0.025"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.075"/>
      <geometry>
        <cylinder radius="0.1" length="0.15"/>
      </geometry>
      <material name="arm7_grey"/>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.1"/>
      </geometry>
      <material name="arm7_grey"/>
    </visual>
  </link>

  <link name="shoulder">
    <inertial>
      <origin xyz="0 0 0.1"/>
      <mass value="4"/>
      <inertia ixx="0.0189583" ixy="0" ixz="0" iyy="0.0189583" iyz="0" izz="0.01125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1"/>
      <geometry>
        <cylinder radius="0.075" length="0.2"/>
      </geometry>
      <material name="arm7_orange"/>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.075"/>
      </geometry>
      <material name="arm7_grey"/>
    </visual>
  </link>

  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 0.1"/>
      <mass value="4"/>
      <inertia ixx="0.0182333" ixy="0" ixz="0" iyy="0.0182333" iyz="0" izz="0.0098"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1"/>
      <geometry>
        <cylinder radius="0.07" length="0.2"/>
      </geometry>
      <material name="arm7_orange"/>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.07"/>
      </geometry>
      <material name="arm7_grey"/>
    </visual>
  </link>

  <link name="upper_arm_roll">
    <inertial>
      <origin xyz="0 0 0.1"/>
      <mass value="3"/>
      <inertia ixx="0.0131688" ixy="0" ixz="0" iyy="0.0131688" iyz="0" izz="0.0063375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1"/>
      <geometry>
        <cylinder radius="0.065" length="0.2"/>
      </geometry>
      <material name="arm7_orange"/>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.065"/>
      </geometry>
      <material name="arm7_grey"/>
    </visual>
  </link>

  <link name="elbow">
    <inertial>
      <origin xyz="0 0 0.1"/>
      <mass value="2.7"/>
      <inertia ixx="0.01143" ixy="0" ixz="0" iyy="0.01143" iyz="0" izz="0.00486"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1"/>
      <geometry>
        <cylinder radius="0.06" length="0.2"/>
      </geometry>
      <material name="arm7_orange"/>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.06"/>
      </geometry>
      <material name="arm7_grey"/>
    </visual>
  </link>

  <link name="forearm">
    <inertial>
      <origin xyz="0 0 0.095"/>
      <mass value="1.7"/>
      <inertia ixx="0.00639979" ixy="0" ixz="0" iyy="0.00639979" iyz="0" izz="0.00257125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.095"/>
      <geometry>
        <cylinder radius="0.055" length="0.19"/>
      </geometry>
      <material name="arm7_orange"/>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.055"/>
      </geometry>
      <material name="arm7_grey"/>
    </visual>
  </link>

  <link name="wrist">
    <inertial>
      <origin xyz="0 0 0.04"/>
      <mass value="1.8"/>
      <inertia ixx="0.002085" ixy="0" ixz="0" iyy="0.002085" iyz="0" izz="0.00225"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04"/>
      <geometry>
        <cylinder radius="0.05" length="0.08"/>
      </geometry>
      <material name="arm7_orange"/>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
      <material name="arm7_grey"/>
    </visual>
  </link>

  <!-- The flange frame is on the tool flange face, at the A7 axis. -->
  <link name="flange">
    <inertial>
      <origin xyz="0 0 -0.0075"/>
      <mass value="0.3"/>
      <inertia ixx="0.000193" ixy="0" ixz="0" iyy="0.000193" iyz="0" izz="0.000375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0075"/>
      <geometry>
        <cylinder radius="0.05" length="0.015"/>
      </geometry>
      <material name="arm7_dark"/>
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
      <material name="arm7_dark"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.005"/>
      <geometry>
        <cylinder radius="0.012" length="0.01"/>
      </geometry>
      <material name="arm7_grey"/>
    </visual>
  </link>

  <joint name="A1" type="revolute">
    <parent link="base"/>
    <child link="shoulder"/>
    <origin xyz="0 0 0.15"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" velocity="1.5" effort="320"/>
  </joint>

  <joint name="A2" type="revolute">
    <parent link="shoulder"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.09" upper="2.09" velocity="1.5" effort="320"/>
  </joint>

  <joint name="A3" type="revolute">
    <parent link="upper_arm"/>
    <child link="upper_arm_roll"/>
    <origin xyz="0 0 0.2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" velocity="1.7" effort="176"/>
  </joint>

  <joint name="A4" type="revolute">
    <parent link="upper_arm_roll"/>
    <child link="elbow"/>
    <origin xyz="0 0 0.2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.62" upper="2.62" velocity="2" effort="176"/>
  </joint>

  <joint name="A5" type="revolute">
    <parent link="elbow"/>
    <child link="forearm"/>
    <origin xyz="0 0 0.2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96" upper="2.96" velocity="2" effort="110"/>
  </joint>

  <joint name="A6" type="revolute">
    <parent link="forearm"/>
    <child link="wrist"/>
    <origin xyz="0 0 0.19"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.62" upper="2.62" velocity="2.5" effort="40"/>
  </joint>

  <joint name="A7" type="revolute">
    <parent link="wrist"/>
    <child link="flange"/>
    <origin xyz="0 0 0.08"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" velocity="2.5" effort="40"/>
  </joint>

  <joint name="camera_mount" type="fixed">
    <parent link="flange"/>
    <child link="camera"/>
    <origin xyz="0 0 0.05"/>
  </joint>

  <transmission type="SimpleTransmission" name="A1_transmission">
    <actuator name="A1"/>
    <joint name="A1"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="A2_transmission">
    <actuator name="A2"/>
    <joint name="A2"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="A3_transmission">
    <actuator name="A3"/>
    <joint name="A3"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="A4_transmission">
    <actuator name="A4"/>
    <joint name="A4"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="A5_transmission">
    <actuator name="A5"/>
    <joint name="A5"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="A6_transmission">
    <actuator name="A6"/>
    <joint name="A6"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="A7_transmission">
    <actuator name="A7"/>
    <joint name="A7"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
</robot>
