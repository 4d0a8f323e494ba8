# A servo-sized biped (1.2 kg, legs 0.16 m), hobby-servo torques. URDF:
# config/robots/servo_biped.urdf, written by
#   cop-balance robot urdf config/robots/servo_biped.yaml -o config/robots/servo_biped.urdf
plant: double_support
name: servo_biped
body_mass: 0.6          # M [kg]
leg_mass: 0.24          # m, each [kg]
foot_mass: 0.06         # m_f, each [kg]
leg_length: 0.16        # L [m]
leg_com: 0.08           # l [m]
hip_half_width: 0.04    # l_B [m]
foot_half_width: 0.015  # l_f [m]
initial_ankle_angle: 0.05   # theta_A0 [rad]
hip_effort_limit: 2.0       # [N m]
ankle_effort_limit: 0.6     # [N m]
