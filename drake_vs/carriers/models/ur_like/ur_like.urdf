<?xml version="1.0"?>
<!--
  A UR5e-like 6-DOF arm ("ur_like"), built from primitives: the joint layout and
  kinematic offsets are UR5e's published Denavit-Hartenberg parameters
  (d1 0.1625, a2 -0.425, a3 -0.3922, d4 0.1333, d5 0.0997, d6 0.0996 m; alpha
  pi/2, 0, 0, pi/2, -pi/2, 0), and the link masses its published ones (3.761,
  8.058, 2.846, 1.37, 1.3, 0.365 kg). The inertias are those of solid cylinders
  along each link, and the geometry is drawn from primitives: plausible values,
  not the maker's data.

  Joints: shoulder_pan, shoulder_lift, elbow, wrist_1, wrist_2, wrist_3, each a
  revolute joint about its link frame's +z; every joint turns +-2 pi except the
  elbow, +-pi; every joint at most pi rad/s. Each link frame sits on the joint that
  moves it (Denavit-Hartenberg frame i-1 turned by q_i), so at q = 0 the arm
  stretches along the base's -x. The wrist is singular at wrist_2 = 0 (wrist_1 and
  wrist_3 aligned), the elbow at elbow = 0.

  The camera frame is 0.05 m beyond the flange along the flange z axis: +z is the
  optical axis pointing out of the flange, +x and +y are the image axes.
  Units: m, kg, kg m^2, rad, rad/s, N m.
-->
<robot name="ur_like">
  <material name="ur_like_blue">
    <color rgba="0.45 0.62 0.80 1"/>
  </material>
  <material name="ur_like_grey">
    <color rgba="0.75 0.76 0.78 1"/>
  </material>

  <link name="base">
    <inertial>
      <origin xyz="0 0 0.04"/>
      <mass value="4"/>
      <inertia ixx="0.0079" ixy="0" ixz="0" iyy="0.0079" iyz="0" izz="0.0115"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04"/>
      <geometry>
        <cylinder radius="0.076" length="0.08"/>
      </geometry>
      <material name="ur_like_grey"/>
    </visual>
  </link>
  <link name="shoulder">
    <inertial>
      <origin xyz="0 0 0.08125"/>
      <mass value="3.761"/>
      <inertia ixx="0.0116610588541667" ixy="0" ixz="0" iyy="0.0116610588541667" iyz="0" izz="0.0067698"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.069" length="0.144"/>
      </geometry>
      <material name="ur_like_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.08125" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.048" length="0.1625"/>
      </geometry>
      <material name="ur_like_grey"/>
    </visual>
  </link>

  <link name="upper_arm">
    <inertial>
      <origin xyz="-0.2125 0 0"/>
      <mass value="8.058"/>
      <inertia ixx="0.012187725" ixy="0" ixz="0" iyy="0.12738355" iyz="0" izz="0.12738355"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.06325" length="0.132"/>
      </geometry>
      <material name="ur_like_blue"/>
    </visual>
    <visual>
      <origin xyz="-0.2125 0 0" rpy="0 1.5707963267949 0"/>
      <geometry>
        <cylinder radius="0.044" length="0.425"/>
      </geometry>
      <material name="ur_like_grey"/>
    </visual>
  </link>

  <link name="forearm">
    <inertial>
      <origin xyz="-0.1961 0 0"/>
      <mass value="2.846"/>
      <inertia ixx="0.002881575" ixy="0" ixz="0" iyy="0.0379219633866667" iyz="0" izz="0.0379219633866667"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.05175" length="0.108"/>
      </geometry>
      <material name="ur_like_blue"/>
    </visual>
    <visual>
      <origin xyz="-0.1961 0 0" rpy="0 1.5707963267949 0"/>
      <geometry>
        <cylinder radius="0.036" length="0.3922"/>
      </geometry>
      <material name="ur_like_grey"/>
    </visual>
  </link>

  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 0 0.06665"/>
      <mass value="1.37"/>
      <inertia ixx="0.00257661494166667" ixy="0" ixz="0" iyy="0.00257661494166667" iyz="0" izz="0.001096"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.046" length="0.096"/>
      </geometry>
      <material name="ur_like_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.06665" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.032" length="0.1333"/>
      </geometry>
      <material name="ur_like_grey"/>
    </visual>
  </link>

  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0 0.04985"/>
      <mass value="1.3"/>
      <inertia ixx="0.00159684308333333" ixy="0" ixz="0" iyy="0.00159684308333333" iyz="0" izz="0.00104"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.046" length="0.096"/>
      </geometry>
      <material name="ur_like_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.04985" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.032" length="0.0997"/>
      </geometry>
      <material name="ur_like_grey"/>
    </visual>
  </link>

  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 0.0498"/>
      <mass value="0.365"/>
      <inertia ixx="0.00041351945" ixy="0" ixz="0" iyy="0.00041351945" iyz="0" izz="0.0002235625"/>
    </inertial>
    <visual>
      <geometry>
        <cylinder radius="0.04025" length="0.084"/>
      </geometry>
      <material name="ur_like_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.0498" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.028" length="0.0996"/>
      </geometry>
      <material name="ur_like_grey"/>
    </visual>
  </link>

  <link name="flange"/>
  <link name="camera"/>

  <joint name="shoulder_pan" type="revolute">
    <parent link="base"/>
    <child link="shoulder"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318530717959" upper="6.28318530717959" effort="150" velocity="3.14159"/>
  </joint>
  <joint name="shoulder_lift" type="revolute">
    <parent link="shoulder"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.1625" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318530717959" upper="6.28318530717959" effort="150" velocity="3.14159"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="150" velocity="3.14159"/>
  </joint>
  <joint name="wrist_1" type="revolute">
    <parent link="forearm"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318530717959" upper="6.28318530717959" effort="28" velocity="3.14159"/>
  </joint>
  <joint name="wrist_2" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0 0.1333" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318530717959" upper="6.28318530717959" effort="28" velocity="3.14159"/>
  </joint>
  <joint name="wrist_3" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.0997" rpy="-1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318530717959" upper="6.28318530717959" effort="28" velocity="3.14159"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0 0.0996"/>
  </joint>
  <joint name="camera_joint" type="fixed">
    <parent link="flange"/>
    <child link="camera"/>
    <origin xyz="0 0 0.05"/>
  </joint>

  <transmission type="SimpleTransmission" name="shoulder_pan_transmission">
    <actuator name="shoulder_pan"/>
    <joint name="shoulder_pan"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="shoulder_lift_transmission">
    <actuator name="shoulder_lift"/>
    <joint name="shoulder_lift"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="elbow_transmission">
    <actuator name="elbow"/>
    <joint name="elbow"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="wrist_1_transmission">
    <actuator name="wrist_1"/>
    <joint name="wrist_1"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="wrist_2_transmission">
    <actuator name="wrist_2"/>
    <joint name="wrist_2"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <transmission type="SimpleTransmission" name="wrist_3_transmission">
    <actuator name="wrist_3"/>
    <joint name="wrist_3"/>
    <mechanicalReduction>1</mechanicalReduction>
  </transmission>
</robot>
