"""How the sim node meets what drives it: one object per interface (the sim parameter
``hardware_interface``), each publishing a sample and handing the node the commands it takes.

* ``contract`` (:class:`ContractIO`): the topic contract itself - /joint_states, the four
  /foot_forces/* wrenches stamped with the sim's time, /effort_controller/commands - as a
  hardware driver of the contract does;
* ``ros2_control_topics`` (:class:`TopicHardwareIO`): the sim as ros2_control hardware behind a
  genuine controller manager, through ros-controls' topic-based components (the URDF of
  ``cop-balance robot ros2-control --hardware topics``): the joints as sensor_msgs/JointState on
  HARDWARE_JOINT_STATES for ``JointStateTopicSystem``, the load cells as pal_statistics names and
  values for ``CMTopicSystem``, the efforts taken from the JointState that
  ``JointStateTopicSystem::write`` publishes on HARDWARE_JOINT_COMMANDS every cycle. The
  controller manager's broadcasters then publish the contract, stamped with its own clock, so
  this stamps with the system clock too (a robot's time: its sim-time samples would be another
  time base beside the broadcasters'), and there is no /clock. Before the effort controller has
  a command, the component's command interfaces are NaN and it sends them: an all-NaN command
  is no command yet (forward_command_controller's own rule), not a refusal.
"""

import math
import time
from typing import Callable, List, Optional, Sequence

from cop_balance_msgs_py import (hardware_names, HARDWARE_JOINT_COMMANDS, HARDWARE_JOINT_STATES,
                                 load_cell, LOAD_CELL_INTERFACE, relative, TOPIC_COMMANDS,
                                 TOPIC_JOINT_STATES)
from cop_balance_msgs_py.cdr import (CdrError, decode_float64_array, JointStateDecoder,
                                     JointStateEncoder, WrenchStampedEncoder)
from cop_balance_msgs_py.qos import COMMAND_QOS, SENSOR_QOS
from cop_balance_msgs_py.runtime import decode_raw

#: on_command(efforts in the sim's joint order, or None with the reason it is refused)
OnCommand = Callable[[Optional[Sequence[float]], str], None]


class ContractIO:
    """The topic contract (module docstring)."""

    name = 'contract'
    publishes_clock = True

    def __init__(self, node, streams, joints: Sequence[str], robot,
                 on_command: OnCommand) -> None:
        from geometry_msgs.msg import WrenchStamped
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        self._joints = tuple(joints)
        self._on_command = on_command
        self.pub_joints = node.create_publisher(JointState, relative(TOPIC_JOINT_STATES),
                                                SENSOR_QOS)
        self.pub_corner = [node.create_publisher(WrenchStamped, relative(t), SENSOR_QOS)
                           for t in streams.corner_topics]
        # Commands arrive as CDR bytes and the sample leaves as bytes (cop_balance_msgs_py.cdr:
        # rclpy's message conversion cost more per step than the physics).
        node.create_subscription(Float64MultiArray, relative(TOPIC_COMMANDS), self._take,
                                 COMMAND_QOS, raw=True)
        self.commands_topic = node.resolve_topic_name(relative(TOPIC_COMMANDS))
        self._encode_joints = JointStateEncoder(self._joints)
        self._encode_wrench = [WrenchStampedEncoder(frame) for frame in streams.frames]
        self._msg_type = Float64MultiArray

    @property
    def sample_publishers(self) -> List:
        """The publishers whose readers gate the start (min_subscribers)."""
        return [self.pub_joints] + self.pub_corner

    def stamp_ns(self, sim_ns: int) -> int:
        return sim_ns

    def publish(self, sec: int, nsec: int, obs) -> None:
        self.pub_joints.publish(self._encode_joints(sec, nsec, obs.q, obs.q_dot, obs.effort))
        for encode, pub, f in zip(self._encode_wrench, self.pub_corner, obs.F):
            pub.publish(encode(sec, nsec, f))

    def _take(self, buf: bytes) -> None:
        try:
            data = decode_raw(buf, decode_float64_array, self._msg_type, lambda m: m.data)
        except CdrError as exc:
            self._on_command(None, f'it does not deserialize ({exc})')
            return
        if len(data) != len(self._joints) or not all(math.isfinite(x) for x in data):
            self._on_command(None, f'need {len(self._joints)} finite efforts in the order '
                                   f'{self._joints}, got {list(data)}')
            return
        self._on_command(tuple(data), '')


class TopicHardwareIO:
    """The sim behind a genuine controller manager (module docstring)."""

    name = 'ros2_control_topics'
    publishes_clock = False
    #: [s] how often the load cells' pal_statistics names go out again: CMTopicSystem reads
    #: them sensor-data QoS (best effort, volatile), so one sent before it subscribed is lost.
    NAMES_PERIOD = 0.1

    def __init__(self, node, streams, joints: Sequence[str], robot,
                 on_command: OnCommand) -> None:
        try:
            from pal_statistics_msgs.msg import StatisticsNames, StatisticsValues
        except ImportError:
            raise ValueError('hardware_interface ros2_control_topics needs pal_statistics_msgs '
                             '(ros2_control\'s; source the ros2_control install)') from None
        from sensor_msgs.msg import JointState
        self._joints = tuple(joints)
        self._on_command = on_command
        _, cells_hw = hardware_names(robot.name)
        self.pub_joints = node.create_publisher(JointState, relative(HARDWARE_JOINT_STATES),
                                                SENSOR_QOS)
        self.pub_names = node.create_publisher(StatisticsNames, f'{cells_hw}/names', SENSOR_QOS)
        self.pub_values = node.create_publisher(StatisticsValues, f'{cells_hw}/values',
                                                SENSOR_QOS)
        node.create_subscription(JointState, relative(HARDWARE_JOINT_COMMANDS), self._take,
                                 COMMAND_QOS, raw=True)
        self.commands_topic = node.resolve_topic_name(relative(HARDWARE_JOINT_COMMANDS))
        self._names = StatisticsNames(names=[f'state_interface.{load_cell(c)}/'
                                             f'{LOAD_CELL_INTERFACE}' for c in streams.corners],
                                      names_version=1)
        self._values = StatisticsValues(names_version=1)
        self._names_due = 0.0
        self._encode_joints = JointStateEncoder(self._joints)
        self._decode = JointStateDecoder()
        self._msg_type = JointState

    @property
    def sample_publishers(self) -> List:
        return [self.pub_joints, self.pub_values]

    def stamp_ns(self, sim_ns: int) -> int:
        return time.time_ns()

    def publish(self, sec: int, nsec: int, obs) -> None:
        self.pub_joints.publish(self._encode_joints(sec, nsec, obs.q, obs.q_dot, obs.effort))
        now = time.monotonic()
        if now >= self._names_due:
            self._names_due = now + self.NAMES_PERIOD
            self._names.header.stamp.sec, self._names.header.stamp.nanosec = sec, nsec
            self.pub_names.publish(self._names)
        self._values.header.stamp.sec, self._values.header.stamp.nanosec = sec, nsec
        self._values.values = [float(f) for f in obs.F]
        self.pub_values.publish(self._values)

    def _take(self, buf: bytes) -> None:
        try:
            _, names, _, _, effort = decode_raw(
                buf, self._decode, self._msg_type,
                lambda m: (0, tuple(m.name), m.position, m.velocity, m.effort))
        except CdrError as exc:
            self._on_command(None, f'it does not deserialize ({exc})')
            return
        if len(effort) != len(names) or set(names) != set(self._joints):
            self._on_command(None, f'need the efforts of {self._joints} by name, got names '
                                   f'{list(names)} and {len(effort)} efforts')
            return
        by_name = dict(zip(names, effort))
        data = tuple(by_name[j] for j in self._joints)
        if all(math.isnan(x) for x in data):
            return          # the effort controller has no command yet (module docstring)
        if not all(math.isfinite(x) for x in data):
            self._on_command(None, f'non-finite efforts {list(data)}')
            return
        self._on_command(data, '')


HARDWARE_IO = {io.name: io for io in (ContractIO, TopicHardwareIO)}
