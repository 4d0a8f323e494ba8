"""The recorder node with a teardown that never ends (node destruction sleeps forever): stands
in for a node that hangs after closing its bag (tests/e2e/test_faults_recording.py)."""

import sys
import time

from rclpy.node import Node

from cop_balance_tools.nodes import recorder_node


def _never_returns(self):
    while True:
        time.sleep(1.0)


if __name__ == '__main__':
    Node.destroy_node = _never_returns
    sys.exit(recorder_node.main())
