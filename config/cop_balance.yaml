# What the paper's deployment sets over the nodes' declared defaults (a standard ROS 2
# parameter file; every parameter with its default, unit and range: docs/parameters.md).
# Layer your own file on top with `cop-balance run --params-file my.yaml` or
# `--ros-args --params-file my.yaml`.
cop_balance_controller:
  ros__parameters:
    use_sim_time: true
    # No gains: the controller designs K_p, K_d, K_f for the robot its description describes
    # (a triple closed-loop pole at -1.4894 / sqrt(L / g) on the linearized model at phi = 0;
    # -8.0 1/s and kp 81.8953, kd 14.5951, kf 787.575 for the paper's robot:
    # cop-balance gains), logs them with the loop's poles and margins and sets them, so
    # `ros2 param get /cop_balance_controller kp` shows them. A file of yours that sets them
    # is checked on that robot's loop instead.

cop_balance_trajectory:
  ros__parameters:
    use_sim_time: true

cop_balance_recorder:
  ros__parameters:
    use_sim_time: true
