#!/usr/bin/env python3
"""The transport floor of the lockstep loop, and the lockstep step split into its parts.

Two bare rclpy processes with the project's QoS (cop_balance_msgs_py.qos), Fast DDS profile
(launcher.ros_environment), executor (runtime.make_executor) and CDR codec: a ``driver`` that
publishes the messages the sim publishes per step (/joint_states, the four /foot_forces/*,
/sim/true_cop, /clock) and waits for one command, and an ``answer`` process that publishes a
command once it holds the five sensor messages of one stamp - no physics, no law. Its step
time is the floor: what two processes exchanging one step's messages cost on this machine.

Then, side by side in the same run: the physics step (the pybullet backend's step + observe,
in this process), the law (the controller core's step) and one lockstep run through the nodes
(`cop-balance run`, recording, 10 s): the lockstep step = physics + law + floor + the rest (the
nodes' own work: taking and checking messages, the recorder, markers and trajectory sharing
the two cores).

    .venv/bin/python bench/floor.py [--steps 5000] [--duration 10]
"""

import argparse
import json
import os
from pathlib import Path
import statistics
import struct
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))


def _stamp(buf: bytes) -> int:
    """header.stamp of a serialized message with a header (4-byte encapsulation first) [ns]."""
    sec, nsec = struct.unpack_from('<iI', buf, 4)
    return sec * 1_000_000_000 + nsec


def answer() -> int:
    """Publish a command whenever the five sensor messages of one stamp are in."""
    import rclpy
    from rclpy.node import Node
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from cop_balance_msgs_py import SENSOR_TOPICS, TOPIC_COMMANDS, TOPIC_JOINT_STATES
    from cop_balance_msgs_py.cdr import Float64ArrayEncoder
    from cop_balance_msgs_py.qos import COMMAND_QOS, SENSOR_QOS
    from cop_balance_msgs_py.runtime import make_executor, spin
    rclpy.init()
    node = Node('floor_answer')
    pub = node.create_publisher(Float64MultiArray, TOPIC_COMMANDS, COMMAND_QOS)
    command = Float64ArrayEncoder(4)([0.0] * 4)
    pending = {}

    def on_message(buf: bytes) -> None:
        stamp = _stamp(buf)
        n = pending.get(stamp, 0) + 1
        if n == len(SENSOR_TOPICS):
            del pending[stamp]
            pub.publish(command)
        else:
            pending[stamp] = n
    for topic in SENSOR_TOPICS:
        msg_type = JointState if topic == TOPIC_JOINT_STATES else WrenchStamped
        node.create_subscription(msg_type, topic, on_message, SENSOR_QOS, raw=True)
    executor = make_executor()
    executor.add_node(node)
    try:
        spin(executor)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    rclpy.try_shutdown()
    return 0


def floor(steps: int) -> dict:
    """Per-step wall time of the two-process exchange [us]: median, p99, mean."""
    import rclpy
    from rclpy.node import Node
    from geometry_msgs.msg import PointStamped, WrenchStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from cop_balance_msgs_py import (CORNER_FRAMES, CORNER_NAMES, JOINT_NAMES, TOPIC_CLOCK,
                                     TOPIC_COMMANDS, TOPIC_FOOT_FORCES, TOPIC_JOINT_STATES,
                                     TOPIC_TRUE_COP, WORLD_FRAME)
    from cop_balance_msgs_py.cdr import (ClockEncoder, JointStateEncoder, PointStampedEncoder,
                                         WrenchStampedEncoder)
    from cop_balance_msgs_py.qos import CLOCK_QOS, COMMAND_QOS, SENSOR_QOS, STATUS_QOS
    from cop_balance_msgs_py.runtime import make_executor
    rclpy.init()
    node = Node('floor_driver')
    pub_js = node.create_publisher(JointState, TOPIC_JOINT_STATES, SENSOR_QOS)
    pub_w = [node.create_publisher(WrenchStamped, TOPIC_FOOT_FORCES[c], SENSOR_QOS)
             for c in CORNER_NAMES]
    pub_true = node.create_publisher(PointStamped, TOPIC_TRUE_COP, STATUS_QOS)
    pub_clock = node.create_publisher(Clock, TOPIC_CLOCK, CLOCK_QOS)
    enc_js, enc_true, enc_clock = (JointStateEncoder(JOINT_NAMES),
                                   PointStampedEncoder(WORLD_FRAME), ClockEncoder())
    enc_w = [WrenchStampedEncoder(f) for f in CORNER_FRAMES]
    got = []
    node.create_subscription(Float64MultiArray, TOPIC_COMMANDS, got.append, COMMAND_QOS,
                             raw=True)
    executor = make_executor()
    executor.add_node(node)
    answerer = subprocess.Popen([sys.executable, __file__, '--role', 'answer'])
    try:
        deadline = time.monotonic() + 60
        while not (pub_js.get_subscription_count() and all(p.get_subscription_count()
                                                           for p in pub_w)
                   and node.count_publishers(TOPIC_COMMANDS)):
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise RuntimeError('the answering process did not match')
        q = [0.1, -0.2, -0.2, 0.1]
        times = []
        for k in range(steps + 200):          # the first 200 steps warm up
            sec, nsec = divmod((k + 1) * 1_000_000, 1_000_000_000)
            t0 = time.perf_counter()
            pub_js.publish(enc_js(sec, nsec, q, q, q))
            for pub, enc in zip(pub_w, enc_w):
                pub.publish(enc(sec, nsec, 12.0))
            pub_true.publish(enc_true(sec, nsec, 0.0))
            pub_clock.publish(enc_clock(sec, nsec))
            n = len(got)
            while len(got) == n:
                executor.spin_once(timeout_sec=1.0)
            if k >= 200:
                times.append((time.perf_counter() - t0) * 1e6)
    finally:
        answerer.terminate()
        answerer.wait(timeout=30)
        rclpy.try_shutdown()
    times.sort()
    return {'median_us': statistics.median(times), 'p99_us': times[int(0.99 * len(times))],
            'mean_us': statistics.mean(times)}


def physics_us(n: int = 2000) -> float:
    """Median wall time of one pybullet step + observe under a constant effort [us]."""
    from cop_balance_sim.backend import PybulletBackend, SimConfig
    backend = PybulletBackend(SimConfig())
    tau = (0.0, 0.0, 0.0, 0.0)
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        backend.step(tau)
        times.append((time.perf_counter() - t0) * 1e6)
    backend.close()
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--role', choices=('driver', 'answer'), default='driver')
    ap.add_argument('--steps', type=int, default=5000)
    ap.add_argument('--duration', type=float, default=10.0)
    args = ap.parse_args()
    from cop_balance_tools.runs.launcher import ros_environment
    os.environ.update(ros_environment())
    if args.role == 'answer':
        return answer()
    from bench import bench_core, run_system
    transport = floor(args.steps)
    physics = physics_us()
    law, _ = bench_core()
    rate, lat = run_system(args.duration)
    step = 1e3 / rate                       # [us] of wall time per 1 ms lockstep step
    rest = step - physics - law - transport['median_us']
    print(f'transport floor (two processes, {args.steps} steps): median '
          f'{transport["median_us"]:.0f} us, p99 {transport["p99_us"]:.0f} us per step')
    print(f'lockstep step through the nodes, recording ({rate:.2f} x real time): {step:.0f} us '
          f'= physics {physics:.0f} + law {law:.1f} + floor {transport["median_us"]:.0f} + the '
          f'rest {rest:.0f} us')
    print(json.dumps({'floor': transport, 'physics_us': physics, 'law_us': law,
                      'lockstep_step_us': step, 'rest_us': rest,
                      'controller_latency_us': {'p50': lat[0], 'p99': lat[1]}}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
