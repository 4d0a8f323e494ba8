"""QoS profiles of the contract (rclpy needed).

Sensor and command streams are RELIABLE / VOLATILE / KEEP_LAST, as ros2_control's broadcasters
and JointGroupEffortController use (SystemDefaults, depth 10), with a deeper queue so a lockstep
loop or the recorder never loses a sample. /clock is RELIABLE depth 10; rclpy's time source
subscribes it best-effort, which is compatible.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

SENSOR_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
STATUS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def qos_for_topic(topic: str) -> QoSProfile:
    """The contract QoS of a contract topic (STATUS_QOS for any other topic)."""
    from cop_balance_msgs_py.contract import SENSOR_TOPICS, TOPIC_CLOCK, TOPIC_COMMANDS
    if topic in SENSOR_TOPICS:
        return SENSOR_QOS
    if topic == TOPIC_COMMANDS:
        return COMMAND_QOS
    if topic == TOPIC_CLOCK:
        return CLOCK_QOS
    return STATUS_QOS
