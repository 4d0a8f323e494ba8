"""wait_matched: a node that ends once the recorder will record every sample from the first.

What `cop-balance run` waits for before it starts the sim (launcher.wait_recorder_matched): the
controller's publishers have matched every reader, and the recorder's readers every writer, that
the ROS graph shows, from the two nodes' /diagnostics. A launch file starts the sim when this
node exits (cop_balance.launch.py): without it, the bag of a launch lacked the first 232 of
3001 commands (the sim had started before the controller's command writer had matched the
recorder). Exits 0, also after ``timeout`` s (with a warning naming what had not matched), so
the scenario still runs.

    ros2 run cop_balance_tools wait_matched [--ros-args -p timeout:=30.0 -r __ns:=/robot1]
"""

import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from cop_balance_msgs_py import NODE_WAIT_MATCHED, qualified
from cop_balance_msgs_py.params import ParameterTable, ParamSpec

PARAMS = (
    ParamSpec('timeout', 30.0, 'how long to wait for the matches before exiting with a warning '
              '(counted from the start: the other nodes start at the same time)', 's',
              (0.1, 3600.0), read_only=True),
)


def main(args=None) -> int:
    rclpy.init(args=args if args is not None else sys.argv)
    node = Node(NODE_WAIT_MATCHED)
    try:
        timeout = ParameterTable(node, PARAMS, lambda values: None).values['timeout']
    except ValueError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    ns = node.get_namespace()

    def spin():
        time.sleep(0.02)
        if not rclpy.ok():
            raise ExternalShutdownException()
    from cop_balance_tools.runs.launcher import wait_recorder_matched
    try:
        t0 = time.monotonic()
        wait_recorder_matched(node, lambda t: qualified(t, ns), [], spin, timeout=timeout,
                              namespace=ns)
        node.get_logger().info(f'controller and recorder matched after '
                               f'{time.monotonic() - t0:.2f} s')
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
