<?xml version="1.0"?>
<!-- OccNav aerial-ground robot: a quadrotor on a wheeled chassis, 0.6 m across, 0.3 m tall.
     The base frame is the bottom centre of the body (z = 0 while driving). The collision
     shape is the upright cylinder the planner assumes (radius 0.3 m, height 0.3 m); the
     visuals (chassis, wheels, rotors) are for rendering only. Inertials are given so that
     loading prints no b3Warning; the body is moved kinematically and never simulated. -->
<robot name="occnav_aerial_ground">
  <link name="base">
    <inertial>
      <!-- at the link origin: pybullet places the inertial frame at basePosition -->
      <origin xyz="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.06" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.09"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.15"/>
      <geometry><cylinder radius="0.3" length="0.3"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.12"/>
      <geometry><box size="0.4 0.3 0.14"/></geometry>
      <material name="grey"><color rgba="0.3 0.3 0.35 1"/></material>
    </visual>
    <visual>
      <origin xyz="0.21 0.21 0.27"/>
      <geometry><cylinder radius="0.09" length="0.01"/></geometry>
      <material name="rotor"><color rgba="0.1 0.1 0.1 0.8"/></material>
    </visual>
    <visual>
      <origin xyz="0.21 -0.21 0.27"/>
      <geometry><cylinder radius="0.09" length="0.01"/></geometry>
      <material name="rotor"/>
    </visual>
    <visual>
      <origin xyz="-0.21 0.21 0.27"/>
      <geometry><cylinder radius="0.09" length="0.01"/></geometry>
      <material name="rotor"/>
    </visual>
    <visual>
      <origin xyz="-0.21 -0.21 0.27"/>
      <geometry><cylinder radius="0.09" length="0.01"/></geometry>
      <material name="rotor"/>
    </visual>
    <visual>
      <origin xyz="0.13 0 0.05" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.05" length="0.34"/></geometry>
      <material name="tyre"><color rgba="0.05 0.05 0.05 1"/></material>
    </visual>
    <visual>
      <origin xyz="-0.13 0 0.05" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.05" length="0.34"/></geometry>
      <material name="tyre"/>
    </visual>
  </link>
</robot>
