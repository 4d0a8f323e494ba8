"""The Fast DDS profile the nodes run with (cop_balance_msgs_py/fastdds.xml): set by
ros_environment unless the user has one, and in effect - a reliable writer's samples are
acknowledged within about one heartbeat period (50 ms) instead of Fast DDS's default 3 s."""

import os
import re
import signal
import subprocess
import sys
import time

from cop_balance_tools.runs.launcher import ros_environment
from cop_balance_msgs_py.qos import FASTDDS_PROFILE, PROFILE_VARIABLES

# A reliable reader in one process, a reliable writer in another that publishes a burst of 100
# and waits until the reader has acknowledged all of it (a reader acknowledges on the writer's
# heartbeat).
# It spins until its stdin closes (no signal in the way of the measurement); SIGUSR1 prints its
# stacks, for a reader that does not end.
READER = '''
import faulthandler, signal, sys, threading
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
faulthandler.register(signal.SIGUSR1, all_threads=True)
rclpy.init()
n = Node('profile_reader')
n.create_subscription(Float64MultiArray, '/profile_probe', lambda m: None,
                      QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
closed = threading.Event()
threading.Thread(target=lambda: (sys.stdin.read(), closed.set()), daemon=True).start()
print('ready', flush=True)
while not closed.is_set():
    rclpy.spin_once(n, timeout_sec=0.1)
n.destroy_node()
rclpy.shutdown()
print('done', flush=True)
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


def _start_reader(env):
    reader = subprocess.Popen([sys.executable, '-c', READER], env=env, text=True,
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT)
    assert reader.stdout.readline().strip() == 'ready'
    return reader


def _end_reader(reader) -> None:
    """Close the reader's stdin and wait for it to end; one that hangs is killed after its
    stacks are printed (it is the probe, not the measurement)."""
    reader.stdin.close()
    try:
        reader.wait(30)
    except subprocess.TimeoutExpired:
        reader.send_signal(signal.SIGUSR1)
        time.sleep(1.0)
        reader.kill()
        print('probe reader did not end; its stacks:\n' + reader.stdout.read())
    reader.wait()


def _ack_wait(env):
    reader = _start_reader(env)
    try:
        out = subprocess.run([sys.executable, '-c', WRITER], env=env, capture_output=True,
                             text=True, timeout=120)
    finally:
        _end_reader(reader)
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
    reader = _start_reader(env)
    try:
        waits = []
        for _ in range(8):
            out = subprocess.run([sys.executable, '-c', MATCHER], env=env, capture_output=True,
                                 text=True, timeout=60)
            waits.append(float(re.search(r'matched (\S+)', out.stdout).group(1)))
    finally:
        _end_reader(reader)
    assert max(waits) < 0.6, waits
