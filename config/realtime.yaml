# The sim in real time, as a hardware driver runs: a steady 1 kHz loop that holds the robot at
# its initial posture until the first command, then applies the newest command each step (the
# last one for at most command_timeout, then zero effort). Layer over cop_balance.yaml:
#   cop-balance run --params-file config/realtime.yaml
cop_balance_sim:
  ros__parameters:
    mode: realtime
