#!/usr/bin/env python3
"""Benchmarks (figures, not pass/fail). Absolute timings on a shared 2-core machine
are noisy, so every figure is measured side by side with its reference in the same run.

1. Controller core step (scalar math) against an np.linalg.pinv version of the same step.
2. Sensor-to-command latency inside the controller node (last sensor message of a sample in,
   command published), from the node's own measurement during a recorded lockstep run.
3. Lockstep rate through ROS (five processes, Fast DDS) with recording on (`cop-balance run`:
   recorder, markers node and trajectory at nice 10, the project's Fast DDS profile), against
   the same without the markers node, at nice 0, with Fast DDS's default writer heartbeat (3 s
   instead of the profile's 50 ms), without the recorder, and with the
   SingleThreadedExecutor.
4. Sensor-message codec: rclpy's message conversion (serialize / deserialize) against the
   cop_balance_msgs_py.cdr functions the sim and controller use, per message.
5. Replay of the 10 s, 1 kHz sample bag at --rate 1 and 5 while the recorder records it:
   messages delivered and inter-message timing error.

Usage: python bench/bench.py [--duration S] [--repeat N]
"""

import argparse
import json
import math
import os
from pathlib import Path
import re
import statistics
import subprocess
import sys
import tempfile
import timeit

import numpy as np

from cop_balance_controller import cop_feedback
from cop_balance_controller.controller_params import PARAMS
from cop_balance_controller.cop_feedback import CopBalanceController
from cop_balance_controller.model import BipedModel
from cop_balance_controller.plants import PLANTS
from cop_balance_msgs_py import JOINT_OFFSET, JOINT_SIGN, PLANT_DOUBLE_SUPPORT
from cop_balance_msgs_py.paramspec import defaults
from cop_balance_sim.robots import default_robot


def pinv_step(params, integral, dt, q, q_dot, F, P_d):
    """The same control law with numpy arrays and eq. (35) through np.linalg.pinv."""
    sign, off = np.asarray(params.joint_sign), np.asarray(params.joint_offset)
    theta = sign * np.asarray(q) + off
    theta_dot = sign * np.asarray(q_dot)
    phi = 0.5 * (theta[0] - theta[3])
    phi_dot = 0.5 * (theta_dot[0] - theta_dot[3])
    F = np.asarray(F)
    corners = np.array([-(params.x_f + params.l_f), -(params.x_f - params.l_f),
                        params.x_f - params.l_f, params.x_f + params.l_f])
    P = float(corners @ F / F.sum())
    integral = integral + (P_d - P) * dt
    tau_phi = -params.kd * phi_dot + params.kp * (params.phi_desired - phi) + params.kf * integral
    J = cop_feedback.jacobian(theta, params.L, params.l_B)
    m = params.ankle_margin * params.l_f
    tau, _ = cop_feedback.distribute_pinv(tau_phi, J, params.ankle_mode, m * (F[0] + F[1]),
                                          m * (F[2] + F[3]))
    return sign * np.clip(tau, -params.hip_effort_limit, params.hip_effort_limit), integral


def bench_core(n=20000, repeat=7):
    robot = default_robot()
    m = BipedModel.from_description(robot)
    params = PLANTS[PLANT_DOUBLE_SUPPORT].law_params(defaults(PARAMS), robot)
    q = [(t - o) / s for t, s, o in zip(m.initial_theta(), JOINT_SIGN, JOINT_OFFSET)]
    q_dot = [0.01, -0.02, 0.02, -0.01]
    F = [12.0, 12.1, 12.3, 12.4]
    c = CopBalanceController(params)
    # Same inputs, same outputs (up to rounding): the comparison is like for like.
    tau_fast = c.step(0.001, q, q_dot, F, 0.01).tau
    tau_ref, _ = pinv_step(params, 0.0, 0.001, q, q_dot, F, 0.01)
    assert np.allclose(tau_fast, tau_ref, atol=1e-12), (tau_fast, tau_ref)
    c.reset()
    fast = [t / n * 1e6 for t in timeit.repeat(lambda: c.step(0.001, q, q_dot, F, 0.01),
                                               number=n, repeat=repeat)]
    n_ref = n // 10  # the pinv version is slower: fewer calls per batch
    ref = [t / n_ref * 1e6 for t in timeit.repeat(
        lambda: pinv_step(params, 0.0, 0.001, q, q_dot, F, 0.01), number=n_ref,
        repeat=repeat)]
    return statistics.median(fast), statistics.median(ref)


def bench_codec(n=20000, repeat=5):
    """us per message: (rclpy deserialize, cdr decode, rclpy serialize, cdr encode)."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    from cop_balance_msgs_py import CORNER_FRAMES, JOINT_NAMES
    from cop_balance_msgs_py.cdr import (decode_joint_state, decode_wrench_force_z,
                                         JointStateDecoder, JointStateEncoder,
                                         WrenchStampedEncoder)
    js = JointState(name=list(JOINT_NAMES), position=[0.1] * 4, velocity=[0.2] * 4,
                    effort=[0.3] * 4)
    w = WrenchStamped()
    w.header.frame_id = CORNER_FRAMES[0]
    w.wrench.force.z = 12.3
    enc_js, enc_w = JointStateEncoder(JOINT_NAMES), WrenchStampedEncoder(CORNER_FRAMES[0])
    b_js, b_w = serialize_message(js), serialize_message(w)
    assert decode_joint_state(enc_js(0, 0, js.position, js.velocity, js.effort))[2:] == \
        decode_joint_state(b_js)[2:]

    def us(fn):
        times = timeit.repeat(fn, number=n, repeat=repeat)
        return statistics.median(t / n * 1e6 for t in times)
    decode_stream = JointStateDecoder()   # as the controller reads its stream
    return {
        'JointState': (us(lambda: deserialize_message(b_js, JointState)),
                       us(lambda: decode_stream(b_js)), us(lambda: serialize_message(js)),
                       us(lambda: enc_js(1, 2, js.position, js.velocity, js.effort))),
        'WrenchStamped': (us(lambda: deserialize_message(b_w, WrenchStamped)),
                          us(lambda: decode_wrench_force_z(b_w)),
                          us(lambda: serialize_message(w)), us(lambda: enc_w(1, 2, 12.3)))}


DEFAULT_HEARTBEAT_PROFILE = '''<?xml version="1.0" encoding="UTF-8"?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <data_writer profile_name="fast_dds_default" is_default_profile="true">
    <times><heartbeatPeriod><sec>3</sec><nanosec>0</nanosec></heartbeatPeriod></times>
  </data_writer>
</profiles>
'''


def run_system(duration, record=True, executor='events', nice=None, profile=None,
               markers=True):
    env = dict(os.environ, COP_BALANCE_EXECUTOR=executor)
    if profile is not None:   # a Fast DDS profile of the user's: cop-balance run keeps it
        path = Path(tempfile.mkdtemp(prefix='cop_bench_dds_')) / 'profile.xml'
        path.write_text(profile)
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(path)
    out = Path(tempfile.mkdtemp(prefix='cop_bench_'))
    cmd = [sys.executable, '-m', 'cop_balance_tools.cli', 'run', '--out', str(out),
           '--duration', str(duration)]
    if nice is not None:
        cmd += ['--background-nice', str(nice)]
    if not record:
        cmd.append('--no-record')
    if not markers:
        cmd.append('--no-markers')
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    if proc.returncode != 0:
        raise RuntimeError(proc.stdout[-2000:] + proc.stderr[-2000:])
    rate = float(re.search(r'\(([\d.]+) x real time', proc.stdout).group(1))
    log = (out / 'logs' / 'cop_balance_controller.log').read_text()
    lat = re.search(r'latency p50 ([\d.]+) us, p99 ([\d.]+) us', log)
    return rate, (float(lat.group(1)), float(lat.group(2))) if lat else (math.nan, math.nan)


def bench_replay(rate):
    """Play bags/paper_fx0 (contract topics) into a recorder; (delivered, sent, p50, p99 ms)."""
    import signal
    from cop_balance_tools.bags.bag import read_decoded, read_messages
    from cop_balance_msgs_py import STATUS_RECORDER, TOPIC_DIAGNOSTICS, TOPIC_TYPES
    root = Path(__file__).resolve().parents[1]
    bag = root / 'bags' / 'paper_fx0'
    topics = sorted(TOPIC_TYPES)
    out = Path(tempfile.mkdtemp(prefix='cop_bench_play_')) / 'bag'
    rec = subprocess.Popen([sys.executable, '-m', 'cop_balance_tools.nodes.recorder_node',
                            '--ros-args', '-p', f'bag_path:={out}'],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        proc = subprocess.run([sys.executable, '-m', 'cop_balance_tools.cli', 'play',
                               str(bag), '--rate', str(rate), '--topics', *topics,
                               '--wait-subscribers', '1'], capture_output=True, text=True,
                              timeout=600)
    finally:
        rec.send_signal(signal.SIGINT)
        rec.communicate(timeout=60)
    m = re.search(r'p50 ([\d.]+) ms, p99 ([\d.]+) ms', proc.stdout)
    sent = sum(1 for _ in read_messages(bag, topics))
    # The recorder's own status on /diagnostics is in its bag too, not a replayed message.
    own = sum(any(st.name == STATUS_RECORDER for st in msg.status)
              for _, msg in read_decoded(out, [TOPIC_DIAGNOSTICS])[TOPIC_DIAGNOSTICS])
    delivered = sum(1 for _ in read_messages(out, topics)) - own
    return delivered, sent, float(m.group(1)), float(m.group(2))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--repeat', type=int, default=2)
    args = parser.parse_args()
    results = {}
    fast, ref = bench_core()
    results['core_step_us_median'] = fast
    results['core_step_pinv_us_median'] = ref
    print(f'core step: {fast:.2f} us median (target <= 10 us); np.linalg.pinv version '
          f'{ref:.2f} us; ratio {ref / fast:.1f}x')
    codec = bench_codec()
    results['codec_us'] = codec
    for name, (des, dec, ser, enc) in codec.items():
        print(f'{name}: rclpy deserialize {des:.2f} us vs cdr decode {dec:.2f} us; rclpy '
              f'serialize {ser:.2f} us vs cdr encode {enc:.2f} us')
    rows = []
    for label, record, ex, nice, profile, markers in (
            ('recording, EventsExecutor', True, 'events', None, None, True),
            ('recording, no markers node', True, 'events', None, None, False),
            ('recording, recorder and trajectory at nice 0', True, 'events', 0, None, True),
            ('recording, Fast DDS default heartbeat 3 s', True, 'events', None,
             DEFAULT_HEARTBEAT_PROFILE, True),
            ('no recorder, EventsExecutor', False, 'events', None, None, True),
            ('recording, SingleThreadedExecutor', True, 'single', None, None, True)):
        for _ in range(args.repeat):
            rate, lat = run_system(args.duration, record, ex, nice, profile, markers)
            rows.append((label, rate, lat))
            print(f'lockstep {args.duration:.0f} s at 1 kHz, {label}: {rate:.2f} x real time; '
                  f'controller sensor-to-command p50 {lat[0]:.0f} us, p99 {lat[1]:.0f} us')
    for label in dict.fromkeys(r[0] for r in rows):
        rates = [r[1] for r in rows if r[0] == label]
        p99 = [r[2][1] for r in rows if r[0] == label]
        results[label] = {'rate_x_real_time': rates, 'latency_p99_us': p99}
    base = statistics.mean(results['recording, EventsExecutor']['rate_x_real_time'])
    single = statistics.mean(results['recording, SingleThreadedExecutor']['rate_x_real_time'])
    norec = statistics.mean(results['no recorder, EventsExecutor']['rate_x_real_time'])
    nice0 = statistics.mean(
        results['recording, recorder and trajectory at nice 0']['rate_x_real_time'])
    hb3 = statistics.mean(
        results['recording, Fast DDS default heartbeat 3 s']['rate_x_real_time'])
    print(f'summary: recording {base:.2f} x real time (target >= 1.5; {nice0:.2f} x with '
          f'recorder and trajectory at nice 0, {hb3:.2f} x with the 3 s heartbeat); without '
          f'recorder {norec:.2f} x; EventsExecutor / SingleThreadedExecutor = '
          f'{base / single:.2f}')
    for rate in (1.0, 5.0):
        delivered, sent, p50, p99 = bench_replay(rate)
        results[f'replay_rate_{rate:g}'] = {'delivered': delivered, 'sent': sent,
                                            'timing_error_p50_ms': p50,
                                            'timing_error_p99_ms': p99}
        print(f'replay at --rate {rate:g}: {delivered} of {sent} messages recorded again; '
              f'timing error p50 {p50:.3f} ms, p99 {p99:.3f} ms (target p99 <= 1 ms at rate 1)')
    print(json.dumps(results))


if __name__ == '__main__':
    main()
