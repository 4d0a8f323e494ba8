# Template for a real robot: the ros2_control controllers that publish and consume the
# cop_balance topic contract (controller_manager parameters, standard format).
#
# Hardware interfaces expected from the robot's <ros2_control> URDF tag:
#   joints right_ankle, right_hip, left_hip, left_ankle: command interface effort;
#                                                      state interfaces position, velocity, effort
#   sensors right_outer_load_cell, right_inner_load_cell, left_inner_load_cell,
#           left_outer_load_cell: state interface force.z (single-axis load cells) [N]
#
# Topic remapping onto the contract (e.g. in the launch file of the robot):
#   /right_outer_broadcaster/wrench -> /foot_forces/right_outer   (likewise the other three)
#   /effort_controller/commands is the contract name already; /joint_states likewise.
# Then run cop_balance_controller's controller_node and trajectory_node unchanged, and check the
# stack with `cop-balance check-driver` (with the controllers active, before the balance
# controller runs).
controller_manager:
  ros__parameters:
    update_rate: 1000  # Hz, the contract's nominal rate

    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster

    effort_controller:
      type: effort_controllers/JointGroupEffortController

    right_outer_broadcaster:
      type: force_torque_sensor_broadcaster/ForceTorqueSensorBroadcaster
    right_inner_broadcaster:
      type: force_torque_sensor_broadcaster/ForceTorqueSensorBroadcaster
    left_inner_broadcaster:
      type: force_torque_sensor_broadcaster/ForceTorqueSensorBroadcaster
    left_outer_broadcaster:
      type: force_torque_sensor_broadcaster/ForceTorqueSensorBroadcaster

effort_controller:
  ros__parameters:
    # Contract order: the command's data[i] is the effort of joints[i] [N m].
    joints:
      - right_ankle
      - right_hip
      - left_hip
      - left_ankle

right_outer_broadcaster:
  ros__parameters:
    frame_id: right_outer_load_cell
    interface_names:
      force:
        z: right_outer_load_cell/force.z

right_inner_broadcaster:
  ros__parameters:
    frame_id: right_inner_load_cell
    interface_names:
      force:
        z: right_inner_load_cell/force.z

left_inner_broadcaster:
  ros__parameters:
    frame_id: left_inner_load_cell
    interface_names:
      force:
        z: left_inner_load_cell/force.z

left_outer_broadcaster:
  ros__parameters:
    frame_id: left_outer_load_cell
    interface_names:
      force:
        z: left_outer_load_cell/force.z
