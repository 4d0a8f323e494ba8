# A biped about five times heavier (25 kg) and 1.5 times taller than the paper's robot: masses
# x5, lengths x1.5, effort limits x7.5 (m g L). URDF: config/robots/heavy_biped.urdf, written by
#   cop-balance robot urdf config/robots/heavy_biped.yaml -o config/robots/heavy_biped.urdf
plant: double_support
name: heavy_biped
body_mass: 12.5         # M [kg]
leg_mass: 5.0           # m, each [kg]
foot_mass: 1.25         # m_f, each [kg]
leg_length: 0.51        # L [m]
leg_com: 0.255          # l [m]
hip_half_width: 0.12    # l_B [m]
foot_half_width: 0.045  # l_f [m]
initial_ankle_angle: 0.05   # theta_A0 [rad]
hip_effort_limit: 150.0     # [N m]
ankle_effort_limit: 37.5    # [N m]
