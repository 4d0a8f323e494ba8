"""A subscriber that is up before a replay starts (run as a process): reliable, KEEP_ALL on
the topics given (a reader that falls behind slows play's KEEP_ALL writers instead of
dropping: on a loaded machine a KEEP_LAST 5000 reader lost 1140 of 10001 at --rate 5),
counting messages; prints 'ready' once subscribed and the
counts as JSON on SIGINT.

    python tests/count_subscriber.py TOPIC...
"""

import json
import signal
import sys

from cop_balance_tools.bags.replay import message_class
from cop_balance_msgs_py import TOPIC_TYPES
import rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions


def main() -> None:
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    node = Node('count_subscriber')
    counts = {t: 0 for t in sys.argv[1:]}
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    for topic in counts:
        def cb(_, topic=topic):
            counts[topic] += 1
        node.create_subscription(message_class(TOPIC_TYPES[topic]), topic, cb, qos, raw=True)
    print('ready', flush=True)
    while not stop:
        rclpy.spin_once(node, timeout_sec=0.05)
    last = None
    while last != sum(counts.values()):   # take what the middleware still holds
        last = sum(counts.values())
        for _ in range(20):
            rclpy.spin_once(node, timeout_sec=0.01)
    print(json.dumps(counts), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
