"""Streams the desired CoP schedule on /cop/desired, timed by the simulation clock.

The node follows /clock (the contract's clock topic, which also drives use_sim_time) and publishes
P_d(t) at ``publish_rate_hz`` and at once whenever the scheduled value changes, stamped with the
clock time it was evaluated at.
"""

import sys

from cop_balance_msgs_py import NODE_TRAJECTORY, TOPIC_CLOCK, TOPIC_COP_DESIRED, WORLD_FRAME
from cop_balance_msgs_py.params import ParameterTable, ParamSpec
from cop_balance_msgs_py.qos import CLOCK_QOS, STATUS_QOS
from cop_balance_msgs_py.runtime import run_node, stamp_to_ns
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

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

    def __init__(self) -> None:
        super().__init__(NODE_TRAJECTORY)
        self.schedule = None
        self.table = ParameterTable(self, PARAMS, self._apply)
        self.pub = self.create_publisher(PointStamped, TOPIC_COP_DESIRED, STATUS_QOS)
        self.create_subscription(Clock, TOPIC_CLOCK, self._on_clock, CLOCK_QOS)
        self._msg = PointStamped()
        self._msg.header.frame_id = WORLD_FRAME
        self._last_value = None
        self._next_ns = 0

    def _apply(self, values) -> None:
        self.schedule = Schedule(values['schedule_times'], values['schedule_positions'],
                                 values['ramp_time'])
        self.period_ns = int(1e9 / values['publish_rate_hz'])
        self._last_value = None  # publish the new schedule's value at the next tick

    def _on_clock(self, msg: Clock) -> None:
        ns = stamp_to_ns(msg.clock)
        value = self.schedule(ns * 1e-9)
        if value == self._last_value and ns < self._next_ns:
            return
        self._last_value = value
        self._next_ns = ns + self.period_ns
        m = self._msg
        m.header.stamp = msg.clock
        m.point.x = value
        self.pub.publish(m)


def main(args=None) -> int:
    return run_node(TrajectoryNode, args)


if __name__ == '__main__':
    sys.exit(main())
