# Fig. 3 / Fig. 4 case of the paper: constant lateral force F_x = 0.1 M g on the body
# (M = 2.5 kg, g = 9.81 m/s^2: 2.4525 N towards the left foot).
cop_balance_sim:
  ros__parameters:
    external_force_x: 2.4525
