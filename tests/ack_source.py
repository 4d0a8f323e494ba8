"""A producer node for the shutdown test: publishes /cop/desired at RATE Hz (point.x = index,
reliable, the contract's QoS) until SIGINT, then stops the way every cop_balance node does
(runtime.run_node) and prints how many it sent."""

import sys

from geometry_msgs.msg import PointStamped
from rclpy.node import Node

from cop_balance_msgs_py import TOPIC_COP_DESIRED
from cop_balance_msgs_py.qos import STATUS_QOS
from cop_balance_msgs_py.runtime import run_node


class AckSource(Node):
    def __init__(self, rate: float) -> None:
        super().__init__('ack_source')
        self.pub = self.create_publisher(PointStamped, TOPIC_COP_DESIRED, STATUS_QOS)
        self.sent = 0
        self._msg = PointStamped()
        self.create_timer(1.0 / rate, self._tick)

    def _tick(self) -> None:
        if self.pub.get_subscription_count() < 1:
            return
        self._msg.header.stamp = self.get_clock().now().to_msg()
        self._msg.point.x = float(self.sent)
        self.pub.publish(self._msg)
        self.sent += 1


def main() -> int:
    rate = float(sys.argv[1])
    args = sys.argv[:1] + ['--ros-args', '-p', 'use_sim_time:=false']
    return run_node(lambda: AckSource(rate), args,
                    on_shutdown=lambda node: print(f'sent {node.sent}', flush=True))


if __name__ == '__main__':
    sys.exit(main())
