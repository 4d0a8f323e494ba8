# Default parameters of the four cop_balance nodes (standard ROS 2 parameter file).
# Layer your own file on top with `cop-balance run --params-file my.yaml` or
# `--ros-args --params-file my.yaml`.
cop_balance_sim:
  ros__parameters:
    model: double_support     # double_support | upright (see upright.yaml)
    mode: lockstep            # lockstep | realtime
    rate_hz: 1000.0           # [Hz]
    solver_iterations: 100
    friction: 1.0
    # The robot: its URDF (robot_description text, or robot_description_file); empty: the
    # shipped robot of the model (cop_balance_sim/urdf, written from config/robots/*.yaml).
    robot_description_file: ''
    external_force_x: 0.0     # [N], + towards the left foot
    external_force_y: 0.0     # [N], + up
    ground_slope: 0.0         # [rad], ground rising to the left
    command_timeout: 0.1      # [s] realtime: then zero effort (watchdog)
    wait_log_period: 5.0      # [s] lockstep: say so while waiting for a command
    resend_period: 0.5        # [s] lockstep: offer the pending sample again

cop_balance_controller:
  ros__parameters:
    use_sim_time: true
    model: double_support     # double_support | upright (see upright.yaml)
    # Designed as a triple closed-loop pole at s = -8 1/s on the linearized model at phi = 0
    # (cop-balance gains --pole 8) and rounded; these rounded values put the poles at
    # -8.41 +/- 0.84j and -7.16 1/s (cop-balance gains --gains 81.89 14.59 787.5).
    kp: 81.89                 # [N m/rad]
    kd: 14.59                 # [N m s/rad]
    kf: 787.5                 # [N m/(m s)]
    phi_desired: 0.0          # [rad]
    # The law: cop_feedback (the paper's, eq. 26); joint_trajectory or zmp_stabilizer, the
    # baselines it is compared with (docs/laws.md, "Against the alternatives"). Their joint PD gives
    # the sway a natural frequency of 20 rad/s, critically damped (baselines.joint_pd_gains);
    # the damping control's time constant is hrpsys-base's default.
    law: cop_feedback
    joint_kp: 31.97           # [N m/rad]
    joint_kd: 2.96            # [N m s/rad]
    move_time: 0.6            # [s] minimum-jerk move between static postures
    zmp_damping: 8.0          # [N m s/rad]
    zmp_time_constant: 1.5    # [s]
    max_correction: 0.3       # [rad]
    ankle_mode: distribute    # distribute | free
    ankle_margin: 0.8
    hip_effort_limit: 0.0     # [N m] 0: the robot description's limit
    ankle_effort_limit: 0.0   # [N m] 0: the robot description's limit
    integral_limit: 0.05      # [m s]
    min_total_force: 5.0      # [N]
    cop_margin: 0.005         # [m]
    allow_unstable_gains: false
    # The robot (geometry, masses, joints, limits) comes from its description: the
    # robot_description parameter, else the robot_description topic the sim publishes.
    # x_f, l_f, L, l_B and robot_mass are read-only parameters showing what was derived.
    # Fault handling (docs/faults.md).
    max_corner_force: 1000.0  # [N] beyond: a sensor fault
    min_corner_force: -1.0    # [N] below: a sensor fault (0 to this: tared-cell noise)
    max_joint_speed: 100.0    # [rad/s]
    max_joint_angle: 6.2832   # [rad]
    sensor_timeout: 0.1       # [s] no complete sample: safe mode
    max_stamp_jump: 1.0       # [s]
    diagnostics_period: 0.5   # [s]
    episode_hold: 0.5         # [s]

cop_balance_trajectory:
  ros__parameters:
    use_sim_time: true
    # The paper's scenario: left, right, left and hold, within 10 s.
    schedule_times: [0.0, 0.5, 3.5, 6.5]          # [s]
    schedule_positions: [0.0, 0.04, -0.04, 0.04]  # [m]
    ramp_time: 0.0            # [s]
    publish_rate_hz: 100.0    # [Hz]

cop_balance_recorder:
  ros__parameters:
    use_sim_time: true
    flush_period: 0.05        # [s] a SIGKILL loses at most about this much
