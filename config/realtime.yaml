# The sim in real time, as a hardware driver runs: a steady 1 kHz loop that holds the robot at
# its initial posture until the first command, then applies the newest command each step (the
# last one for at most command_timeout, then zero effort). Layer over cop_balance.yaml:
#   cop-balance run --params-file config/realtime.yaml
cop_balance_sim:
  ros__parameters:
    mode: realtime
    # The MuJoCo engine: a step costs about a tenth of pybullet's (30 against 300 us, measured
    # side by side in one process on a slow spell of this machine), which a 1 ms cycle that
    # also publishes seven messages needs; with pybullet the loop fell behind real time
    # whenever the machine slowed (the sim's stamps advanced 0.75-0.9 s per s).
    engine: mujoco
    # As ros2_control_node runs its loop: SCHED_FIFO for the thread that steps, memory locked,
    # and both loops (this and the controller's) on core 1, so the recorder, markers node and
    # trajectory have core 0 (cop_balance_msgs_py/realtime.py; each node logs what it got, and
    # warns and goes on where the system does not allow it). On this 2-core machine, 10 s runs
    # side by side: deadline misses 31.6 % with none of it, 13.7-18.5 % with FIFO on both cores
    # (the two loops, about 60 % of a core each in Python, then starved the recorder: a bag lost
    # 200 samples of a stream), 5.1-6.4 % pinned, nothing lost.
    thread_priority: 50
    lock_memory: true
    cpu_affinity: 1

cop_balance_controller:
  ros__parameters:
    thread_priority: 50
    lock_memory: true
    cpu_affinity: 1
