"""A producer for the lost-message test: publishes std_msgs/String of 2000 bytes (the first 8
are the message's index) on /flood at RATE Hz for SECONDS s, reliable with a history of 2
samples, once a reader has matched; then prints how many it sent. Own process, so its samples
reach the recorder through the shared-memory transport as a real node's do."""

import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

TOPIC = '/flood'


def main() -> int:
    rate, seconds = float(sys.argv[1]), float(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node('flood_source')
    pub = node.create_publisher(String, TOPIC, QoSProfile(depth=2,
                                reliability=ReliabilityPolicy.RELIABLE))
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            print('no reader matched', flush=True)
            return 1
        time.sleep(0.01)
    print('matched', flush=True)
    time.sleep(0.5)        # the reader's side of discovery
    msg, pad = String(), 'x' * 1992
    n = int(rate * seconds)
    t0 = time.perf_counter()
    for k in range(n):
        while time.perf_counter() < t0 + k / rate:
            pass
        msg.data = f'{k:08d}' + pad
        pub.publish(msg)
    print(f'sent {n}', flush=True)
    time.sleep(1.0)        # readers take the last samples before the writer goes
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
