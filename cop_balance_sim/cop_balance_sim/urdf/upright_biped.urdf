<?xml version="1.0"?>
<!-- cop_upright: sagittal body-on-foot model of Ito et al. (IFAC 2003), section 2, written
     by `cop-balance robot urdf` from its dimension file (edit that, not this).
     Frame: x forward (toe), z up, the ankle turns about +y; theta = the joint angle.
     M = 4.5 kg, L = 0.3 m, I = 0.465 kg m^2 about the ankle, m = 0.5 kg,
     l = 0.06 m (heel and toe at -l, +l; ankle at sole height). Only the foot collides. -->
<robot name="cop_upright">
  <link name="foot">
    <inertial>
      <origin xyz="0 0 0.005"/>
      <mass value="0.5"/>
      <inertia ixx="0.0001541666667" ixy="0" ixz="0" iyy="0.0006041666667" iyz="0" izz="0.00075"/>
    </inertial>
    <visual><origin xyz="0 0 0.005"/><geometry><box size="0.12 0.06 0.01"/></geometry></visual>
    <collision><origin xyz="0 0 0.005"/><geometry><box size="0.12 0.06 0.01"/></geometry></collision>
  </link>

  <link name="body">
    <inertial>
      <origin xyz="0 0 0.3"/>
      <mass value="4.5"/>
      <inertia ixx="0.06" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.00435"/>
    </inertial>
    <visual><origin xyz="0 0 0.2"/><geometry><box size="0.04 0.1 0.4"/></geometry></visual>
  </link>
  <joint name="ankle" type="revolute">
    <parent link="foot"/><child link="body"/>
    <origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="1.0" effort="20" velocity="20"/>
  </joint>

  <ros2_control name="cop_upright" type="system">
    <hardware>
      <plugin>mock_components/GenericSystem</plugin>
      <param name="calculate_dynamics">false</param>
    </hardware>
    <joint name="ankle">
      <command_interface name="effort"><param name="min">-20</param><param name="max">20</param></command_interface>
      <state_interface name="position"><param name="initial_value">0</param></state_interface>
      <state_interface name="velocity"><param name="initial_value">0</param></state_interface>
      <state_interface name="effort"><param name="initial_value">0</param></state_interface>
    </joint>
    <sensor name="heel_load_cell">
      <state_interface name="force.z"><param name="initial_value">24.525</param></state_interface>
      <param name="frame_id">foot</param>
      <param name="x">-0.06</param>
    </sensor>
    <sensor name="toe_load_cell">
      <state_interface name="force.z"><param name="initial_value">24.525</param></state_interface>
      <param name="frame_id">foot</param>
      <param name="x">0.06</param>
    </sensor>
  </ros2_control>
</robot>
