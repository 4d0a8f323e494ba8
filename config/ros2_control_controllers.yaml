# Template for a real robot: the ros2_control controllers that publish and consume the
# cop_balance topic contract (controller_manager parameters, standard format).
#
# Hardware interfaces expected from the robot's <ros2_control> URDF tag:
#   joints right_ankle, right_hip, left_hip, left_ankle: command interface effort;
#                                                      state interfaces position, velocity, effort
#   sensors right_outer_load_cell, right_inner_load_cell, left_inner_load_cell,
#           left_outer_load_cell: state interface force.z (single-axis load cells) [N]
#
# Topic remapping onto the contract, by each broadcaster's spawner (remaps given to
# ros2_control_node are deprecated on Jazzy):
#   ros2 run controller_manager spawner right_outer_broadcaster \
#       --controller-ros-args "-r ~/wrench:=/foot_forces/right_outer"   (likewise the other three)
#   /effort_controller/commands is the contract name already; /joint_states likewise.
# The broadcasters send NaN in the wrench axes not named in interface_names (ignored). A command
# of the wrong length makes the effort controller's update fail and the controller manager
# deactivates it (zero effort until `ros2 control switch_controllers --activate
# effort_controller`). Check the stack with `cop-balance check-driver` (controllers active, no
# balance controller running), then run the controller with config/hardware.yaml (wall time):
#   cop-balance run --no-sim --params-file config/hardware.yaml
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
