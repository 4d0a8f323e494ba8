# The upright posture control of section 2 on the sagittal body-on-foot model
# (cop_balance_sim/urdf/upright_biped.urdf, written from config/robots/cop_upright.yaml).
# Layer over cop_balance.yaml:
#   cop-balance run --params-file config/upright.yaml
# Gains: `cop-balance gains --plant upright --pole 4` (triple pole at -4 1/s, A = M g); they
# satisfy the theorem's conditions (5)-(7).
cop_balance_sim:
  ros__parameters:
    plant: upright
cop_balance_controller:
  ros__parameters:
    plant: upright
    kp: 35.5635               # [N m/rad]
    kd: 6.62492               # [N m s/rad]
    kf: 0.134828              # [m/s] on int (F_H - F_T) dt
    theta_desired: 0.0        # [rad]
    integral_limit: 50.0      # [N s]
    max_joint_angle: 1.5      # [rad]
cop_balance_trajectory:
  ros__parameters:
    schedule_times: [0.0]     # P_d = 0: F_H = F_T, eq. (4)
    schedule_positions: [0.0]
