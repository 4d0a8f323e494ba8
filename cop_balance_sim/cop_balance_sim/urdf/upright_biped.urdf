<?xml version="1.0"?>
<!-- Sagittal body-on-foot model of Ito et al. (IFAC 2003), section 2 (Fig. 1a), sized after the
     robot of section 5 (total 5.0 kg, hip about 0.40 m high, feet 0.12 m long):
     frame x forward (toe), z up, the ankle turns about +y, theta = the joint angle (body lean
     towards the toe; CoG at x = L sin(theta), z = L cos(theta)).
     Body: M = 4.5 kg (everything above the feet), CoG at L = 0.30 m above the ankle,
     I = 0.465 kg m^2 about the ankle (M L^2 = 0.405 plus 0.060 about its own CoG).
     Foot: m = 0.5 kg, a 0.12 x 0.06 x 0.01 m box, ankle at its middle at sole height (the
     paper's "zero height"), heel and toe at x = -l and +l with l = 0.06 m.
     Only the foot collides. -->
<robot name="cop_upright">
  <link name="foot">
    <inertial>
      <origin xyz="0 0 0.005"/>
      <mass value="0.5"/>
      <inertia ixx="0.00015417" ixy="0" ixz="0" iyy="0.00060417" iyz="0" izz="0.00075"/>
    </inertial>
    <visual><origin xyz="0 0 0.005"/><geometry><box size="0.12 0.06 0.01"/></geometry></visual>
    <collision><origin xyz="0 0 0.005"/><geometry><box size="0.12 0.06 0.01"/></geometry></collision>
  </link>

  <link name="body">
    <inertial>
      <origin xyz="0 0 0.30"/>
      <mass value="4.5"/>
      <inertia ixx="0.06" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.002"/>
    </inertial>
    <visual><origin xyz="0 0 0.20"/><geometry><box size="0.04 0.10 0.40"/></geometry></visual>
  </link>
  <joint name="ankle" type="revolute">
    <parent link="foot"/><child link="body"/>
    <origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="1.0" effort="20" velocity="20"/>
  </joint>
</robot>
