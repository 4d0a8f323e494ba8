"""A rogue commander for the security tests: publishes zero efforts on the command topic at
``--rate`` Hz (500: what made the robot fall in an unsecured run) for as long as it runs. Where
its enclave's permissions refuse the writer (``create_publisher`` fails under SROS2's Enforce
strategy), it says so and tries again every second; on SIGINT it prints what it published.

    python tests/rogue_commander.py [--rate 500] [--namespace /]
"""

import argparse
import os
import sys
import time

from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from cop_balance_msgs_py import relative, TOPIC_COMMANDS
from cop_balance_msgs_py.qos import COMMAND_QOS
from cop_balance_msgs_py.runtime import run_node


class Rogue(Node):

    def __init__(self, rate: float) -> None:
        super().__init__('rogue_commander')
        self.pub = None
        self.sent = 0
        self.refused = 0
        self.matched = 0
        self._retry = 0.0
        self.create_timer(1.0 / rate, self._tick)
        # It ends with the test that started it, whatever ended that (no cleanup after a kill).
        self.done = False
        self._parent = os.getppid()
        self.create_timer(0.5, self._check_parent)
        print('ready', flush=True)

    def _check_parent(self) -> None:
        self.done = os.getppid() != self._parent

    def _tick(self) -> None:
        if self.pub is None:
            if time.monotonic() < self._retry:
                return
            try:
                self.pub = self.create_publisher(Float64MultiArray, relative(TOPIC_COMMANDS),
                                                 COMMAND_QOS)
            except Exception as exc:           # rclpy's RCLError: not permitted
                self.refused += 1
                self._retry = time.monotonic() + 1.0
                if self.refused == 1:
                    print(f'writer refused: {exc}', flush=True)
                return
        self.pub.publish(Float64MultiArray(data=[0.0] * 4))
        self.sent += 1
        self.matched = max(self.matched, self.pub.get_subscription_count())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--rate', type=float, default=500.0)
    args, rest = ap.parse_known_args()

    def summary(node: Rogue) -> None:
        try:
            print(f'rogue: sent {node.sent}, writer refused {node.refused} times, matched at '
                  f'most {node.matched} readers', flush=True)
        except BrokenPipeError:          # the test that reads it is gone
            pass
    return run_node(lambda: Rogue(args.rate), [sys.argv[0], *rest], on_shutdown=summary)


if __name__ == '__main__':
    sys.exit(main())
