<?xml version="1.0"?>
<!-- servo_biped: frontal-plane biped of Ito et al. (IFAC 2003), section 4, written by
     `cop-balance robot urdf` from its dimension file (edit that, not this).
     Frame: x lateral (left positive), z up, every joint about the sagittal +y axis.
     M = 0.6 kg, m = 0.24 kg, m_f = 0.06 kg, L = 0.16 m, l = 0.08 m, l_B = 0.04 m,
     l_f = 0.015 m, theta_A0 = 0.05 rad; feet 0.03 x 0.06 x 0.005 m with the ankle axis at sole height. Only the feet collide. -->
<robot name="servo_biped">
  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="6.5e-05" ixy="0" ixz="0" iyy="0.00034" iyz="0" izz="0.000365"/>
    </inertial>
    <visual><geometry><box size="0.08 0.03 0.02"/></geometry></visual>
  </link>

  <link name="right_leg">
    <inertial>
      <origin xyz="0 0 -0.08"/>
      <mass value="0.24"/>
      <inertia ixx="0.000512" ixy="0" ixz="0" iyy="0.000512" iyz="0" izz="3e-06"/>
    </inertial>
    <visual><origin xyz="0 0 -0.08"/><geometry><cylinder radius="0.005" length="0.16"/></geometry></visual>
  </link>
  <joint name="right_hip" type="revolute">
    <parent link="pelvis"/><child link="right_leg"/>
    <origin xyz="-0.04 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="2" velocity="20"/>
  </joint>
  <link name="right_foot">
    <inertial>
      <origin xyz="0 0 0.0025"/>
      <mass value="0.06"/>
      <inertia ixx="1.8125e-05" ixy="0" ixz="0" iyy="4.625e-06" iyz="0" izz="2.25e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0025"/><geometry><box size="0.03 0.06 0.005"/></geometry></visual>
    <collision><origin xyz="0 0 0.0025"/><geometry><box size="0.03 0.06 0.005"/></geometry></collision>
  </link>
  <joint name="right_ankle" type="revolute">
    <parent link="right_leg"/><child link="right_foot"/>
    <origin xyz="0 0 -0.16"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="0.6" velocity="20"/>
  </joint>

  <link name="left_leg">
    <inertial>
      <origin xyz="0 0 -0.08"/>
      <mass value="0.24"/>
      <inertia ixx="0.000512" ixy="0" ixz="0" iyy="0.000512" iyz="0" izz="3e-06"/>
    </inertial>
    <visual><origin xyz="0 0 -0.08"/><geometry><cylinder radius="0.005" length="0.16"/></geometry></visual>
  </link>
  <joint name="left_hip" type="revolute">
    <parent link="pelvis"/><child link="left_leg"/>
    <origin xyz="0.04 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="2" velocity="20"/>
  </joint>
  <link name="left_foot">
    <inertial>
      <origin xyz="0 0 0.0025"/>
      <mass value="0.06"/>
      <inertia ixx="1.8125e-05" ixy="0" ixz="0" iyy="4.625e-06" iyz="0" izz="2.25e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0025"/><geometry><box size="0.03 0.06 0.005"/></geometry></visual>
    <collision><origin xyz="0 0 0.0025"/><geometry><box size="0.03 0.06 0.005"/></geometry></collision>
  </link>
  <joint name="left_ankle" type="revolute">
    <parent link="left_leg"/><child link="left_foot"/>
    <origin xyz="0 0 -0.16"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="0.6" velocity="20"/>
  </joint>

  <ros2_control name="servo_biped" type="system">
    <hardware>
      <plugin>mock_components/GenericSystem</plugin>
      <param name="calculate_dynamics">false</param>
    </hardware>
    <joint name="right_ankle">
      <command_interface name="effort"><param name="min">-0.6</param><param name="max">0.6</param></command_interface>
      <state_interface name="position"><param name="initial_value">-0.05</param></state_interface>
      <state_interface name="velocity"><param name="initial_value">0</param></state_interface>
      <state_interface name="effort"><param name="initial_value">0</param></state_interface>
    </joint>
    <joint name="right_hip">
      <command_interface name="effort"><param name="min">-2</param><param name="max">2</param></command_interface>
      <state_interface name="position"><param name="initial_value">0.05</param></state_interface>
      <state_interface name="velocity"><param name="initial_value">0</param></state_interface>
      <state_interface name="effort"><param name="initial_value">0</param></state_interface>
    </joint>
    <joint name="left_hip">
      <command_interface name="effort"><param name="min">-2</param><param name="max">2</param></command_interface>
      <state_interface name="position"><param name="initial_value">-0.05</param></state_interface>
      <state_interface name="velocity"><param name="initial_value">0</param></state_interface>
      <state_interface name="effort"><param name="initial_value">0</param></state_interface>
    </joint>
    <joint name="left_ankle">
      <command_interface name="effort"><param name="min">-0.6</param><param name="max">0.6</param></command_interface>
      <state_interface name="position"><param name="initial_value">0.05</param></state_interface>
      <state_interface name="velocity"><param name="initial_value">0</param></state_interface>
      <state_interface name="effort"><param name="initial_value">0</param></state_interface>
    </joint>
    <sensor name="right_outer_load_cell">
      <state_interface name="force.z"><param name="initial_value">2.943</param></state_interface>
      <param name="frame_id">right_foot</param>
      <param name="x">-0.015</param>
    </sensor>
    <sensor name="right_inner_load_cell">
      <state_interface name="force.z"><param name="initial_value">2.943</param></state_interface>
      <param name="frame_id">right_foot</param>
      <param name="x">0.015</param>
    </sensor>
    <sensor name="left_inner_load_cell">
      <state_interface name="force.z"><param name="initial_value">2.943</param></state_interface>
      <param name="frame_id">left_foot</param>
      <param name="x">-0.015</param>
    </sensor>
    <sensor name="left_outer_load_cell">
      <state_interface name="force.z"><param name="initial_value">2.943</param></state_interface>
      <param name="frame_id">left_foot</param>
      <param name="x">0.015</param>
    </sensor>
  </ros2_control>
</robot>
