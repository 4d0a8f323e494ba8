"""Streams the desired CoP schedule on /cop/desired.

The schedule's time is relative to the node's start: t = 0 is the node clock at its first tick
(with use_sim_time the first /clock it receives, e.g. 0.001 s when it runs from the start of a
lockstep sim; on wall time the first timer tick, e.g. against a hardware driver). With
use_sim_time the node evaluates P_d(t) on every update of its clock from /clock (a clock jump
callback of rclpy's time source, so no second /clock subscription) and publishes it at
``publish_rate_hz`` and at once whenever the scheduled value changes, stamped with the clock
time it was evaluated at. Without sim time a steady timer at ``publish_rate_hz`` does the same on
the system clock.
"""

import sys

from cop_balance_msgs_py import NODE_TRAJECTORY, relative, TOPIC_COP_DESIRED, WORLD_FRAME
from cop_balance_msgs_py.params import ParameterTable, ParamSpec
from cop_balance_msgs_py.qos import STATUS_QOS
from cop_balance_msgs_py.runtime import run_node
from geometry_msgs.msg import PointStamped
from rclpy.clock import JumpThreshold
from rclpy.duration import Duration
from rclpy.node import Node

from cop_balance_controller.trajectory import PAPER_POSITIONS, PAPER_TIMES, Schedule

PARAMS = (
    ParamSpec('schedule_times', list(PAPER_TIMES), 'times at which P_d takes the next value',
              's', (0.0, 1.0e6)),
    ParamSpec('schedule_positions', list(PAPER_POSITIONS),
              'desired lateral CoP values (+ towards the left foot)', 'm', (-0.2, 0.2)),
    ParamSpec('ramp_time', 0.0, 'duration of the linear ramp at each change (0: steps)', 's',
              (0.0, 100.0)),
    ParamSpec('publish_rate_hz', 100.0, 'rate of /cop/desired between changes', 'Hz',
              (0.1, 10000.0)),
)


class TrajectoryNode(Node):

    def __init__(self, **node_kwargs) -> None:
        super().__init__(NODE_TRAJECTORY, **node_kwargs)
        self.schedule = None
        self.table = ParameterTable(self, PARAMS, self._apply)
        self._apply(self.table.values)
        self.pub = self.create_publisher(PointStamped, relative(TOPIC_COP_DESIRED), STATUS_QOS)
        self._msg = PointStamped()
        self._msg.header.frame_id = WORLD_FRAME
        self._last_value = None
        self._next_ns = 0
        self._origin_ns = None
        clock = self.get_clock()
        if self.get_parameter('use_sim_time').value:
            self._jump = clock.create_jump_callback(
                JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=None,
                              on_clock_change=False),
                post_callback=lambda jump: self._tick(clock.now()))
        else:
            self.create_timer(1.0 / self.table.values['publish_rate_hz'],
                              lambda: self._tick(clock.now()))

    def _apply(self, values) -> None:
        self.schedule = Schedule(values['schedule_times'], values['schedule_positions'],
                                 values['ramp_time'])
        self.period_ns = int(1e9 / values['publish_rate_hz'])
        self._last_value = None  # publish the new schedule's value at the next tick

    def _tick(self, now) -> None:
        ns = now.nanoseconds
        if self._origin_ns is None:
            self._origin_ns = ns
            self.get_logger().info(f'schedule starts at node time {ns * 1e-9:.6f} s')
        value = self.schedule((ns - self._origin_ns) * 1e-9)
        if value == self._last_value and ns < self._next_ns:
            return
        self._last_value = value
        self._next_ns = ns + self.period_ns
        m = self._msg
        m.header.stamp = now.to_msg()
        m.point.x = value
        self.pub.publish(m)


def main(args=None) -> int:
    return run_node(TrajectoryNode, args)


if __name__ == '__main__':
    sys.exit(main())
