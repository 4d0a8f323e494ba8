# Real sensors and actuators of a small robot of this size, and the controller settings that
# hold the paper scenario with them:
#   .venv/bin/cop-balance run --out out/realistic --params-file config/realistic.yaml
# Layered over config/cop_balance.yaml. Where the numbers come from:
# - Load cells: small strain-gauge beam cells of 5-10 kg range (2 mV/V) read by a 24-bit
#   bridge ADC at 1 kSPS. Data sheets of such cells give a combined error (non-linearity,
#   hysteresis, repeatability) of 0.02-0.05 % of rated output, creep 0.03 %/30 min and a
#   zero balance of a few % that is tared off; what taring leaves is drift and creep of a few
#   tenths of a newton. 0.05 N rms noise per sample (0.05 % of a 10 kg range at 1 kHz), bias
#   +/-0.1-0.3 N after taring, 2 % gain errors (uncalibrated cells: the rated output is
#   specified to +/-10 %, a one-point calibration leaves about 2 %), 5 mN resolution, and a
#   200 Hz bandwidth (a sinc filter's -3 dB point is about 0.26 of its output rate).
#   The biases and scale errors below are one robot's: the median of 1000 uniform draws
#   within +/-0.3 N and +/-2 % per cell, by the offset of the true CoP they imply (0.89 mm;
#   the draws' 5-95 % range 0.22-1.90 mm, the worst aligned pattern 4.03 mm: no controller
#   that sees only its cells can hold the true CoP within 2 mm of P_d there):
#   .venv/bin/python bench/cell_errors.py
# - Encoders: 14-bit absolute magnetic encoders on the joints (ams AS5048A: 14 bit,
#   0.0219 deg per count; Dynamixel X servos carry a 12-bit AS5601, 4096 per revolution),
#   no velocity sensor: the velocity is the finite difference of the counts over one step
#   (0.38 rad/s per count at 1 kHz).
# - Delays: 2 ms from sensor to controller and 2 ms from controller to motor (a serial bus at
#   a few Mbit/s with one read and one write transaction per 1 ms cycle, plus scheduling).
# - Actuators: 5 ms first-order lag from commanded to applied torque (a small DC motor's
#   current loop, PWM and gear train of a hobby servo).
#
# What the controller needs for it (tests/e2e/test_impairments.py runs this file through the
# nodes; docs/sensors.md gives the figures):
# - observer_pole 15: phi and phi_dot from the sway observer (cop_balance_controller.cop_feedback.
#   SwayObserver: the reduced model driven by the commanded tau_phi, corrected by the
#   encoders' phi) instead of the encoders through a low-pass. The counts (0.38 mrad) and
#   their finite-difference rate (0.38 rad/s per count at 1 kHz) reach tau_phi through K_p and
#   K_d, and the CoP answers hip torque at once (about 20 mm per N m): a 6 Hz filter on
#   phi_dot left the CoP settling in up to 3 s at 0.1 N of cell noise (bench/estimation.py).
# - cop_filter_hz 6: the CoP the integral and /cop/measured use.
# - Gains designed for a triple pole at -7 1/s (cop-balance gains --pole 7) instead of -8:
#   faster gains lose phase margin with the delays and the lag (cop-balance gains with these
#   settings: phase margin 15 deg, delay margin 23 ms, gain margin 1.8).
# - ankle_mode free (hips only, as the paper's robot in section 5): the distributed ankle
#   torques move each foot's CoP towards its edges, and their noise moves it directly; with
#   the ankles free the smallest edge load stays above 2 N instead of reaching 0.
cop_balance_sim:
  ros__parameters:
    load_cell_noise_std: 0.05                          # [N] per sample and cell
    load_cell_bias: [-0.21, -0.11, -0.01, -0.13]           # [N] RO, RI, LI, LO after taring
    load_cell_scale_error: [-0.003, 0.008, 0.011, 0.004]   # reads 0.3 % low ... 1.1 % high
    load_cell_bandwidth_hz: 200.0                      # [Hz]
    load_cell_resolution: 0.005                        # [N]
    encoder_resolution: 0.000383495                    # [rad] 2 pi / 2^14
    velocity_source: finite_difference
    sensor_delay: 0.002                                # [s]
    command_delay: 0.002                               # [s]
    actuator_time_constant: 0.005                      # [s]
    noise_seed: 1

cop_balance_controller:
  ros__parameters:
    kp: 65.44                 # [N m/rad]   triple pole at -7 1/s, rounded
    kd: 11.576                # [N m s/rad]
    kf: 527.6                 # [N m/(m s)]
    ankle_mode: free
    cop_filter_hz: 6.0        # [Hz]
    observer_pole: 15.0       # [1/s] (velocity_filter_hz stays 0)
    # The hardware's delays and lag, for the stability check and the margins it logs.
    sensor_delay: 0.002       # [s]
    command_delay: 0.002      # [s]
    actuator_time_constant: 0.005  # [s]
