# A real robot (a ros2_control stack or any driver of the topic contract): no /clock, so the
# controller, the trajectory and the recorder run on wall time. Layer over cop_balance.yaml:
#   cop-balance run --no-sim --params-file config/hardware.yaml
# with the driver already streaming (docs/hardware.md).
# The trajectory's schedule starts when the trajectory node starts (run --no-sim starts it
# once the controller commands).
cop_balance_controller:
  ros__parameters:
    use_sim_time: false
    # The control step as ros2_control_node runs its loop: SCHED_FIFO 50, memory locked (the
    # node logs what it got and warns where the system does not allow it).
    thread_priority: 50
    lock_memory: true
    # A robot's loop has delays the sim's lockstep has not (a controller manager's cycle or
    # two between a sample and its command): at the 80 mm steps of the paper's schedule the
    # ankles' share of tau_phi at 0.8 of the foot half width unloaded an edge to 0.01 N
    # behind the genuine controller manager with the sim as its hardware (500 Hz); at 0.6 the
    # smallest edge force was 1.3 N, settling and errors unchanged (docs/hardware.md).
    ankle_margin: 0.6
cop_balance_trajectory:
  ros__parameters:
    use_sim_time: false
cop_balance_recorder:
  ros__parameters:
    use_sim_time: false
