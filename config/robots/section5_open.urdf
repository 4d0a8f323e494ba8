<?xml version="1.0"?>
<!-- section5_open: frontal-plane biped of Ito et al. (IFAC 2003), section 4, written by
     `cop-balance robot urdf` from its dimension file (edit that, not this).
     Frame: x lateral (left positive), z up, every joint about the sagittal +y axis.
     M = 2.5 kg, m = 1 kg, m_f = 0.25 kg, L = 0.4 m, l = 0.2 m, l_B = 0.08 m,
     l_f = 0.03 m, theta_A0 = 0.100167 rad; feet 0.06 x 0.12 x 0.01 m with the ankle axis at sole height. Only the feet collide. -->
<robot name="section5_open">
  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.001083333333" ixy="0" ixz="0" iyy="0.005666666667" iyz="0" izz="0.006083333333"/>
    </inertial>
    <visual><geometry><box size="0.16 0.06 0.04"/></geometry></visual>
  </link>

  <link name="right_leg">
    <inertial>
      <origin xyz="0 0 -0.2"/>
      <mass value="1"/>
      <inertia ixx="0.01333333333" ixy="0" ixz="0" iyy="0.01333333333" iyz="0" izz="5e-05"/>
    </inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><cylinder radius="0.01" length="0.4"/></geometry></visual>
  </link>
  <joint name="right_hip" type="revolute">
    <parent link="pelvis"/><child link="right_leg"/>
    <origin xyz="-0.08 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="20" velocity="20"/>
  </joint>
  <link name="right_foot">
    <inertial>
      <origin xyz="0 0 0.005"/>
      <mass value="0.25"/>
      <inertia ixx="0.0003020833333" ixy="0" ixz="0" iyy="7.708333333e-05" iyz="0" izz="0.000375"/>
    </inertial>
    <visual><origin xyz="0 0 0.005"/><geometry><box size="0.06 0.12 0.01"/></geometry></visual>
    <collision><origin xyz="0 0 0.005"/><geometry><box size="0.06 0.12 0.01"/></geometry></collision>
  </link>
  <joint name="right_ankle" type="revolute">
    <parent link="right_leg"/><child link="right_foot"/>
    <origin xyz="0 0 -0.4"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="5" velocity="20"/>
  </joint>

  <link name="left_leg">
    <inertial>
      <origin xyz="0 0 -0.2"/>
      <mass value="1"/>
      <inertia ixx="0.01333333333" ixy="0" ixz="0" iyy="0.01333333333" iyz="0" izz="5e-05"/>
    </inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><cylinder radius="0.01" length="0.4"/></geometry></visual>
  </link>
  <joint name="left_hip" type="revolute">
    <parent link="pelvis"/><child link="left_leg"/>
    <origin xyz="0.08 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="20" velocity="20"/>
  </joint>
  <link name="left_foot">
    <inertial>
      <origin xyz="0 0 0.005"/>
      <mass value="0.25"/>
      <inertia ixx="0.0003020833333" ixy="0" ixz="0" iyy="7.708333333e-05" iyz="0" izz="0.000375"/>
    </inertial>
    <visual><origin xyz="0 0 0.005"/><geometry><box size="0.06 0.12 0.01"/></geometry></visual>
    <collision><origin xyz="0 0 0.005"/><geometry><box size="0.06 0.12 0.01"/></geometry></collision>
  </link>
  <joint name="left_ankle" type="revolute">
    <parent link="left_leg"/><child link="left_foot"/>
    <origin xyz="0 0 -0.4"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="5" velocity="20"/>
  </joint>

  <ros2_control name="section5_open" type="system">
    <hardware>
      <plugin>mock_components/GenericSystem</plugin>
      <param name="calculate_dynamics">false</param>
    </hardware>
    <joint name="right_ankle">
      <command_interface name="effort"><param name="min">-5</param><param name="max">5</param></command_interface>
      <state_interface name="position"><param name="initial_value">-0.100167</param></state_interface>
      <state_interface name="velocity"><param name="initial_value">0</param></state_interface>
      <state_interface name="effort"><param name="initial_value">0</param></state_interface>
    </joint>
    <joint name="right_hip">
      <command_interface name="effort"><param name="min">-20</param><param name="max">20</param></command_interface>
      <state_interface name="position"><param name="initial_value">0.100167</param></state_interface>
      <state_interface name="velocity"><param name="initial_value">0</param></state_interface>
      <state_interface name="effort"><param name="initial_value">0</param></state_interface>
    </joint>
    <joint name="left_hip">
      <command_interface name="effort"><param name="min">-20</param><param name="max">20</param></command_interface>
      <state_interface name="position"><param name="initial_value">-0.100167</param></state_interface>
      <state_interface name="velocity"><param name="initial_value">0</param></state_interface>
      <state_interface name="effort"><param name="initial_value">0</param></state_interface>
    </joint>
    <joint name="left_ankle">
      <command_interface name="effort"><param name="min">-5</param><param name="max">5</param></command_interface>
      <state_interface name="position"><param name="initial_value">0.100167</param></state_interface>
      <state_interface name="velocity"><param name="initial_value">0</param></state_interface>
      <state_interface name="effort"><param name="initial_value">0</param></state_interface>
    </joint>
    <sensor name="right_outer_load_cell">
      <state_interface name="force.z"><param name="initial_value">12.2625</param></state_interface>
      <param name="frame_id">right_foot</param>
      <param name="x">-0.03</param>
    </sensor>
    <sensor name="right_inner_load_cell">
      <state_interface name="force.z"><param name="initial_value">12.2625</param></state_interface>
      <param name="frame_id">right_foot</param>
      <param name="x">0.03</param>
    </sensor>
    <sensor name="left_inner_load_cell">
      <state_interface name="force.z"><param name="initial_value">12.2625</param></state_interface>
      <param name="frame_id">left_foot</param>
      <param name="x">-0.03</param>
    </sensor>
    <sensor name="left_outer_load_cell">
      <state_interface name="force.z"><param name="initial_value">12.2625</param></state_interface>
      <param name="frame_id">left_foot</param>
      <param name="x">0.03</param>
    </sensor>
  </ros2_control>
</robot>
