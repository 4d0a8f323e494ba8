<?xml version="1.0"?>
<!-- Five-link frontal-plane biped of Ito et al. (IFAC 2003), section 4.
     Frame: x lateral (left positive), z up, y the sagittal axis; every joint turns about +y.
     Masses: body M = 2.5 kg, legs m = 1.0 kg, feet m_f = 0.25 kg (total 5.0 kg).
     Legs L = 0.34 m with their CoG at l = 0.17 m from the ankle; hips 2 l_B = 0.16 m apart;
     feet 2 l_f = 0.06 m wide, 0.12 m long, 0.01 m thick, ankle axis at sole height (the paper's
     "ankle at zero height"). Only the feet collide. Inertias: body a 0.16 x 0.06 x 0.04 m box,
     legs slender rods (m L^2 / 12), feet boxes. -->
<robot name="cop_biped">
  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0010833" ixy="0" ixz="0" iyy="0.0056667" iyz="0" izz="0.0060833"/>
    </inertial>
    <visual><geometry><box size="0.16 0.06 0.04"/></geometry></visual>
  </link>

  <link name="right_leg">
    <inertial>
      <origin xyz="0 0 -0.17"/>
      <mass value="1.0"/>
      <inertia ixx="0.0096333" ixy="0" ixz="0" iyy="0.0096333" iyz="0" izz="0.00005"/>
    </inertial>
    <visual><origin xyz="0 0 -0.17"/><geometry><cylinder radius="0.01" length="0.34"/></geometry></visual>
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
      <inertia ixx="0.0003021" ixy="0" ixz="0" iyy="0.0000771" iyz="0" izz="0.000375"/>
    </inertial>
    <visual><origin xyz="0 0 0.005"/><geometry><box size="0.06 0.12 0.01"/></geometry></visual>
    <collision><origin xyz="0 0 0.005"/><geometry><box size="0.06 0.12 0.01"/></geometry></collision>
  </link>
  <joint name="right_ankle" type="revolute">
    <parent link="right_leg"/><child link="right_foot"/>
    <origin xyz="0 0 -0.34"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="5" velocity="20"/>
  </joint>

  <link name="left_leg">
    <inertial>
      <origin xyz="0 0 -0.17"/>
      <mass value="1.0"/>
      <inertia ixx="0.0096333" ixy="0" ixz="0" iyy="0.0096333" iyz="0" izz="0.00005"/>
    </inertial>
    <visual><origin xyz="0 0 -0.17"/><geometry><cylinder radius="0.01" length="0.34"/></geometry></visual>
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
      <inertia ixx="0.0003021" ixy="0" ixz="0" iyy="0.0000771" iyz="0" izz="0.000375"/>
    </inertial>
    <visual><origin xyz="0 0 0.005"/><geometry><box size="0.06 0.12 0.01"/></geometry></visual>
    <collision><origin xyz="0 0 0.005"/><geometry><box size="0.06 0.12 0.01"/></geometry></collision>
  </link>
  <joint name="left_ankle" type="revolute">
    <parent link="left_leg"/><child link="left_foot"/>
    <origin xyz="0 0 -0.34"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="5" velocity="20"/>
  </joint>
</robot>
