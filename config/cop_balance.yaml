# What the paper's deployment sets over the nodes' declared defaults (a standard ROS 2
# parameter file; every parameter with its default, unit and range: docs/parameters.md).
# Layer your own file on top with `cop-balance run --params-file my.yaml` or
# `--ros-args --params-file my.yaml`.
cop_balance_controller:
  ros__parameters:
    use_sim_time: true
    # The paper's robot's gains: a triple closed-loop pole at s = -8 1/s on the linearized
    # model at phi = 0 (cop-balance gains --pole 8), rounded; these rounded values put the
    # poles at -8.41 +/- 0.84j and -7.16 1/s (cop-balance gains --gains 81.89 14.59 787.5).
    # Unset, the controller designs gains for the robot its description describes.
    kp: 81.89                 # [N m/rad]
    kd: 14.59                 # [N m s/rad]
    kf: 787.5                 # [N m/(m s)]

cop_balance_trajectory:
  ros__parameters:
    use_sim_time: true

cop_balance_recorder:
  ros__parameters:
    use_sim_time: true
