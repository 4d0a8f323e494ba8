# Where the paper's gains work: K_p x K_f at the shipped K_d (14.59 N m s/rad), the paper
# scenario's first 6 s on MuJoCo. bench/gain_map.py draws it with the linear model's stability
# boundary (docs/engines.md, "Studies").
#   .venv/bin/cop-balance study config/studies/gain_map.yaml -o out/gain_map
duration: 6.0
base:
  cop_balance_sim:
    ros__parameters:
      engine: mujoco
grid:
  cop_balance_controller.kp: [5.0, 10.0, 15.0, 25.0, 50.0, 100.0, 200.0, 400.0]
  cop_balance_controller.kf: [100.0, 300.0, 600.0, 1000.0, 1500.0, 2000.0, 2500.0, 3500.0]
