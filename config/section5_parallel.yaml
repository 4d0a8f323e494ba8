# Section 5's robot experiment (Ito et al., IFAC 2003): legs parallel (ankles as far apart as the hips, 16 cm): "which make the balance more difficult",
# knees locked, ankles free, real sensors, the paper's schedule. Layered over the real sensors
# of config/realistic.yaml:
#   .venv/bin/cop-balance run --out out/section5_parallel --params-file config/realistic.yaml --params-file config/section5_parallel.yaml
# The robot: config/robots/section5_parallel.yaml (its URDF next to it). Gains: a triple pole at
# -6 1/s on its linear model with the preset's delays, lag, CoP filter and observer, rounded:
#   cop-balance gains --robot config/robots/section5_parallel.urdf --pole 6 --observer-pole 15 \
#     --sensor-delay 0.002 --command-delay 0.002 --actuator-time-constant 0.005 --cop-filter-hz 6
# Why -6 and not the open stance's -7: with free ankles the CoP can only be between the ankles,
# +/-x_f = +/-80 mm here (120 mm open), and the CoP first swings the wrong way after a change of
# P_d (the non-minimum-phase zero of eq. 46): 0.40 of the step at -7, 0.29 at -6 (the linear
# model's step response, model.cop_step_response). The paper's 80 mm steps then reach -72 mm
# at -7 (a foot left with 0.6 N in the simulation: a fall by the metrics) and -63 mm at -6.
cop_balance_sim:
  ros__parameters:
    robot_description_file: config/robots/section5_parallel.urdf

cop_balance_controller:
  ros__parameters:
    kp: 68.45                 # [N m/rad]
    kd: 13.157                # [N m s/rad]
    kf: 390.9                 # [N m/(m s)]
