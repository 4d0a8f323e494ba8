"""``cop-balance check-driver``: does a live driver (the sim or a hardware stack) meet the topic
contract? Attaches to the graph, listens for ``duration`` s, sends a zero-effort command and a
command of the wrong length, and prints a pass/fail table.

Run it against a driver that streams on its own (hardware, or the sim with ``mode:=realtime``)
and with no controller running: the check publishes commands itself.
"""

import math
import time
from typing import Dict, List, Tuple

import numpy as np

from cop_balance_msgs_py import (CORNER_NAMES, JOINT_NAMES, SENSOR_TOPICS, TOPIC_COMMANDS,
                                 TOPIC_FOOT_FORCES, TOPIC_JOINT_STATES, TOPIC_TYPES)

Check = Tuple[str, bool, str]


def _qos_problem(offered, needed) -> str:
    """Why a publisher's offered QoS is incompatible with the contract subscription ('' if ok)."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    if needed.reliability == ReliabilityPolicy.RELIABLE and \
            offered.reliability == ReliabilityPolicy.BEST_EFFORT:
        return 'offers BEST_EFFORT, the contract subscribes RELIABLE'
    if needed.durability == DurabilityPolicy.TRANSIENT_LOCAL and \
            offered.durability == DurabilityPolicy.VOLATILE:
        return 'offers VOLATILE, a TRANSIENT_LOCAL subscriber needs more'
    return ''


def check_driver(duration: float = 3.0, rate_hz: float = 1000.0, mass_kg: float = 5.0,
                 g: float = 9.81, settle: float = 0.5) -> List[Check]:
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from cop_balance_msgs_py.qos import COMMAND_QOS, SENSOR_QOS

    checks: List[Check] = []
    rclpy.init(args=['cop_balance_check_driver'])
    node = Node('cop_balance_check_driver')
    try:
        # 1. Graph: publishers of every sensor topic with the contract type and compatible QoS,
        #    a subscriber of the command topic.
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and not all(
                node.count_publishers(t) for t in SENSOR_TOPICS):
            time.sleep(0.05)
        for topic in SENSOR_TOPICS:
            infos = node.get_publishers_info_by_topic(topic)
            if not infos:
                checks.append((f'topic {topic}', False, 'no publisher'))
                continue
            types = {i.topic_type for i in infos}
            bad_qos = [p for p in (_qos_problem(i.qos_profile, SENSOR_QOS) for i in infos) if p]
            ok = types == {TOPIC_TYPES[topic]} and not bad_qos
            detail = f'{", ".join(sorted(types))}' + (f'; {bad_qos[0]}' if bad_qos else '')
            if types != {TOPIC_TYPES[topic]}:
                detail += f' (expected {TOPIC_TYPES[topic]})'
            checks.append((f'topic {topic}', ok, detail))
        subs = node.get_subscriptions_info_by_topic(TOPIC_COMMANDS)
        sub_types = {i.topic_type for i in subs}
        checks.append((f'topic {TOPIC_COMMANDS}', sub_types == {TOPIC_TYPES[TOPIC_COMMANDS]},
                       ', '.join(sorted(sub_types)) or 'no subscriber'))

        # 2. Listen.
        js: List[Tuple[int, JointState]] = []
        wr: Dict[str, List[Tuple[int, WrenchStamped]]] = {c: [] for c in CORNER_NAMES}

        def stamp(m):
            return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        node.create_subscription(JointState, TOPIC_JOINT_STATES,
                                 lambda m: js.append((stamp(m), m)), SENSOR_QOS)
        for c in CORNER_NAMES:
            node.create_subscription(WrenchStamped, TOPIC_FOOT_FORCES[c],
                                     lambda m, c=c: wr[c].append((stamp(m), m)), SENSOR_QOS)
        cmd_pub = node.create_publisher(Float64MultiArray, TOPIC_COMMANDS, COMMAND_QOS)

        def spin_for(seconds):
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                rclpy.spin_once(node, timeout_sec=0.01)
        spin_for(settle)
        js.clear()
        for v in wr.values():
            v.clear()
        t0 = time.monotonic()
        spin_for(duration)
        elapsed = time.monotonic() - t0
        checks += _check_streams(js, wr, elapsed, rate_hz, mass_kg * g)

        # 3. Commands: zero effort is applied (the driver reports it), a command of the wrong
        #    length is not.
        n_sub = cmd_pub.get_subscription_count()
        if n_sub == 0:
            checks.append(('zero-effort command', False, 'no subscriber to send it to'))
            return checks
        cmd_pub.publish(Float64MultiArray(data=[0.0] * len(JOINT_NAMES)))
        mark = len(js)
        spin_for(0.3)
        efforts = [list(m.effort) for _, m in js[mark:]]
        ok = bool(efforts) and all(len(e) == len(JOINT_NAMES) and max(map(abs, e)) < 1e-3
                                   for e in efforts[len(efforts) // 2:])
        checks.append(('zero-effort command', ok,
                       f'reported effort after it: {efforts[-1] if efforts else "no samples"}'))
        cmd_pub.publish(Float64MultiArray(data=[1.0] * (len(JOINT_NAMES) - 1)))
        mark = len(js)
        spin_for(0.3)
        efforts = [list(m.effort) for _, m in js[mark:]]
        ok = len(efforts) > 0 and all(max(map(abs, e)) < 1e-3 for e in efforts if e)
        checks.append(('wrong-length command refused', ok,
                       'still streaming, not applied' if ok else
                       (f'applied: reported effort {efforts[-1]}' if efforts
                        else 'driver stopped streaming')))
        cmd_pub.publish(Float64MultiArray(data=[0.0] * len(JOINT_NAMES)))
        spin_for(0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return checks


def _check_streams(js, wr, elapsed, rate_hz, weight) -> List[Check]:
    checks: List[Check] = []
    # Joints by name.
    if not js:
        return checks + [('joint states received', False, 'no /joint_states message')]
    names = [tuple(m.name) for _, m in js]
    missing = sorted(set(JOINT_NAMES) - set(names[-1]))
    dup = len(set(names[-1])) != len(names[-1])
    lengths_ok = all(len(m.position) == len(m.name) and len(m.velocity) == len(m.name)
                     for _, m in js)
    checks.append(('joint names', not missing and not dup and lengths_ok,
                   (f'missing {missing}' if missing else '') + (' duplicate names' if dup else '')
                   + ('' if lengths_ok else ' position/velocity lengths differ from names')
                   or 'all four present'))
    # Rates, stamps.
    streams = {TOPIC_JOINT_STATES: [s for s, _ in js]}
    streams.update({TOPIC_FOOT_FORCES[c]: [s for s, _ in wr[c]] for c in CORNER_NAMES})
    period = 1e9 / rate_hz
    for topic, st in streams.items():
        # The driver's rate from its own stamps (the receive rate of this checker may lag).
        span = (max(st) - min(st)) * 1e-9 if len(st) > 1 else 0.0
        rate = (len(st) - 1) / span if span > 0 else 0.0
        rate_ok = abs(rate - rate_hz) <= 0.15 * rate_hz
        d = np.diff(np.array(st, dtype=np.int64)) if len(st) > 1 else np.array([])
        monotonic = bool(len(d) and np.all(d > 0))
        jumps = int(np.sum(d > 10 * period)) if len(d) else 0
        detail = f'{rate:.1f} Hz (expected {rate_hz:.0f})'
        if not monotonic:
            repeats = int(np.sum(d <= 0)) if len(d) else 0
            detail += f'; stamps not increasing ({repeats} repeated or backwards)'
        if jumps:
            detail += f'; {jumps} stamp jumps > 10 periods'
        if topic == TOPIC_JOINT_STATES and span > 0:
            # Stamps must advance with the wall clock (a driver stamping a stale or slowed
            # clock is caught here).
            pace = span / elapsed
            detail += f'; stamps advance {pace:.2f} s per s'
            rate_ok = rate_ok and abs(pace - 1.0) <= 0.15
        checks.append((f'stream {topic}', rate_ok and monotonic and not jumps, detail))
    # Same stamp on all five messages of a sample.
    sets = [set(st) for st in streams.values()]
    common = set.intersection(*sets)
    union = set.union(*sets)
    # Only stamps well inside the window every stream covers (the edges are cut arbitrarily).
    inner = [s for s in union if max(map(min, sets)) + 5 * period < s < min(map(max, sets))
             - 5 * period] if all(sets) else []
    unmatched = [s for s in inner if s not in common]
    checks.append(('same stamp on the five streams', bool(common) and not unmatched,
                   f'{len(common)} complete samples, {len(unmatched)} stamps missing a stream'))
    # Units: the total vertical force carries the robot's weight while standing.
    by_stamp = [{s: m.wrench.force.z for s, m in wr[c]} for c in CORNER_NAMES]
    totals = [sum(d[s] for d in by_stamp) for s in common]
    mean = float(np.mean(totals)) if totals else math.nan
    ok = bool(totals) and abs(mean - weight) <= 0.2 * weight
    hint = ''
    if totals and abs(mean * 1000 - weight) <= 0.2 * weight:
        hint = ' (looks like kN: the contract is N)'
    frames = {m.header.frame_id for c in CORNER_NAMES for _, m in wr[c][:1]}
    checks.append(('total vertical force', ok,
                   f'{mean:.4g} N, robot weight {weight:.2f} N{hint}'))
    checks.append(('wrench frame_id set', all(frames), ', '.join(sorted(frames)) or 'none'))
    return checks


def print_table(checks: List[Check]) -> None:
    width = max(len(c[0]) for c in checks)
    for name, ok, detail in checks:
        print(f'{"PASS" if ok else "FAIL"}  {name:<{width}}  {detail}')
    failed = sum(1 for c in checks if not c[1])
    print(f'{len(checks) - failed} passed, {failed} failed')
