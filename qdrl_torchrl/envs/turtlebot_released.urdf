<?xml version="1.0"?>
<!--
  The released code's Turtlebot 2 as far as it differs from the lean one (turtlebot.urdf), written from
  the facts of the released URDF (qdrl-turtlebot-env, qturtle/robot/turtlebot.urdf), for env.robot=released:
  * its collision body: besides the base cylinder (r 0.176 m), the three plates and the Kinect collide,
    here as boxes of the released sizes and places on the base link: bottom plate 0.26727 x 0.340 x 0.006 m
    at (0.02364, 0, 0.1306), middle and top plates 0.28727 x 0.340 x 0.006 m at (-0.01364, 0, 0.1874) and
    (-0.01364, 0, 0.3966), Kinect 0.07271 x 0.27794 x 0.073 m at (0.0555, 0, 0.433). The plates' corners
    reach 0.2315 m from the centre (the base's 0.176 m), so the robot touches walls and obstacles sooner.
    The released poles (r 0.006 m, within 0.17 m of the centre, above the base) are left out: no wall or
    obstacle can reach them before the base or a plate.
  * its wheel radii: left 0.0352 m, right 0.0350 m, so a forward action turns the robot right by about
    a quarter of a degree.
  Everything else (masses, inertia, casters, friction) is the lean model's.
-->
<robot name="turtlebot2_released">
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
    <collision>
      <origin xyz="0.02364 0 0.1306" rpy="0 0 0"/>
      <geometry><box size="0.26727 0.340 0.006"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.01364 0 0.1874" rpy="0 0 0"/>
      <geometry><box size="0.28727 0.340 0.006"/></geometry>
    </collision>
    <collision>
      <origin xyz="-0.01364 0 0.3966" rpy="0 0 0"/>
      <geometry><box size="0.28727 0.340 0.006"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.0555 0 0.433" rpy="0 0 0"/>
      <geometry><box size="0.07271 0.27794 0.073"/></geometry>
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
      <geometry><cylinder radius="0.0350" length="0.021"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <geometry><cylinder radius="0.0350" length="0.021"/></geometry>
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
