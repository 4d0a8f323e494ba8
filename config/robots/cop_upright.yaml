# The sagittal body-on-foot model of section 2 of Ito et al. (IFAC 2003), sized after the robot
# of section 5 (total 5.0 kg, hip about 0.40 m high, feet 0.12 m long); its URDF, the shipped
# default cop_balance_sim/cop_balance_sim/urdf/upright_biped.urdf, is written from this file.
plant: upright
name: cop_upright
body_mass: 4.5          # M, everything above the foot [kg]
body_com_height: 0.30   # L, ankle to the body's CoG [m]
body_inertia: 0.465     # I about the ankle: M L^2 + 0.06 about its CoG [kg m^2]
foot_mass: 0.5          # m [kg]
foot_half_length: 0.06  # l, ankle to heel / toe [m]
ankle_effort_limit: 20.0    # [N m]
