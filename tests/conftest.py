"""Test isolation: local-only discovery and a ROS domain of this test run's own; the nodes'
Fast DDS profile for the in-process ones too (as cop-balance run sets it)."""

import os

from cop_balance_tools.launcher import ros_environment

os.environ.update(ros_environment())
if 'COP_BALANCE_TEST_DOMAIN' not in os.environ:
    # Parallel runs on one machine must not cross-talk: pick a domain from the pid (1..100).
    os.environ['COP_BALANCE_TEST_DOMAIN'] = str(1 + os.getpid() % 100)
os.environ['ROS_DOMAIN_ID'] = os.environ['COP_BALANCE_TEST_DOMAIN']


import pytest  # noqa: E402


@pytest.fixture
def ros():
    """rclpy initialized (wall time) with a SingleThreadedExecutor; shut down afterwards."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init(args=['--ros-args', '-p', 'use_sim_time:=false'])
    executor = SingleThreadedExecutor()
    yield executor
    executor.shutdown()
    rclpy.try_shutdown()
