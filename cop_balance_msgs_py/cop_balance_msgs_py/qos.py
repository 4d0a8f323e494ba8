"""QoS profiles of the contract (rclpy needed).

All streams are RELIABLE / VOLATILE / KEEP_LAST, as ros2_control's broadcasters and
JointGroupEffortController use (SystemDefaults), with a deep history (DEPTH samples, 1 s at
1 kHz): with KEEP_LAST a reliable writer overwrites what a slow reader has not taken yet, so the
depth on both sides is what lets the recorder fall behind briefly without losing a message.
rclpy's time source subscribes /clock best-effort, which is compatible.

FASTDDS_PROFILE is the Fast DDS XML profile the nodes run with (reliable writers' heartbeat
period 50 ms instead of 3 s: see the file); ``cop-balance run`` and the launch file set
FASTRTPS_DEFAULT_PROFILES_FILE to it unless the user has a profile of their own.
"""

from pathlib import Path

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DEPTH = 1000

FASTDDS_PROFILE = Path(__file__).with_name('fastdds.xml')
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')

SENSOR_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
STATUS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=DEPTH,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

#: /robot_description: latched for late joiners, as robot_state_publisher offers it.
DESCRIPTION_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


#: /sim/external_force: latched, the force in effect for a late joiner.
EXTERNAL_FORCE_QOS = DESCRIPTION_QOS

#: /cop_balance/markers: reliable, a short history (RViz and Foxglove subscribe reliable).
MARKERS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def qos_for_topic(topic: str) -> QoSProfile:
    """The contract QoS of a contract topic (STATUS_QOS for any other topic)."""
    from cop_balance_msgs_py.contract import (SENSOR_TOPICS, TOPIC_CLOCK, TOPIC_COMMANDS,
                                              TOPIC_EXTERNAL_FORCE, TOPIC_MARKERS,
                                              TOPIC_ROBOT_DESCRIPTION)
    if topic == TOPIC_ROBOT_DESCRIPTION:
        return DESCRIPTION_QOS
    if topic == TOPIC_EXTERNAL_FORCE:
        return EXTERNAL_FORCE_QOS
    if topic == TOPIC_MARKERS:
        return MARKERS_QOS
    if topic in SENSOR_TOPICS:
        return SENSOR_QOS
    if topic == TOPIC_COMMANDS:
        return COMMAND_QOS
    if topic == TOPIC_CLOCK:
        return CLOCK_QOS
    return STATUS_QOS
