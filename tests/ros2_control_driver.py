"""A hardware driver shaped after a ros2_control stack on Jazzy, for the hardware-swap tests: the
pybullet robot in real time behind a controller manager running a joint_state_broadcaster, four
force_torque_sensor_broadcasters and a JointGroupEffortController.

What it reproduces, as the Jazzy sources of ros2_control / ros2_controllers do it:

* controller_manager: every update, each controller gets its own ``this->now()`` in turn, so
  the five streams of one update are stamped a few microseconds apart, in a fixed order
  (joint states first, then the load cells in the order the broadcasters were loaded);
* realtime_tools' RealtimePublisher: a broadcaster skips its message when its publishing thread
  is still busy (the try-lock fails), independently of the others (here with probability
  ``--skip`` per stream and update);
* force_torque_sensor_broadcaster: the axes not named in ``interface_names`` are NaN;
* JointGroupEffortController (forward_command_controller): subscribes ``~/commands`` with the
  system-default QoS (reliable, volatile, depth 10); until the first command it writes nothing,
  so the hardware keeps holding the robot (its brakes / position hold); a command of the wrong
  size makes ``update`` return ERROR, and the controller manager deactivates the controller:
  ``on_deactivate`` writes zero effort and commands are ignored from then on. The std_srvs
  Trigger service ``/effort_controller/activate`` stands in for ``ros2 control
  switch_controllers --activate effort_controller``;
* no ``/clock``: stamps are the system clock.

    python tests/ros2_control_driver.py [--rate 1000] [--skip 0.015] [--seed 1]
"""

import argparse
import math
import random
import sys

from geometry_msgs.msg import WrenchStamped
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from cop_balance_msgs_py import (CORNER_FRAMES, CORNER_NAMES, JOINT_NAMES, TOPIC_COMMANDS,
                                 TOPIC_FOOT_FORCES, TOPIC_JOINT_STATES)
from cop_balance_msgs_py.runtime import make_executor, spin
from cop_balance_sim.backend import PybulletBackend, SimConfig
from robots import publish_description

#: rclcpp::SystemDefaultsQoS as the broadcasters and the effort controller use it: reliable,
#: volatile, keep last 10 (the rmw's default depth).
SYSTEM_DEFAULTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)


class Ros2ControlDriver(Node):

    def __init__(self, rate: float, skip: float, seed: int) -> None:
        super().__init__('controller_manager')
        self.backend = PybulletBackend(SimConfig(time_step=1.0 / rate))
        self.skip = skip
        self.random = random.Random(seed)
        self.pub_js = self.create_publisher(JointState, TOPIC_JOINT_STATES, SYSTEM_DEFAULTS)
        self.pub_description = publish_description(self)   # as robot_state_publisher
        self.pub_ft = [self.create_publisher(WrenchStamped, TOPIC_FOOT_FORCES[c],
                                             SYSTEM_DEFAULTS) for c in CORNER_NAMES]
        self.create_subscription(Float64MultiArray, TOPIC_COMMANDS, self._on_command,
                                 SYSTEM_DEFAULTS)
        self.create_service(Trigger, '/effort_controller/activate', self._activate)
        self.command = None          # what the effort controller last received
        self.active = True
        self.deactivations = 0
        self.skipped = [0] * 5
        self.updates = 0
        self.obs = self.backend.observe()
        self.create_timer(1.0 / rate, self._update,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_command(self, msg: Float64MultiArray) -> None:
        if self.active:
            self.command = list(msg.data)

    def _activate(self, request, response):
        self.active, self.command = True, None
        response.success, response.message = True, 'effort_controller active'
        return response

    def _update(self) -> None:
        """One controller-manager cycle: read (observe), update the controllers in turn, write
        (step the robot)."""
        self.updates += 1
        obs = self.obs
        # The controller manager updates the five controllers one after the other, each with
        # its own now(): microseconds apart in C++, so the stamps are taken first here (this
        # Python process needs tens of microseconds per publish).
        clock = self.get_clock()
        stamps = [clock.now().to_msg() for _ in range(5)]
        # joint_state_broadcaster
        if self.random.random() >= self.skip:
            js = JointState()
            js.header.stamp = stamps[0]
            js.name = list(JOINT_NAMES)
            js.position, js.velocity, js.effort = list(obs.q), list(obs.q_dot), list(obs.effort)
            self.pub_js.publish(js)
        else:
            self.skipped[0] += 1
        # force_torque_sensor_broadcasters, force.z only configured
        for k, (pub, frame, F) in enumerate(zip(self.pub_ft, CORNER_FRAMES, obs.F)):
            if self.random.random() < self.skip:
                self.skipped[1 + k] += 1
                continue
            w = WrenchStamped()
            w.header.stamp = stamps[1 + k]
            w.header.frame_id = frame
            w.wrench.force.x = w.wrench.force.y = math.nan
            w.wrench.torque.x = w.wrench.torque.y = w.wrench.torque.z = math.nan
            w.wrench.force.z = F
            pub.publish(w)
        # effort_controller
        command = self.command
        if self.active and command is not None and len(command) != len(JOINT_NAMES):
            self.get_logger().error(
                f'command size ({len(command)}) does not match number of interfaces '
                f'({len(JOINT_NAMES)}); deactivating effort_controller')
            self.active, self.command = False, None
            self.deactivations += 1
        if not self.active:                       # on_deactivate wrote zero effort
            self.obs = self.backend.step([0.0] * len(JOINT_NAMES))
        elif command is None:
            self.obs = self.backend.hold()       # nothing written yet: the robot is held
        else:
            self.obs = self.backend.step(command)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--rate', type=float, default=1000.0)
    ap.add_argument('--skip', type=float, default=0.015)
    ap.add_argument('--seed', type=int, default=1)
    args = ap.parse_args()
    rclpy.init()
    node = Ros2ControlDriver(args.rate, args.skip, args.seed)
    executor = make_executor()
    executor.add_node(node)
    print('ready', flush=True)
    try:
        spin(executor)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    print(f'updates {node.updates} skipped {node.skipped} deactivations '
          f'{node.deactivations} active {node.active}', flush=True)
    node.backend.close()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
