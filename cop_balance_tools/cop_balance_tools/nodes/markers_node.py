"""Publishes the robot as a visualization_msgs/MarkerArray on cop_balance/markers (WORLD_FRAME)
for RViz and Foxglove, drawn from what a robot's driver publishes too - /joint_states and the
four /foot_forces/* - not from simulator truth (cop_balance_tools.reports.scene):

* ``links``: the legs and the body (hip to hip) as a line list - ankle, hip, hip, hip, hip,
  ankle; ``feet``: the sole boxes of the description; ``support_polygon``: their outline;
* ``cop_measured``: eq. (18) of the four forces; ``cop_desired``: the newest /cop/desired;
* ``corner_forces``: an arrow per load cell, up from the cell, ``force_scale`` m per N;
* ``external_force``: from the body CoG, when the sim reports one on /sim/external_force.

Each message is stamped with the sample it draws (the joint states' stamp, the four forces
within half a sample of it), at about ``rate_hz`` in the streams' own time (sim time in
lockstep), so a bag holds the same markers whatever the loop's speed. Ids are fixed per marker;
the first message starts with a DELETEALL, so a replayed bag draws cleanly. The node takes the
newest sample of each stream from depth-1 readers every 10 ms (a second, hidden node
holds them, which no executor spins) instead of waking for each of the 5000 messages a second,
which the lockstep loop would pay for.

The robot comes from the ``robot_description`` parameter or, when empty, from the latched
/robot_description topic. A robot of the upright model is not drawn (said once in the log).
"""

import math
import sys

from cop_balance_msgs_py import (COMMAND_RATE_HZ, CORNER_NAMES, FORCE_ARROW_SCALE,
                                 PLANT_UPRIGHT, NODE_MARKERS, relative, TOPIC_COP_DESIRED,
                                 TOPIC_EXTERNAL_FORCE, TOPIC_FOOT_FORCES, TOPIC_JOINT_STATES,
                                 TOPIC_MARKERS, TOPIC_ROBOT_DESCRIPTION, WORLD_FRAME)
from cop_balance_msgs_py.description import DescriptionError, load
from cop_balance_msgs_py.params import ParameterTable, ParamSpec
from cop_balance_msgs_py.qos import (DESCRIPTION_QOS, EXTERNAL_FORCE_QOS, MARKERS_QOS,
                                     STATUS_QOS)
from cop_balance_msgs_py.runtime import run_node, stamp_to_ns, take
from geometry_msgs.msg import Point, PointStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from cop_balance_tools.nodes.recorder_node import detach_time_source
from cop_balance_tools.reports.scene import scene

PARAMS = (
    ParamSpec('rate_hz', 30.0, 'markers per second of the sensor streams\' time', 'Hz',
              (1.0, 500.0), read_only=True),
    ParamSpec('force_scale', FORCE_ARROW_SCALE, 'arrow length per newton of a corner or external '
              'force', 'm/N', (1e-5, 1.0)),
    ParamSpec('robot_description', '', 'the robot\'s URDF text; empty: the latched '
              '/robot_description topic', read_only=True),
)

NS = 'cop_balance'
#: Marker ids (fixed, so each message replaces the previous one's markers).
ID_LINKS, ID_POLYGON, ID_COP, ID_DESIRED, ID_EXTERNAL = 0, 1, 2, 3, 4
ID_FEET, ID_FORCES = 10, 20            # + foot / cell index
TOLERANCE_NS = int(0.5e9 / COMMAND_RATE_HZ)   # half a sample: the four forces of the sample


def _color(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=r, g=g, b=b, a=a)


GREY, BLUE, GREEN = _color(0.55, 0.55, 0.6), _color(0.2, 0.3, 0.6, 0.8), _color(0.1, 0.7, 0.3)
RED, ORANGE, PURPLE = _color(0.85, 0.1, 0.1), _color(1.0, 0.55, 0.0), _color(0.6, 0.2, 0.8)


class MarkersNode(Node):

    def __init__(self, **node_kwargs) -> None:
        super().__init__(NODE_MARKERS, **node_kwargs)
        self.table = ParameterTable(self, PARAMS, lambda values: None)
        v = self.table.values
        # The node never reads its clock (stamps are the samples', the poll is on the steady
        # clock): with use_sim_time, rclpy's time source would wake it for each /clock.
        detach_time_source(self)
        self.period_ns = int(round(1e9 / v['rate_hz']))
        self.robot = None
        self.published = 0
        self._next_ns = None
        self._newest = [None] * (1 + len(CORNER_NAMES))    # (stamp, msg) of each stream
        self._P_d = None
        self._external = None                              # (F_x, F_z) [N]
        # The sensor readers belong to a second, hidden node that no executor spins: their
        # messages wait in the depth-1 readers until the poll takes the newest (_take).
        latest = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        # Not the process's global arguments: a launch file's name=... (-r __node:=NAME) would
        # rename it to this node's name too (two nodes of one name); its namespace is this
        # node's.
        self._unspun = Node(f'_{NODE_MARKERS}_readers', context=self.context,
                            namespace=self.get_namespace(), use_global_arguments=False)
        self._readers = [(self._unspun.create_subscription(
            JointState, relative(TOPIC_JOINT_STATES), lambda _: None, latest), JointState)]
        self._readers += [(self._unspun.create_subscription(
            WrenchStamped, relative(TOPIC_FOOT_FORCES[c]), lambda _: None, latest),
            WrenchStamped) for c in CORNER_NAMES]
        self.create_subscription(PointStamped, relative(TOPIC_COP_DESIRED), self._on_desired,
                                 QoSProfile(depth=1, reliability=STATUS_QOS.reliability))
        self.create_subscription(WrenchStamped, relative(TOPIC_EXTERNAL_FORCE),
                                 self._on_external, EXTERNAL_FORCE_QOS)
        self.pub = self.create_publisher(MarkerArray, relative(TOPIC_MARKERS), MARKERS_QOS)
        if v['robot_description']:
            self._configure(v['robot_description'])
        else:
            self.get_logger().info('waiting for the robot description on '
                                   f'{self.resolve_topic_name(relative(TOPIC_ROBOT_DESCRIPTION))}')
            self._description_sub = self.create_subscription(
                String, relative(TOPIC_ROBOT_DESCRIPTION), self._on_description, DESCRIPTION_QOS)
        poll = min(0.01, 0.25 / v['rate_hz'])
        self.create_timer(poll, self._poll, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def destroy_node(self) -> None:
        self._unspun.destroy_node()
        super().destroy_node()

    # -- inputs --------------------------------------------------------------------------
    def _configure(self, text: str) -> None:
        robot = load(text)          # DescriptionError (a ValueError) names what is wrong
        if robot.plant == PLANT_UPRIGHT:
            self.get_logger().warning(f'robot {robot.name} is of the upright model: the markers '
                                      'draw the double-support biped only; none published')
            return
        self.robot = robot
        self.get_logger().info(f'drawing {robot.name} on '
                               f'{self.resolve_topic_name(relative(TOPIC_MARKERS))}')

    def _on_description(self, msg: String) -> None:
        if self.robot is not None:
            return
        try:
            self._configure(msg.data)
        except DescriptionError as exc:
            self.get_logger().error(f'cannot draw the robot of /robot_description: {exc}')

    def _on_desired(self, msg: PointStamped) -> None:
        if math.isfinite(msg.point.x):
            self._P_d = msg.point.x

    def _on_external(self, msg: WrenchStamped) -> None:
        f = msg.wrench.force
        self._external = (f.x, f.z) if (f.x, f.z) != (0.0, 0.0) else None

    def _take(self, k: int) -> None:
        """The newest message of stream k, if a new one came, with its header stamp."""
        sub, _ = self._readers[k]
        taken = take(sub)
        if taken is not None:
            msg = taken[0]
            self._newest[k] = (stamp_to_ns(msg.header.stamp), msg)

    # -- output ----------------------------------------------------------------------------
    def _poll(self) -> None:
        # The joint states first: the forces are taken only when a marker is due.
        self._take(0)
        if self.robot is None or self._newest[0] is None:
            return
        stamp = self._newest[0][0]
        if self._next_ns is not None and stamp < self._next_ns:
            return
        for k in range(1, len(self._readers)):
            self._take(k)
        if any(n is None or abs(n[0] - stamp) > TOLERANCE_NS for n in self._newest[1:]):
            return                       # the sample's forces are not all here yet
        joints = self._newest[0][1]
        try:
            index = [list(joints.name).index(j) for j in self.robot.joint_names]
        except ValueError:
            return                       # the controller reports joint-name faults
        q = [joints.position[i] for i in index]
        F = [m.wrench.force.z for _, m in self._newest[1:]]
        if not all(math.isfinite(v) for v in q + F):
            return
        self.pub.publish(self.markers(scene(self.robot, q, F), joints.header.stamp))
        self.published += 1
        self._next_ns = (stamp // self.period_ns + 1) * self.period_ns

    def markers(self, sc, stamp) -> MarkerArray:
        """The MarkerArray of scene ``sc`` (cop_balance_tools.reports.scene.Scene)."""
        scale = self.table.values['force_scale']
        out = MarkerArray()
        if self.published == 0:
            out.markers.append(Marker(action=Marker.DELETEALL, ns=NS))

        def marker(mid: int, kind: int, color: ColorRGBA, points=(), **kw) -> Marker:
            m = Marker(ns=NS, id=mid, type=kind, action=Marker.ADD, color=color, **kw)
            m.header.frame_id = WORLD_FRAME
            m.header.stamp = stamp
            m.pose.orientation.w = 1.0
            m.points = [Point(x=p[0], y=p[1], z=p[2]) for p in points]
            return m

        links = marker(ID_LINKS, Marker.LINE_LIST, GREY,
                       [p for seg in sc.segments for p in seg])
        links.scale.x = 0.012
        out.markers.append(links)
        for k, (centre, size) in enumerate(sc.feet):
            foot = marker(ID_FEET + k, Marker.CUBE, BLUE)
            foot.pose.position = Point(x=centre[0], y=centre[1], z=centre[2])
            foot.scale.x, foot.scale.y, foot.scale.z = size
            out.markers.append(foot)
        polygon = marker(ID_POLYGON, Marker.LINE_STRIP, GREEN, sc.support_polygon)
        polygon.scale.x = 0.003
        out.markers.append(polygon)
        for mid, x, color, size in ((ID_COP, sc.P_cop, RED, 0.016),
                                    (ID_DESIRED, self._P_d, GREEN, 0.022)):
            dot = marker(mid, Marker.SPHERE, color)
            if x is None:
                dot.action = Marker.DELETE            # nothing to show (yet)
            else:
                dot.pose.position = Point(x=x, y=0.0, z=0.0)
                dot.scale.x = dot.scale.y = dot.scale.z = size
                if mid == ID_DESIRED:
                    dot.color.a = 0.5
            out.markers.append(dot)
        for k, (cell, f) in enumerate(zip(sc.cells, sc.forces)):
            arrow = marker(ID_FORCES + k, Marker.ARROW, ORANGE,
                           [cell, (cell[0], cell[1], cell[2] + scale * f)])
            arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.006, 0.012, 0.012
            out.markers.append(arrow)
        ext = marker(ID_EXTERNAL, Marker.ARROW, PURPLE)
        if self._external is None:
            ext.action = Marker.DELETE
        else:
            c = sc.body_cog
            ext.points = [Point(x=c[0], y=c[1], z=c[2]),
                          Point(x=c[0] + scale * self._external[0], y=c[1],
                                z=c[2] + scale * self._external[1])]
            ext.scale.x, ext.scale.y, ext.scale.z = 0.008, 0.016, 0.016
        out.markers.append(ext)
        return out


def main(args=None) -> int:
    return run_node(MarkersNode, args)


if __name__ == '__main__':
    sys.exit(main())
