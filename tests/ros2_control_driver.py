"""A hardware driver shaped after a ros2_control stack on Jazzy, for the hardware-swap tests: the
MuJoCo robot in real time behind a controller manager running a joint_state_broadcaster, four
force_torque_sensor_broadcasters and a JointGroupEffortController.

What it reproduces, as the Jazzy sources of ros2_control / ros2_controllers do it:

* controller_manager: every update, each controller gets its own ``this->now()`` in turn, so
  the five streams of one update are stamped microseconds apart, in a fixed order - measured
  with the genuine stack here (tests/e2e/test_ros2_control.py, check-driver's offsets; the
  ros2-cpp README's demo): the force-torque broadcasters before the joint states, left outer,
  left inner, right outer, right inner, then joint_state_broadcaster, median offsets from the
  joint states -31, -19, -12 and -5 us at 500 Hz, now and then up to about 150 us more (a
  broadcaster's update preempted). Here: those medians plus an exponential spread (mean
  3 us, capped at 150 us);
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
* no ``/clock``: stamps are the system clock;
* ros2_control_node: the control loop runs SCHED_FIFO at ``thread_priority`` 50 (a warning
  and normal scheduling where that is refused; the middleware's threads stay at normal
  priority), memory locked on a real-time kernel; a cycle
  that overran is skipped ("Overrun detected! ... (missed cycles : N)", throttled to 1 s here).
  The robot does not wait for a late controller manager: through the missed cycles it goes on
  moving under the effort last written before them, so the MuJoCo "hardware" steps once for
  each of them (about 20 us a step) before the late cycle reads it, and its motion keeps up
  with the stamps, which are wall time. (Stepping once per late cycle instead made the robot
  move 2 ms while the stamps said 4-13 ms: a controller that integrates over the stamps' dt
  then sees a robot slower than time. Stepping them after the read, under the command the
  late cycle took, applied a command that came during the stall - a controller's zero-effort
  safe mode - for the whole stall, and published a state that old with a fresh stamp.)

``--stamp-offsets-us a,b,c,d,e`` makes it a driver that stamps each message when it publishes
it (joint states, then the four wrenches), as a Python driver building its messages does:
the five stamps of a cycle that far after its start, instead of the controller manager's.

    python tests/ros2_control_driver.py [--rate 1000] [--skip 0.015] [--seed 1]
        [--stamp-offsets-us 0,120,240,360,450]
"""

import argparse
import math
import random
import signal
import subprocess
import sys
import time
from typing import Sequence

from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from cop_balance_msgs_py.cdr import JointStateEncoder, WrenchStampedEncoder
from cop_balance_msgs_py import (CORNER_FRAMES, CORNER_NAMES, JOINT_NAMES, TOPIC_COMMANDS,
                                 TOPIC_FOOT_FORCES, TOPIC_JOINT_STATES)
from cop_balance_msgs_py.realtime import configure, has_realtime_kernel
from cop_balance_msgs_py.runtime import run_node, Throttle
from cop_balance_sim.mujoco_backend import MujocoBackend, MujocoConfig
from robots import publish_description

#: rclcpp::SystemDefaultsQoS as the broadcasters and the effort controller use it: reliable,
#: volatile, keep last 10 (the rmw's default depth).
SYSTEM_DEFAULTS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)

#: The genuine controller manager's stamps of one update relative to the joint states [us]
#: (joint states, right outer, right inner, left inner, left outer; module docstring), and
#: the mean and cap of the spread on top [us].
GENUINE_OFFSETS_US = (0, -12, -5, -19, -31)
SPREAD_US, SPREAD_CAP_US = 3.0, 150.0


class Ros2ControlDriver(Node):

    def __init__(self, rate: float, skip: float, seed: int,
                 stamp_offsets_ns: Sequence[int] = None) -> None:
        super().__init__('controller_manager')
        # None: the genuine controller manager's order and spread (module docstring).
        self.stamp_offsets_ns = None if stamp_offsets_ns is None else list(stamp_offsets_ns)
        self.backend = MujocoBackend(MujocoConfig(time_step=1.0 / rate))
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
        self.encode_js = JointStateEncoder(JOINT_NAMES)
        self.encode_ft = [WrenchStampedEncoder(frame, unused=math.nan) for frame in CORNER_FRAMES]
        self.rate = rate
        self.next_due = None         # steady time the next cycle is due [s]
        self.overrun_log = Throttle(1.0)
        self.written = None          # what the last write() gave the hardware (None: held)
        self.create_timer(1.0 / rate, self._update,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_command(self, msg: Float64MultiArray) -> None:
        if self.active:
            self.command = list(msg.data)

    def _activate(self, request, response):
        self.active, self.command, self.written = True, None, None
        response.success, response.message = True, 'effort_controller active'
        return response

    def _update(self) -> None:
        """One controller-manager cycle: read (observe), update the controllers in turn, write
        (step the robot)."""
        # ros2_control_node's overrun: the cycles this one came late by are skipped.
        now = time.monotonic()
        self.next_due = now if self.next_due is None else self.next_due
        late = now - self.next_due
        missed = int(late * self.rate) if late * self.rate >= 1.0 else 0
        self.next_due += (missed + 1) / self.rate
        if missed and self.overrun_log.ready():
            self.get_logger().warning(
                f'Overrun detected! The controller manager missed its desired rate of '
                f'{self.rate:.0f} Hz. The loop took {late * 1e3 + 1e3 / self.rate:f} ms '
                f'(missed cycles : {missed + 1}).')
        self.updates += 1
        if missed:              # the hardware went on under the effort written before
            self.obs = self._write(self.written, missed)
        obs = self.obs          # read
        # The controller manager updates the five controllers one after the other, each with
        # its own now(): microseconds apart in C++, so the stamps are taken first here (this
        # Python process needs tens of microseconds per publish).
        # (The system clock, which is what now() reads without /clock: time.time_ns() for a
        # tenth of a microsecond instead of rclpy's 13 us a call.)
        now = time.time_ns()
        if self.stamp_offsets_ns is None:
            offsets = [int(1000 * (o - self._spread())) if o else 0 for o in GENUINE_OFFSETS_US]
        else:
            offsets = self.stamp_offsets_ns
        stamps = [divmod(now + offset, 1_000_000_000) for offset in offsets]
        # joint_state_broadcaster (the messages go out serialized: the bytes a C++ broadcaster
        # sends, for a fraction of this process's time per cycle)
        if self.random.random() >= self.skip:
            self.pub_js.publish(self.encode_js(*stamps[0], obs.q, obs.q_dot, obs.effort))
        else:
            self.skipped[0] += 1
        # force_torque_sensor_broadcasters, force.z only configured
        for k, (pub, encode, F) in enumerate(zip(self.pub_ft, self.encode_ft, obs.F)):
            if self.random.random() < self.skip:
                self.skipped[1 + k] += 1
                continue
            pub.publish(encode(*stamps[1 + k], F))
        # effort_controller
        command = self.command
        if self.active and command is not None and len(command) != len(JOINT_NAMES):
            self.get_logger().error(
                f'command size ({len(command)}) does not match number of interfaces '
                f'({len(JOINT_NAMES)}); deactivating effort_controller')
            self.active, self.command = False, None
            self.deactivations += 1
        if not self.active:                       # on_deactivate wrote zero effort
            self.written = [0.0] * len(JOINT_NAMES)
        elif command is not None:                 # (None: nothing written yet, held)
            self.written = command
        self.obs = self._write(self.written)

    def _spread(self) -> float:
        """A broadcaster's extra offset [us] (module docstring)."""
        return min(self.random.expovariate(1.0 / SPREAD_US), SPREAD_CAP_US)

    def _write(self, effort, periods: int = 1):
        """The hardware for ``periods`` periods under ``effort`` (None: held on its brakes)."""
        for _ in range(periods):
            obs = self.backend.hold() if effort is None else self.backend.step(effort)
        return obs


class DriverProcess:
    """This driver as a process of its own (``python tests/ros2_control_driver.py ARGS``),
    started once it says ``ready``; ``stop()`` sends SIGINT and returns what it printed."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen([sys.executable, __file__, *args], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        for line in self.proc.stdout:       # then "ready"
            if line.strip() == 'ready':
                break
        else:
            raise AssertionError('the driver did not start: ' + str(self.proc.wait()))

    def stop(self) -> str:
        self.proc.send_signal(signal.SIGINT)
        out, _ = self.proc.communicate(timeout=60)
        return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--rate', type=float, default=1000.0)
    ap.add_argument('--skip', type=float, default=0.015)
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--stamp-offsets-us', default=None,
                    help='stamp of each of the five messages after the cycle start [us] (a '
                         'driver stamping at publish time; default: the controller manager\'s)')
    args = ap.parse_args()
    offsets = None
    if args.stamp_offsets_us is not None:
        offsets = [int(float(x) * 1000) for x in args.stamp_offsets_us.split(',')]
        if len(offsets) != 5:
            ap.error('--stamp-offsets-us takes five values')

    def build() -> Ros2ControlDriver:
        node = Ros2ControlDriver(args.rate, args.skip, args.seed, offsets)
        # ros2_control_node: thread_priority 50 for its loop (its DDS threads stay at normal
        # priority), lock_memory on a real-time kernel.
        for level, text in configure(50, has_realtime_kernel(), -1,
                                     reception_threads_too=False):
            getattr(node.get_logger(), level)(text)
        print('ready', flush=True)
        return node

    def summary(node: Ros2ControlDriver) -> None:
        print(f'updates {node.updates} skipped {node.skipped} deactivations '
              f'{node.deactivations} active {node.active}', flush=True)
        node.backend.close()

    # SIGINT ends the spin between two cycles, as ros2_control_node stops (Python's default
    # handler raised it inside an update, which rclpy logged as a FATAL callback exception).
    return run_node(build, on_shutdown=summary)


if __name__ == '__main__':
    sys.exit(main())
