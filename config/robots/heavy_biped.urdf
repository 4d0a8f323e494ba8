<?xml version="1.0"?>
<!-- heavy_biped: frontal-plane biped of Ito et al. (IFAC 2003), section 4, written by
     `cop-balance robot urdf` from its dimension file (edit that, not this).
     Frame: x lateral (left positive), z up, every joint about the sagittal +y axis.
     M = 12.5 kg, m = 5 kg, m_f = 1.25 kg, L = 0.51 m, l = 0.255 m, l_B = 0.12 m,
     l_f = 0.045 m, theta_A0 = 0.05 rad; feet 0.09 x 0.18 x 0.015 m with the ankle axis at sole height. Only the feet collide. -->
<robot name="heavy_biped">
  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="12.5"/>
      <inertia ixx="0.0121875" ixy="0" ixz="0" iyy="0.06375" iyz="0" izz="0.0684375"/>
    </inertial>
    <visual><geometry><box size="0.24 0.09 0.06"/></geometry></visual>
  </link>

  <link name="right_leg">
    <inertial>
      <origin xyz="0 0 -0.255"/>
      <mass value="5"/>
      <inertia ixx="0.108375" ixy="0" ixz="0" iyy="0.108375" iyz="0" izz="0.0005625"/>
    </inertial>
    <visual><origin xyz="0 0 -0.255"/><geometry><cylinder radius="0.015" length="0.51"/></geometry></visual>
  </link>
  <joint name="right_hip" type="revolute">
    <parent link="pelvis"/><child link="right_leg"/>
    <origin xyz="-0.12 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="150" velocity="20"/>
  </joint>
  <link name="right_foot">
    <inertial>
      <origin xyz="0 0 0.0075"/>
      <mass value="1.25"/>
      <inertia ixx="0.0033984375" ixy="0" ixz="0" iyy="0.0008671875" iyz="0" izz="0.00421875"/>
    </inertial>
    <visual><origin xyz="0 0 0.0075"/><geometry><box size="0.09 0.18 0.015"/></geometry></visual>
    <collision><origin xyz="0 0 0.0075"/><geometry><box size="0.09 0.18 0.015"/></geometry></collision>
  </link>
  <joint name="right_ankle" type="revolute">
    <parent link="right_leg"/><child link="right_foot"/>
    <origin xyz="0 0 -0.51"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="37.5" velocity="20"/>
  </joint>

  <link name="left_leg">
    <inertial>
      <origin xyz="0 0 -0.255"/>
      <mass value="5"/>
      <inertia ixx="0.108375" ixy="0" ixz="0" iyy="0.108375" iyz="0" izz="0.0005625"/>
    </inertial>
    <visual><origin xyz="0 0 -0.255"/><geometry><cylinder radius="0.015" length="0.51"/></geometry></visual>
  </link>
  <joint name="left_hip" type="revolute">
    <parent link="pelvis"/><child link="left_leg"/>
    <origin xyz="0.12 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="150" velocity="20"/>
  </joint>
  <link name="left_foot">
    <inertial>
      <origin xyz="0 0 0.0075"/>
      <mass value="1.25"/>
      <inertia ixx="0.0033984375" ixy="0" ixz="0" iyy="0.0008671875" iyz="0" izz="0.00421875"/>
    </inertial>
    <visual><origin xyz="0 0 0.0075"/><geometry><box size="0.09 0.18 0.015"/></geometry></visual>
    <collision><origin xyz="0 0 0.0075"/><geometry><box size="0.09 0.18 0.015"/></geometry></collision>
  </link>
  <joint name="left_ankle" type="revolute">
    <parent link="left_leg"/><child link="left_foot"/>
    <origin xyz="0 0 -0.51"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="37.5" velocity="20"/>
  </joint>

  <ros2_control name="heavy_biped" type="system">
    <hardware>
      <plugin>mock_components/GenericSystem</plugin>
      <param name="calculate_dynamics">false</param>
    </hardware>
    <joint name="right_ankle">
      <command_interface name="effort"><param name="min">-37.5</param><param name="max">37.5</param></command_interface>
      <state_interface name="position"><param name="initial_value">-0.05</param></state_interface>
      <state_interface name="velocity"><param name="initial_value">0</param></state_interface>
      <state_interface name="effort"><param name="initial_value">0</param></state_interface>
    </joint>
    <joint name="right_hip">
      <command_interface name="effort"><param name="min">-150</param><param name="max">150</param></command_interface>
      <state_interface name="position"><param name="initial_value">0.05</param></state_interface>
      <state_interface name="velocity"><param name="initial_value">0</param></state_interface>
      <state_interface name="effort"><param name="initial_value">0</param></state_interface>
    </joint>
    <joint name="left_hip">
      <command_interface name="effort"><param name="min">-150</param><param name="max">150</param></command_interface>
      <state_interface name="position"><param name="initial_value">-0.05</param></state_interface>
      <state_interface name="velocity"><param name="initial_value">0</param></state_interface>
      <state_interface name="effort"><param name="initial_value">0</param></state_interface>
    </joint>
    <joint name="left_ankle">
      <command_interface name="effort"><param name="min">-37.5</param><param name="max">37.5</param></command_interface>
      <state_interface name="position"><param name="initial_value">0.05</param></state_interface>
      <state_interface name="velocity"><param name="initial_value">0</param></state_interface>
      <state_interface name="effort"><param name="initial_value">0</param></state_interface>
    </joint>
    <sensor name="right_outer_load_cell">
      <state_interface name="force.z"><param name="initial_value">61.3125</param></state_interface>
      <param name="frame_id">right_foot</param>
      <param name="x">-0.045</param>
    </sensor>
    <sensor name="right_inner_load_cell">
      <state_interface name="force.z"><param name="initial_value">61.3125</param></state_interface>
      <param name="frame_id">right_foot</param>
      <param name="x">0.045</param>
    </sensor>
    <sensor name="left_inner_load_cell">
      <state_interface name="force.z"><param name="initial_value">61.3125</param></state_interface>
      <param name="frame_id">left_foot</param>
      <param name="x">-0.045</param>
    </sensor>
    <sensor name="left_outer_load_cell">
      <state_interface name="force.z"><param name="initial_value">61.3125</param></state_interface>
      <param name="frame_id">left_foot</param>
      <param name="x">0.045</param>
    </sensor>
  </ros2_control>
</robot>
