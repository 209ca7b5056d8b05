<?xml version="1.0"?>
<!--
  Lean Turtlebot 2 (Kobuki base) for qdrl_torchrl, written from docs/PAPER.md section 2.
  Wheel radius 0.0352 m: the Kobuki's published value (the paper's page rounds it to 0.035). With 0.035 a
  turn right after a single forward action turns 39.6 deg, just under the paper's 40-50 band
  (the released model's wheels roll like r = 0.036: 0.180 m per forward action).
  Five links: base, two driven wheels (continuous joints, velocity control), two frictionless
  casters (fixed joints, spheres). Collision shapes are primitives only. Plates and poles up to
  0.40 m are visual only: walls and obstacles are 0.6 m high, so the base cylinder (r 0.176 m)
  always touches them first and upper collision shapes would only cost time. The lidar is not a
  link; its frame (+0.087, 0, +0.45) from the base origin is computed in lidar.py.
  Base origin: 0.010 m above the floor at rest (wheel and caster bottoms at z = -0.010).
-->
<robot name="turtlebot2_lean">
  <material name="dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="white"><color rgba="0.9 0.9 0.9 1"/></material>
  <material name="black"><color rgba="0.05 0.05 0.05 1"/></material>

  <link name="base_link">
    <contact>
      <lateral_friction value="0.0"/>
      <rolling_friction value="0.0"/>
      <spinning_friction value="0.0"/>
    </contact>
    <inertial>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <mass value="2.4"/>
      <inertia ixx="0.0210" ixy="0" ixz="0" iyy="0.0210" iyz="0" izz="0.0372"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0599" rpy="0 0 0"/>
      <geometry><cylinder radius="0.176" length="0.11"/></geometry>
      <material name="dark"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.16" length="0.01"/></geometry>
      <material name="white"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.40" rpy="0 0 0"/>
      <geometry><cylinder radius="0.16" length="0.01"/></geometry>
      <material name="white"/>
    </visual>
    <visual>
      <origin xyz="0.12 0 0.40" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.02"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0599" rpy="0 0 0"/>
      <geometry><cylinder radius="0.176" length="0.11"/></geometry>
    </collision>
  </link>

  <link name="wheel_left_link">
    <contact>
      <lateral_friction value="1.0"/>
    </contact>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="3.43e-5" ixy="0" ixz="0" iyy="3.43e-5" iyz="0" izz="6.125e-5"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.0352" length="0.021"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <geometry><cylinder radius="0.0352" length="0.021"/></geometry>
    </collision>
  </link>
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left_link"/>
    <origin xyz="0 0.115 0.025" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <link name="wheel_right_link">
    <contact>
      <lateral_friction value="1.0"/>
    </contact>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="3.43e-5" ixy="0" ixz="0" iyy="3.43e-5" iyz="0" izz="6.125e-5"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.0352" length="0.021"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <geometry><cylinder radius="0.0352" length="0.021"/></geometry>
    </collision>
  </link>
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right_link"/>
    <origin xyz="0 -0.115 0.025" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <link name="caster_front_link">
    <contact>
      <lateral_friction value="0.0"/>
      <rolling_friction value="0.0"/>
      <spinning_friction value="0.0"/>
    </contact>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1.2e-6" ixy="0" ixz="0" iyy="1.2e-6" iyz="0" izz="1.2e-6"/>
    </inertial>
    <collision>
      <geometry><sphere radius="0.017"/></geometry>
    </collision>
  </link>
  <joint name="caster_front_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_front_link"/>
    <origin xyz="0.115 0 0.007" rpy="0 0 0"/>
  </joint>

  <link name="caster_back_link">
    <contact>
      <lateral_friction value="0.0"/>
      <rolling_friction value="0.0"/>
      <spinning_friction value="0.0"/>
    </contact>
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1.2e-6" ixy="0" ixz="0" iyy="1.2e-6" iyz="0" izz="1.2e-6"/>
    </inertial>
    <collision>
      <geometry><sphere radius="0.017"/></geometry>
    </collision>
  </link>
  <joint name="caster_back_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster_back_link"/>
    <origin xyz="-0.135 0 0.007" rpy="0 0 0"/>
  </joint>
</robot>
