# Section 5's robot experiment (Ito et al., IFAC 2003): legs slightly open, the ankles 24 cm apart,
# knees locked, ankles free, real sensors, the paper's schedule. Layered over the real sensors
# of config/realistic.yaml:
#   .venv/bin/cop-balance run --out out/section5_open --params-file config/realistic.yaml --params-file config/section5_open.yaml
# The robot: config/robots/section5_open.yaml (its URDF next to it). Gains: a triple pole at
# -7 1/s on its linear model with the preset's delays, lag, CoP filter and observer, rounded:
#   cop-balance gains --robot config/robots/section5_open.urdf --pole 7 --observer-pole 15 \
#     --sensor-delay 0.002 --command-delay 0.002 --actuator-time-constant 0.005 --cop-filter-hz 6
cop_balance_sim:
  ros__parameters:
    robot_description_file: config/robots/section5_open.urdf

cop_balance_controller:
  ros__parameters:
    kp: 87.97                 # [N m/rad]
    kd: 16.849                # [N m s/rad]
    kf: 620.6                 # [N m/(m s)]
