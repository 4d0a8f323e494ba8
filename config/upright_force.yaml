# Upright model under the largest constant force of the issue: F_x = 0.1 M g forward,
# F_y = 0.2 M g up (M of config/robots/cop_upright.yaml). Layer over cop_balance.yaml and upright.yaml. The body leans
# to theta_f = atan2(-F_x, M g - F_y) = -0.12435 rad (eq. 3) with F_H = F_T.
cop_balance_sim:
  ros__parameters:
    external_force_x: 4.4145
    external_force_y: 8.829
