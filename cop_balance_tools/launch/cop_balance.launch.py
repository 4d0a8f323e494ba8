"""ros2 launch cop_balance_tools cop_balance.launch.py [params_file:=my.yaml] [bag:=DIR]
    [robot:=ROBOT.urdf]

The five nodes of the paper scenario on a full ROS 2 install (the same processes that
`cop-balance run` starts where ros2 launch is not available). The sim runs for max_sim_time.
Like `cop-balance run`, it gives the nodes the project's Fast DDS profile unless the
environment names one (cop_balance_msgs_py.qos.FASTDDS_PROFILE). The robot's URDF goes to the
sim as its file and to the controller as its robot_description text, as launch files hand it
to ros2_control (default: the shipped biped).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.substitutions import Command, LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from cop_balance_msgs_py.qos import FASTDDS_PROFILE, PROFILE_VARIABLES


def generate_launch_description():
    config = os.path.join(get_package_share_directory('cop_balance_tools'), 'config',
                          'cop_balance.yaml')
    params_file = LaunchConfiguration('params_file')
    files = [config, params_file]
    robot = LaunchConfiguration('robot')
    urdf = os.path.join(get_package_share_directory('cop_balance_sim'), 'urdf', 'cop_biped.urdf')
    description = ParameterValue(Command(['cat ', robot]), value_type=str)
    profile = [] if any(os.environ.get(v) for v in PROFILE_VARIABLES) else [
        SetEnvironmentVariable(PROFILE_VARIABLES[0], str(FASTDDS_PROFILE))]
    return LaunchDescription(profile + [
        DeclareLaunchArgument('params_file', default_value=config,
                              description='parameter YAML layered over the defaults'),
        DeclareLaunchArgument('bag', default_value='cop_balance_bag',
                              description='bag directory the recorder creates'),
        DeclareLaunchArgument('duration', default_value='10.0',
                              description='sim time to run [s]'),
        DeclareLaunchArgument('robot', default_value=urdf,
                              description='the robot\'s URDF (its model must match the '
                                          'parameters\' model)'),
        Node(package='cop_balance_tools', executable='recorder_node',
             name='cop_balance_recorder', output='screen',
             parameters=files + [{'bag_path': LaunchConfiguration('bag')}]),
        Node(package='cop_balance_tools', executable='markers_node',
             name='cop_balance_markers', output='screen',
             parameters=files + [{'robot_description': description}]),
        Node(package='cop_balance_controller', executable='controller_node',
             name='cop_balance_controller', output='screen',
             parameters=files + [{'robot_description': description}]),
        Node(package='cop_balance_controller', executable='trajectory_node',
             name='cop_balance_trajectory', output='screen', parameters=files),
        Node(package='cop_balance_sim', executable='sim_node', name='cop_balance_sim',
             output='screen',
             parameters=files + [{'robot_description_file': robot,
                                  'max_sim_time': LaunchConfiguration('duration'),
                                  'min_subscribers': 3, 'min_clock_subscribers': 3}]),
    ])
