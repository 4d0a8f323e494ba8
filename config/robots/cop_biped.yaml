# The robot of section 4 of Ito et al. (IFAC 2003) (total 5.0 kg); its URDF, the shipped default
# cop_balance_sim/cop_balance_sim/urdf/cop_biped.urdf, is written from this file:
#   cop-balance robot urdf config/robots/cop_biped.yaml -o cop_balance_sim/cop_balance_sim/urdf/cop_biped.urdf
plant: double_support
name: cop_biped
body_mass: 2.5          # M [kg]
leg_mass: 1.0           # m, each [kg]
foot_mass: 0.25         # m_f, each [kg]
leg_length: 0.34        # L, ankle to hip [m]
leg_com: 0.17           # l, ankle to the leg's CoG [m]
hip_half_width: 0.08    # l_B [m]
foot_half_width: 0.03   # l_f, ankle to a side edge [m]
initial_ankle_angle: 0.05   # theta_A0 [rad]
hip_effort_limit: 20.0  # [N m]
ankle_effort_limit: 5.0 # [N m]
