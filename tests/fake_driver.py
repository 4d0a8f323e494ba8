"""A stand-in hardware driver for check-driver tests: a robot standing still, streaming the
contract at --rate Hz from a steady timer, with one deliberate --fault.

faults: none, wrong_joint_name, missing_corner, stale_stamps, jumping_stamps, kilonewton,
accepts_wrong_length, best_effort
"""

import argparse
import sys
import time

import rclpy
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from cop_balance_msgs_py import (CORNER_FRAMES, CORNER_NAMES, JOINT_NAMES, TOPIC_COMMANDS,
                                 TOPIC_FOOT_FORCES, TOPIC_JOINT_STATES)
from cop_balance_msgs_py.qos import COMMAND_QOS, SENSOR_QOS
from robots import publish_description


class FakeDriver(Node):
    def __init__(self, rate, fault):
        super().__init__('fake_driver')
        self.fault = fault
        qos = SENSOR_QOS
        if fault == 'best_effort':
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.pub_js = self.create_publisher(JointState, TOPIC_JOINT_STATES, qos)
        self.pub_description = publish_description(self)   # as robot_state_publisher
        corners = CORNER_NAMES[:-1] if fault == 'missing_corner' else CORNER_NAMES
        self.pub_w = [(self.create_publisher(WrenchStamped, TOPIC_FOOT_FORCES[c], qos), f)
                      for c, f in zip(corners, CORNER_FRAMES)]
        self.create_subscription(Float64MultiArray, TOPIC_COMMANDS, self.on_cmd, COMMAND_QOS)
        self.effort = [0.0] * 4
        self.k = 0
        self.t0 = time.time()
        self.create_timer(1.0 / rate, self.tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def on_cmd(self, msg):
        data = list(msg.data)
        if len(data) == 4:
            self.effort = data
        elif self.fault == 'accepts_wrong_length':
            self.effort = (data + [0.0] * 4)[:4]

    def tick(self):
        self.k += 1
        now = time.time()
        if self.fault == 'stale_stamps':
            now = self.t0 + (self.k // 10) * 0.001  # the stamp barely moves, repeats
        elif self.fault == 'jumping_stamps' and self.k % 50 == 0:
            self.t0 += 0.5  # every 50th sample the clock leaps half a second
        if self.fault == 'jumping_stamps':
            now = now + (self.t0 - self._t0_start())
        sec, nsec = int(now), int((now % 1) * 1e9)
        js = JointState()
        js.header.stamp.sec, js.header.stamp.nanosec = sec, nsec
        names = list(JOINT_NAMES)
        if self.fault == 'wrong_joint_name':
            names[1] = 'right_hip_roll'
        js.name = names
        js.position = [-0.05, 0.05, -0.05, 0.05]
        js.velocity = [0.0] * 4
        js.effort = list(self.effort)
        self.pub_js.publish(js)
        force = 12.2625 / 1000.0 if self.fault == 'kilonewton' else 12.2625
        for pub, frame in self.pub_w:
            w = WrenchStamped()
            w.header.stamp = js.header.stamp
            w.header.frame_id = frame
            w.wrench.force.z = force
            pub.publish(w)

    def _t0_start(self):
        if not hasattr(self, '_start'):
            self._start = self.t0
        return self._start


def main():
    p = argparse.ArgumentParser()
    p.add_argument('--rate', type=float, default=200.0)
    p.add_argument('--fault', default='none')
    args = p.parse_args()
    rclpy.init()
    node = FakeDriver(args.rate, args.fault)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
