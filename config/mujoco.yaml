# The MuJoCo engine for the sim (double support); everything else as in cop_balance.yaml.
#   .venv/bin/cop-balance run --out out/mujoco --params-file config/mujoco.yaml
cop_balance_sim:
  ros__parameters:
    engine: mujoco
