# The robot of the paper's section 5 (Ito et al., IFAC 2003), legs slightly open: the ankles 24 cm apart (x_f = 0.12 m = l_B + L sin theta_A0).
# From the text: knees, hip pitch and yaw and ankle pitch locked (the 5-link frontal model),
# hips 16 cm apart, feet 6 cm wide, about 5.0 kgf, hip joints about 40 cm above the ground
# (the model's ankles sit at zero height, so L = 0.40 m). The mass split is not given: section
# 4's proportions (body half, legs 1/5 each, feet 1/20 each), each leg's CoG at mid-length.
# URDF: config/robots/section5_open.urdf, written by
#   cop-balance robot urdf config/robots/section5_open.yaml -o config/robots/section5_open.urdf
plant: double_support
name: section5_open
body_mass: 2.5          # M [kg]
leg_mass: 1.0           # m, each [kg]
foot_mass: 0.25         # m_f, each [kg]
leg_length: 0.40        # L [m]
leg_com: 0.20           # l [m]
hip_half_width: 0.08    # l_B [m]
foot_half_width: 0.03   # l_f [m]
initial_ankle_angle: 0.100167   # theta_A0 [rad]
hip_effort_limit: 20.0      # [N m] (as cop_biped: the paper gives none)
ankle_effort_limit: 5.0     # [N m]
