"""ros2 launch cop_balance_tools cop_balance.launch.py [params_file:=my.yaml] [bag:=DIR]
    [robot:=ROBOT.urdf] [duration:=S] [secure:=KEYSTORE [governance:=authenticate|encrypt]]

The five nodes of the paper scenario on a full ROS 2 install (the same processes that
`cop-balance run` starts where ros2 launch is not available). The sim runs for ``duration`` s of
sim time and exits (``exit_at_end``), and the launch shuts down with it: the other nodes get
SIGINT, the recorder closes the bag and writes its metadata. ``duration:=0`` runs until Ctrl-C.
The sim starts when the wait_matched node has seen controller and recorder match (the bag holds
every sample from the first, as with `cop-balance run`).
Every node gets config/cop_balance.yaml, then ``params_file`` if one is given, resolved as
`cop-balance run` resolves them (cop_balance_tools.runs.resolve; with ``robot``, the gains and the
schedule designed for it where the files set none). The nodes run with the project's Fast DDS
profile unless the environment names one (cop_balance_msgs_py.qos.FASTDDS_PROFILE). The robot's
URDF goes to the sim as its file and to the controller and markers node as their
robot_description text, as launch files hand it to ros2_control (default: the parameters'
robot, the shipped biped). ``secure``: an SROS2 keystore (made or updated for this domain):
every node in its enclave, as `cop-balance run --secure` runs them.
"""

import os
from pathlib import Path

from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, EmitEvent, OpaqueFunction,
                            RegisterEventHandler, SetEnvironmentVariable)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from cop_balance_msgs_py import (NODE_CONTROLLER, NODE_MARKERS, NODE_RECORDER, NODE_SIM,
                                 NODE_TRAJECTORY, NODE_WAIT_MATCHED)
from cop_balance_msgs_py.qos import FASTDDS_PROFILE, PROFILE_VARIABLES
from cop_balance_tools.runs.resolve import resolve


def _nodes(context):
    # One resolution of the run, as `cop-balance run` makes it (cop_balance_tools.runs.resolve):
    # config/cop_balance.yaml, the run's own parameters for a given robot (its URDF, gains and
    # schedule designed for it where the files set none), then params_file.
    extra = LaunchConfiguration('params_file').perform(context)
    robot = LaunchConfiguration('robot').perform(context)
    setup = resolve([extra] if extra else [], robot or None,
                    log=lambda note: print(f'[cop_balance.launch.py] {note}'))
    description = setup.robot.text

    def parameters(node, **more):
        return [str(s) if isinstance(s, Path) else s for s in setup.node_sources(node)] + \
            ([more] if more else [])
    # secure:=KEYSTORE: every node in its enclave (cop_balance_tools.runs.security), the
    # keystore made or updated for this domain first.
    keystore = LaunchConfiguration('secure').perform(context)
    secured, enclave_args = [], {}
    if keystore:
        from cop_balance_tools.runs.security import enclave, prepare, TOOLS
        secured = [SetEnvironmentVariable(k, v) for k, v in prepare(
            keystore, '/', LaunchConfiguration('governance').perform(context)).items()]
        enclave_args = {n: ['--enclave', enclave(n)] for n in (
            NODE_SIM, NODE_RECORDER, NODE_MARKERS, NODE_CONTROLLER, NODE_TRAJECTORY)}
        enclave_args[NODE_WAIT_MATCHED] = ['--enclave', enclave(TOOLS)]
    sim = Node(package='cop_balance_sim', executable='sim_node', name=NODE_SIM,
               output='screen', ros_arguments=enclave_args.get(NODE_SIM, []),
               parameters=parameters(NODE_SIM, max_sim_time=float(
                   LaunchConfiguration('duration').perform(context)), exit_at_end=True,
                   min_subscribers=3, min_clock_subscribers=3, min_truth_subscribers=1))
    waiter = Node(package='cop_balance_tools', executable='wait_matched',
                  name=NODE_WAIT_MATCHED, output='screen',
                  ros_arguments=enclave_args.get(NODE_WAIT_MATCHED, []),
                  parameters=parameters(NODE_WAIT_MATCHED))
    return secured + [
        Node(package='cop_balance_tools', executable='recorder_node', name=NODE_RECORDER,
             output='screen', ros_arguments=enclave_args.get(NODE_RECORDER, []),
             parameters=parameters(
                 NODE_RECORDER, bag_path=LaunchConfiguration('bag').perform(context))),
        Node(package='cop_balance_tools', executable='markers_node', name=NODE_MARKERS,
             output='screen', ros_arguments=enclave_args.get(NODE_MARKERS, []),
             parameters=parameters(NODE_MARKERS, robot_description=description)),
        Node(package='cop_balance_controller', executable='controller_node',
             name=NODE_CONTROLLER, output='screen',
             ros_arguments=enclave_args.get(NODE_CONTROLLER, []),
             parameters=parameters(NODE_CONTROLLER, robot_description=description)),
        Node(package='cop_balance_controller', executable='trajectory_node',
             name=NODE_TRAJECTORY, output='screen',
             ros_arguments=enclave_args.get(NODE_TRAJECTORY, []),
             parameters=parameters(NODE_TRAJECTORY)),
        # The sim starts once the recorder will record every sample from the first
        # (cop_balance_tools.nodes.wait_matched; as `cop-balance run` waits).
        waiter,
        RegisterEventHandler(OnProcessExit(target_action=waiter, on_exit=[sim])),
        # The scenario's end is the sim's: then every other node is stopped (SIGINT).
        RegisterEventHandler(OnProcessExit(target_action=sim, on_exit=[EmitEvent(
            event=Shutdown(reason='the sim reached max_sim_time'))])),
    ]


def generate_launch_description():
    profile = [] if any(os.environ.get(v) for v in PROFILE_VARIABLES) else [
        SetEnvironmentVariable(PROFILE_VARIABLES[0], str(FASTDDS_PROFILE))]
    return LaunchDescription(profile + [
        DeclareLaunchArgument('params_file', default_value='',
                              description='parameter YAML layered over config/cop_balance.yaml'),
        DeclareLaunchArgument('bag', default_value='cop_balance_bag',
                              description='bag directory the recorder creates'),
        DeclareLaunchArgument('duration', default_value='10.0',
                              description='sim time to run [s]; 0: until Ctrl-C'),
        DeclareLaunchArgument('secure', default_value='',
                              description='an SROS2 keystore: every node in its enclave '
                                          '(created if missing; docs/hardware.md)'),
        DeclareLaunchArgument('governance', default_value='authenticate',
                              description='with secure: authenticate or encrypt'),
        DeclareLaunchArgument('robot', default_value='',
                              description='the robot\'s URDF, with gains and schedule designed '
                                          'for it where the files set none (default: the '
                                          'parameters\' robot, the shipped biped)'),
        OpaqueFunction(function=_nodes),
    ])
