"""Isolation: local-only discovery by default, and a ROS domain of the test run's own."""

import os
import subprocess
import sys
import time

import rclpy
from rclpy.node import Node

from cop_balance_tools.runs.launcher import ros_environment
from fault_tools import report, write_report

TALKER = '''
import sys, time, rclpy
from rclpy.node import Node
from std_msgs.msg import String
rclpy.init()
n = Node('isolation_talker_' + sys.argv[1])
p = n.create_publisher(String, '/isolation_probe_' + sys.argv[1], 10)
time.sleep(20)
'''


def test_run_defaults_to_localhost_discovery_unless_the_user_chose():
    assert ros_environment({})['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert ros_environment({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'})[
        'ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'


def test_other_domains_are_not_seen():
    # conftest.py puts this run in domain 1 + pid % 100; a talker in another domain must stay
    # invisible while one in ours is found.
    ours = int(os.environ['ROS_DOMAIN_ID'])
    other = 1 + (ours + 50) % 100
    env_other = dict(os.environ, ROS_DOMAIN_ID=str(other))
    talkers = [subprocess.Popen([sys.executable, '-c', TALKER, 'same'], env=dict(os.environ)),
               subprocess.Popen([sys.executable, '-c', TALKER, 'other'], env=env_other)]
    rclpy.init()
    node = Node('isolation_listener')
    try:
        deadline = time.monotonic() + 15
        seen = set()
        while time.monotonic() < deadline and '/isolation_probe_same' not in seen:
            rclpy.spin_once(node, timeout_sec=0.1)
            seen = {t for t, _ in node.get_topic_names_and_types()}
        time.sleep(1.0)  # the other domain's talker started at the same time
        seen = {t for t, _ in node.get_topic_names_and_types()}
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for p in talkers:
            p.kill()
            p.wait()
    assert '/isolation_probe_same' in seen
    assert '/isolation_probe_other' not in seen
    report('isolation', f'talker in domain {other}, tests in {ours}', 1,
           'not discovered (same-domain talker found)', True)
    write_report()
