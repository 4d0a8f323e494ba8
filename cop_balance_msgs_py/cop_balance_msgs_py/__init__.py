"""The cop_balance topic contract: names, frames, joint order and QoS, in one place.

Everything a node or a hardware driver needs to talk to the others is defined here, on standard
message types only (no custom .msg). Import the constants; never spell a topic string in a node.

Plain constants import without rclpy; the QoS profiles live in :mod:`cop_balance_msgs_py.qos`
so that the numpy-only core can use the names without pulling in ROS.
"""

from cop_balance_msgs_py.contract import *  # noqa: F401,F403
from cop_balance_msgs_py.contract import __all__  # noqa: F401
