<?xml version="1.0"?>
<!--
  Planar three-link human arm (shoulder, elbow, wrist) moving in the horizontal
  plane (synergy-pin bundled model). Redundant for planar position reaching:
  3 joints, 2 task coordinates (x, y) of the hand.

  All joints turn about z and gravity acts along -z, so gravity does no work.
  The upper arm is that of models/planar_arm_2dof.urdf (Li & Todorov, ICINCO
  2004); the 2-DOF forearm (which lumps the hand in) is split into a shorter
  forearm and a hand segment:
    upper arm: l1 = 0.30 m, m1 = 1.4 kg, centre of mass c1 = 0.11 m from the shoulder,
               Izz1 = 0.025 - 1.4 * 0.11^2 = 0.00806 kg m^2 about the centre of mass
    forearm:   l2 = 0.25 m, m2 = 0.9 kg, c2 = 0.11 m from the elbow
    hand:      l3 = 0.08 m (wrist to knuckles), m3 = 0.4 kg, c3 = 0.04 m from the wrist
  Masses and centres of mass follow the segment proportions of D. A. Winter,
  "Biomechanics and Motor Control of Human Movement" (4th ed., 2009, Table 4.1):
  forearm 1.6 % and hand 0.6 % of body mass (0.9 kg and 0.4 kg for a 55-65 kg
  subject), forearm centre of mass at 0.430 of its length (0.43 * 0.25 = 0.11 m),
  hand centre of mass at 0.506 of its length (0.506 * 0.08 = 0.04 m).
  Inertias about the centre of mass:
    forearm: the Li & Todorov forearm's normalised inertia about the elbow,
             I/(m l^2) = 0.045 / (1.0 * 0.33^2) = 0.413, kept for the shorter,
             lighter forearm: I_elbow = 0.413 * 0.9 * 0.25^2 = 0.0232 kg m^2, so
             Izz2 = 0.0232 - 0.9 * 0.11^2 = 0.0124 kg m^2 (Winter's radius of
             gyration, 0.303 l, would give 0.0052; we stay with the 2-DOF model's
             mass distribution so the two bundled arms are comparable)
    hand:    a flat palm 0.08 m long and about 0.08 m wide,
             Izz3 = m3 (0.08^2 + 0.08^2) / 12 = 0.00043 kg m^2
  Ixx is a small slender-rod value and Iyy = Izz, which keeps every tensor
  physically valid (triangle inequality); neither affects planar motion.
  Joint limits: shoulder in [-pi/6, 3pi/4] rad, elbow in [0, 5pi/6] rad,
  wrist in [-pi/3, pi/3] rad.
  Default start posture (models/planar_arm_3dof.json): q0 = (pi/4, pi/2, 0).
-->
<robot name="planar_arm_3dof">
  <material name="torso"><color rgba="0.55 0.55 0.6 1"/></material>
  <material name="upper"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="fore"><color rgba="0.90 0.50 0.15 1"/></material>
  <material name="palm"><color rgba="0.30 0.70 0.35 1"/></material>
  <material name="joint"><color rgba="0.15 0.15 0.15 1"/></material>

  <link name="base_link">
    <visual>
      <geometry><sphere radius="0.035"/></geometry>
      <material name="torso"/>
    </visual>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5235987755982988" upper="2.356194490192345" effort="100" velocity="100"/>
  </joint>

  <link name="upper_arm">
    <inertial>
      <origin xyz="0.11 0 0" rpy="0 0 0"/>
      <mass value="1.4"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.00806" iyz="0" izz="0.00806"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.022" length="0.30"/></geometry>
      <material name="upper"/>
    </visual>
    <visual>
      <origin xyz="0.30 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.028"/></geometry>
      <material name="joint"/>
    </visual>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.30 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="2.6179938779914944" effort="100" velocity="100"/>
  </joint>

  <link name="forearm">
    <inertial>
      <origin xyz="0.11 0 0" rpy="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0124" iyz="0" izz="0.0124"/>
    </inertial>
    <visual>
      <origin xyz="0.125 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.018" length="0.25"/></geometry>
      <material name="fore"/>
    </visual>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.022"/></geometry>
      <material name="joint"/>
    </visual>
  </link>

  <joint name="wrist" type="revolute">
    <parent link="forearm"/>
    <child link="palm"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0471975511965976" upper="1.0471975511965976" effort="100" velocity="100"/>
  </joint>

  <link name="palm">
    <inertial>
      <origin xyz="0.04 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.00043" iyz="0" izz="0.00043"/>
    </inertial>
    <visual>
      <origin xyz="0.04 0 0" rpy="0 0 0"/>
      <geometry><box size="0.08 0.06 0.02"/></geometry>
      <material name="palm"/>
    </visual>
  </link>

  <joint name="hand_joint" type="fixed">
    <parent link="palm"/>
    <child link="hand"/>
    <origin xyz="0.08 0 0" rpy="0 0 0"/>
  </joint>

  <link name="hand">
    <visual>
      <geometry><sphere radius="0.014"/></geometry>
      <material name="joint"/>
    </visual>
  </link>
</robot>
