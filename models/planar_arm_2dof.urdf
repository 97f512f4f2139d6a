<?xml version="1.0"?>
<!--
  Planar two-link human arm moving in the horizontal plane (synergy-pin bundled model).

  Both joints turn about z and gravity acts along -z, so gravity does no work.
  Inertial parameters are those of the widely used two-link arm model of
    W. Li and E. Todorov, "Iterative linear quadratic regulator design for
    nonlinear biological movement systems", ICINCO 2004:
      upper arm: l1 = 0.30 m, m1 = 1.4 kg, centre of mass 0.11 m from the shoulder,
                 I1 = 0.025 kg m^2 about the shoulder
      forearm:   l2 = 0.33 m, m2 = 1.0 kg, centre of mass 0.16 m from the elbow,
                 I2 = 0.045 kg m^2 about the elbow
  URDF wants the inertia about the centre of mass (parallel-axis theorem):
      Izz1 = 0.025 - 1.4 * 0.11^2 = 0.00806 kg m^2
      Izz2 = 0.045 - 1.0 * 0.16^2 = 0.0194  kg m^2
  Ixx is a small slender-rod value and Iyy = Izz, which keeps the tensor
  physically valid (triangle inequality); neither affects planar motion.
  Joint limits: shoulder in [-pi/6, 3pi/4] rad, elbow in [0, 5pi/6] rad.
  Default start posture (models/planar_arm_2dof.json): q0 = (pi/4, pi/2).
-->
<robot name="planar_arm_2dof">
  <material name="torso"><color rgba="0.55 0.55 0.6 1"/></material>
  <material name="upper"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="fore"><color rgba="0.90 0.50 0.15 1"/></material>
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
      <origin xyz="0.16 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0194" iyz="0" izz="0.0194"/>
    </inertial>
    <visual>
      <origin xyz="0.165 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.018" length="0.33"/></geometry>
      <material name="fore"/>
    </visual>
  </link>

  <joint name="hand_joint" type="fixed">
    <parent link="forearm"/>
    <child link="hand"/>
    <origin xyz="0.33 0 0" rpy="0 0 0"/>
  </joint>

  <link name="hand">
    <visual>
      <geometry><sphere radius="0.022"/></geometry>
      <material name="joint"/>
    </visual>
  </link>
</robot>
