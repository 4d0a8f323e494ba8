"""The Fast DDS profile the nodes run with (cop_balance_msgs_py/fastdds.xml): set by
ros_environment unless the user has one, and in effect - a reliable writer's samples are
acknowledged within about one heartbeat period (50 ms) instead of Fast DDS's default 3 s."""

import os
import re
import subprocess
import sys

from cop_balance_tools.launcher import ros_environment
from cop_balance_msgs_py.qos import FASTDDS_PROFILE, PROFILE_VARIABLES

# A reliable reader in one process, a reliable writer in another that publishes a burst of 100
# and waits until the reader has acknowledged all of it (a reader acknowledges on the writer's
# heartbeat).
READER = '''
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
rclpy.init()
n = Node('profile_reader')
n.create_subscription(Float64MultiArray, '/profile_probe', lambda m: None,
                      QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
print('ready', flush=True)
try:
    rclpy.spin(n)
except Exception:
    pass
'''
WRITER = '''
import time
import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
rclpy.init()
n = Node('profile_writer')
p = n.create_publisher(Float64MultiArray, '/profile_probe',
                       QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
deadline = time.monotonic() + 30
while p.get_subscription_count() < 1 and time.monotonic() < deadline:
    time.sleep(0.01)
waits = []
for _ in range(3):
    time.sleep(0.2)
    for _ in range(100):
        p.publish(Float64MultiArray())
    t0 = time.monotonic()
    acked = p.wait_for_all_acked(Duration(seconds=10))
    waits.append(time.monotonic() - t0 if acked else float('inf'))
print('waits', max(waits), flush=True)
'''


def test_ros_environment_sets_the_profile_unless_the_user_has_one():
    env = ros_environment({})
    assert env[PROFILE_VARIABLES[0]] == str(FASTDDS_PROFILE) and FASTDDS_PROFILE.is_file()
    for var in PROFILE_VARIABLES:
        env = ros_environment({var: '/my/profile.xml'})
        assert env[var] == '/my/profile.xml'
        assert all(env.get(v) in (None, '/my/profile.xml') for v in PROFILE_VARIABLES)


def _ack_wait(env):
    reader = subprocess.Popen([sys.executable, '-c', READER], env=env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        assert reader.stdout.readline().strip() == 'ready'
        out = subprocess.run([sys.executable, '-c', WRITER], env=env, capture_output=True,
                             text=True, timeout=120)
    finally:
        reader.terminate()
        reader.communicate(timeout=30)
    assert 'Error' not in out.stderr, out.stderr   # Fast DDS reports XML errors on stderr
    return float(re.search(r'waits (\S+)', out.stdout).group(1))


def test_reliable_writers_are_acknowledged_within_a_heartbeat_period():
    with_profile = _ack_wait(ros_environment(dict(os.environ)))
    without = _ack_wait({k: v for k, v in os.environ.items() if k not in PROFILE_VARIABLES})
    # Heartbeat period 50 ms + the reader's heartbeat response delay 5 ms = 55 ms (measured
    # 0.055 s); Fast DDS's default period is 3 s (measured 2.8 s). Bounds with room for a
    # loaded machine in between.
    assert with_profile < 0.5, with_profile
    assert without > 1.0, without


# A publisher process started next to a running subscriber: how long until it is matched.
MATCHER = '''
import time
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
rclpy.init()
n = Node('profile_matcher')
p = n.create_publisher(Float64MultiArray, '/profile_probe',
                       QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
t0 = time.monotonic()
while p.get_subscription_count() < 1 and time.monotonic() - t0 < 10:
    time.sleep(0.001)
print('matched', time.monotonic() - t0, flush=True)
'''


def test_a_participant_started_later_is_matched_within_a_few_announcement_periods():
    # The profile's 100 ms participant announcements: a new publisher next to a running
    # subscriber is matched in 0.01-0.2 s (measured 12 of 12); with Fast DDS's 3 s default 4 of
    # 10 such publishers waited 1.6-2.7 s (the older participant answers on its next
    # announcement). Bound with room for a loaded machine.
    env = ros_environment(dict(os.environ))
    reader = subprocess.Popen([sys.executable, '-c', READER], env=env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        assert reader.stdout.readline().strip() == 'ready'
        waits = []
        for _ in range(8):
            out = subprocess.run([sys.executable, '-c', MATCHER], env=env, capture_output=True,
                                 text=True, timeout=60)
            waits.append(float(re.search(r'matched (\S+)', out.stdout).group(1)))
    finally:
        reader.terminate()
        reader.communicate(timeout=30)
    assert max(waits) < 0.6, waits
