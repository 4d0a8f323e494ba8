"""``cop-balance check-driver``: does a live driver (the sim or a hardware stack) meet the topic
contract? Attaches to the graph, listens for ``duration`` s, commands the efforts the joints
measure now (so a standing robot keeps standing) and checks that the driver applies them, and
prints a pass/fail table.

Run it against a driver that streams on its own (hardware, or the sim with ``mode:=realtime``)
and with no controller running: the check publishes commands itself. Zero efforts commanded
where the joints report zero already (a mock system, a robot without load) show the command is
taken, not that it is applied: the row then passes with a warning that says so, and
``probe_effort`` commands that effort on every joint instead (a mock system, which mirrors each
command into its effort state, or a robot on a stand). Two probes are opt-in:
``zero_effort`` commands zero instead (only for a robot that is supported: it falls otherwise),
``wrong_length`` sends a command of the wrong length and checks it is not applied - on a
ros2_control stack that makes ``JointGroupEffortController::update`` return an error, and the
controller manager deactivates the controller (zero effort, commands ignored until it is
activated again), so the check prints the command that re-activates it.
"""

import math
import time
from typing import Dict, List, NamedTuple

import numpy as np

from cop_balance_controller.controller_params import STAMP_TOLERANCE
from cop_balance_msgs_py import (CORNER_NAMES, G, JOINT_NAMES, normalize_namespace, qualified,
                                 relative, SENSOR_TOPICS, TOPIC_COMMANDS, TOPIC_FOOT_FORCES,
                                 TOPIC_JOINT_STATES, TOPIC_TYPES)


class Check(NamedTuple):
    """A row of the table: passed (``ok``), and when it passed with something to say, a
    warning (printed WARN; the exit code counts failures only)."""
    name: str
    ok: bool
    detail: str
    warning: bool = False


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


#: The command that re-activates the effort controller after the wrong-length probe (Jazzy).
REACTIVATE = 'ros2 control switch_controllers --activate effort_controller'


def check_driver(duration: float = 3.0, rate_hz: float = 1000.0, mass_kg: float = 5.0,
                 g: float = G, settle: float = 0.5, stamp_tolerance: float = STAMP_TOLERANCE,
                 effort_tolerance: float = 0.05, zero_effort: bool = False,
                 wrong_length: bool = False, namespace: str = '/',
                 probe_effort: float = None) -> List[Check]:
    """The rows of the table. ``stamp_tolerance``: fraction of the period within which the load
    cells of a sample are stamped around its joint states (the controller's parameter);
    ``effort_tolerance`` [N m]: how far a reported effort may be from the commanded one (plus
    5 % of it): a torque sensor or a current estimate never reads the command exactly."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from cop_balance_msgs_py.qos import COMMAND_QOS, SENSOR_QOS
    from cop_balance_msgs_py.runtime import Interrupts, make_executor, spin
    from cop_balance_tools.bags.bag import typestore

    def stamp(m):
        return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec

    checks: List[Check] = []
    # A Ctrl-C is raised between rclpy calls (Interrupts), where the waits check; from before
    # rclpy.init on, whose own handlers are not installed.
    with Interrupts() as interrupts:
        rclpy.init(args=['cop_balance_check_driver'],
                   signal_handler_options=SignalHandlerOptions.NO)
        ns = normalize_namespace(namespace)
        node = Node('cop_balance_check_driver', namespace=ns)
        executor = None

        def q(topic):        # the graph's name of a contract topic in the driver's namespace
            return qualified(topic, ns)
        try:
            # 1. Graph: publishers of every sensor topic with the contract type and compatible QoS,
            #    a subscriber of the command topic.
            # (A driver's endpoints are discovered one by one: wait for the command subscriber
            #  too, or a driver seen half-way would lack it.)
            deadline = time.monotonic() + 5.0
            while time.monotonic() < deadline and not (
                    all(node.count_publishers(q(t)) for t in SENSOR_TOPICS)
                    and node.count_subscribers(q(TOPIC_COMMANDS))):
                interrupts.check()
                time.sleep(0.05)
            for topic in SENSOR_TOPICS:
                infos = node.get_publishers_info_by_topic(q(topic))
                if not infos:
                    checks.append((f'topic {q(topic)}', False, 'no publisher'))
                    continue
                types = {i.topic_type for i in infos}
                bad_qos = [p for p in (_qos_problem(i.qos_profile, SENSOR_QOS) for i in infos)
                           if p]
                ok = types == {TOPIC_TYPES[topic]} and not bad_qos
                detail = f'{", ".join(sorted(types))}' + (f'; {bad_qos[0]}' if bad_qos else '')
                if types != {TOPIC_TYPES[topic]}:
                    detail += f' (expected {TOPIC_TYPES[topic]})'
                checks.append((f'topic {q(topic)}', ok, detail))
            subs = node.get_subscriptions_info_by_topic(q(TOPIC_COMMANDS))
            sub_types = {i.topic_type for i in subs}
            checks.append((f'topic {q(TOPIC_COMMANDS)}',
                           sub_types == {TOPIC_TYPES[TOPIC_COMMANDS]},
                           ', '.join(sorted(sub_types)) or 'no subscriber'))

            # 2. Listen. The messages are kept as they arrive (serialized, with the fast executor)
            #    and decoded afterwards: a checker that converted 5000 messages a second as they
            #    came fell behind on a busy machine and read its own lag as a slow driver.
            raw_js: List[bytes] = []
            raw_wr: Dict[str, List[bytes]] = {c: [] for c in CORNER_NAMES}
            node.create_subscription(JointState, relative(TOPIC_JOINT_STATES), raw_js.append,
                                     SENSOR_QOS, raw=True)
            for c in CORNER_NAMES:
                node.create_subscription(WrenchStamped, relative(TOPIC_FOOT_FORCES[c]),
                                         raw_wr[c].append, SENSOR_QOS, raw=True)
            cmd_pub = node.create_publisher(Float64MultiArray, relative(TOPIC_COMMANDS),
                                            COMMAND_QOS)
            executor = make_executor()
            executor.add_node(node)

            def spin_for(seconds):
                end = time.monotonic() + seconds
                spin(executor, until=lambda: interrupts.check() or time.monotonic() >= end,
                     timeout_sec=0.01)

            def decoded(raw, msgtype):
                # rosbags' decoder, pure Python: a Ctrl-C in rclpy's deserialize_message comes out
                # as pybind11's TypeError instead of KeyboardInterrupt (docs/running.md).
                ts = typestore()
                return [(stamp(m), m) for m in (ts.deserialize_cdr(b, msgtype) for b in raw)]
            spin_for(settle)
            raw_js.clear()
            for v in raw_wr.values():
                v.clear()
            t0 = time.monotonic()
            spin_for(duration)
            elapsed = time.monotonic() - t0
            js = decoded(raw_js, TOPIC_TYPES[TOPIC_JOINT_STATES])
            wr = {c: decoded(raw_wr[c], TOPIC_TYPES[TOPIC_FOOT_FORCES[c]]) for c in CORNER_NAMES}
            checks += _check_streams(js, wr, elapsed, rate_hz, mass_kg * g, stamp_tolerance)

            # 3. Commands: the effort the joints measure now (or zero, for a supported robot) is
            #    applied - the driver reports it back within the tolerance.
            name = ('zero-effort command applied' if zero_effort and probe_effort is None
                    else 'probe-effort command applied' if probe_effort is not None
                    else 'measured-effort command applied')
            if cmd_pub.get_subscription_count() == 0:
                return checks + [(name, False, 'no subscriber to send it to')]
            if not js:
                return checks
            last = js[-1][1]
            order = [list(last.name).index(j) for j in JOINT_NAMES if j in last.name]
            if len(order) != len(JOINT_NAMES) or len(last.effort) != len(last.name):
                return checks + [(name, False, 'the driver reports no effort in /joint_states: '
                                  'commands cannot be checked')]
            measured = [last.effort[i] for i in order]
            held = [probe_effort] * len(JOINT_NAMES) if probe_effort is not None else \
                [0.0] * len(JOINT_NAMES) if zero_effort else measured

            def applied(command):
                # Sent every 10 ms for 0.3 s, as a controller streams it (a driver's watchdog, like
                # the sim's command_timeout, zeroes the effort when commands stop).
                mark = len(raw_js)
                for _ in range(30):
                    cmd_pub.publish(Float64MultiArray(data=command))
                    spin_for(0.01)
                tail = [m for _, m in decoded(raw_js[mark:][-20:],
                                              TOPIC_TYPES[TOPIC_JOINT_STATES])]
                return [[m.effort[i] for i in order] for m in tail if len(m.effort) == len(m.name)]

            def close(reported, command):
                return all(abs(r - c) <= effort_tolerance + 0.05 * abs(c)
                           for r, c in zip(reported, command))
            efforts = applied(held)
            ok = bool(efforts) and all(close(e, held) for e in efforts)
            # Zero commanded, and zero reported before already (a mock system, a robot
            # without load): a driver that ignored it would report the same.
            vacuous = ok and all(abs(c) <= effort_tolerance for c in held) and \
                close(measured, held)
            checks.append(Check(
                name, ok, f'commanded {_fmt(held)} N m, reported '
                f'{_fmt(efforts[-1]) if efforts else "nothing (stopped streaming)"}' +
                ('; the joints reported zero before the command: taken, not shown to be '
                 'applied (--probe-effort on a mock or a robot on a stand)' if vacuous else ''),
                vacuous))
            if wrong_length:
                efforts = applied([1.0] * (len(JOINT_NAMES) - 1))
                ok = bool(efforts) and all(close(e, held) or close(e, [0.0] * len(held))
                                           for e in efforts)
                checks.append(('wrong-length command not applied', ok,
                               (f'still streaming, reported {_fmt(efforts[-1])}' if ok else
                                f'applied: reported effort {_fmt(efforts[-1])}') if efforts
                               else 'driver stopped streaming'))
                print(f'note: on a ros2_control stack the wrong-length command deactivated the '
                      f'effort controller; re-activate it with: {REACTIVATE}')
                cmd_pub.publish(Float64MultiArray(data=held))
                spin_for(0.05)
        finally:
            if executor is not None:
                executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown()
    return checks


def _fmt(values) -> str:
    return '[' + ', '.join(f'{v:+.3f}' for v in values) + ']'


def _check_streams(js, wr, elapsed, rate_hz, weight, stamp_tolerance) -> List[Check]:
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
        # One gap is a stall of the driver (a busy machine): a warning. Repeated, it is how
        # the driver streams (or its clock leaps): a failure.
        stalled = jumps == 1 and rate_ok and monotonic
        if topic == TOPIC_JOINT_STATES and span > 0:
            # Stamps must advance with the wall clock (a driver stamping a stale or slowed
            # clock is caught here).
            pace = span / elapsed
            detail += f'; stamps advance {pace:.2f} s per s'
            rate_ok = rate_ok and abs(pace - 1.0) <= 0.15
        checks.append(Check(f'stream {topic}', rate_ok and monotonic and jumps <= 1,
                            detail + ('; one stall: a warning unless it repeats' if stalled
                                      else ''), warning=stalled))
    # Samples: the load cells associated with the joint states by the controller's rule
    # (sampling.associate). ros2_control stamps each broadcaster microseconds apart, and each
    # skips a message now and then (the controller drops those samples and counts them).
    from cop_balance_tools.reports.analysis import group_by_stamp
    anchors = np.array(streams[TOPIC_JOINT_STATES], dtype=np.int64)
    lo = max(min(st) for st in streams.values() if st) if all(streams.values()) else 0
    hi = min(max(st) for st in streams.values() if st) if all(streams.values()) else 0
    inner = (anchors > lo + 5 * period) & (anchors < hi - 5 * period)
    idx, picks = group_by_stamp(anchors[inner], [streams[TOPIC_FOOT_FORCES[c]]
                                                 for c in CORNER_NAMES], stamp_tolerance)
    n_inner = int(np.sum(inner))
    complete = len(idx) / n_inner if n_inner else 0.0
    # Each stream's offset from the joint states (median, and the largest |offset|) [us].
    offsets, spread = [], 0.0
    for c, p in zip(CORNER_NAMES, picks):
        d = (np.asarray(streams[TOPIC_FOOT_FORCES[c]], dtype=np.int64)[p]
             - anchors[inner][idx]) * 1e-3
        if len(d):
            offsets.append(f'{c} {np.median(d):+.0f}')
            spread = max(spread, float(np.abs(d).max()))
        else:
            offsets.append(f'{c} -')
    checks.append((f'samples: each load cell to the nearest joint-state stamp within '
                   f'{stamp_tolerance:g} of a period', complete >= 0.9,
                   f'{len(idx)} of {n_inner} samples complete ({complete * 100:.1f} %, need 90 '
                   f'%); load-cell offsets from the joint states (median) '
                   f'{", ".join(offsets)} us, largest {spread:.0f} us'))
    # Units: the total vertical force carries the robot's weight while standing.
    totals = [sum(wr[c][p[i]][1].wrench.force.z for c, p in zip(CORNER_NAMES, picks))
              for i in range(len(idx))]
    mean = float(np.mean(totals)) if totals else math.nan
    ok = bool(totals) and abs(mean - weight) <= 0.2 * weight
    hint = ''
    if totals and abs(mean * 1000 - weight) <= 0.2 * weight:
        hint = ' (looks like kN: the contract is N)'
    frames = {m.header.frame_id for c in CORNER_NAMES for _, m in wr[c][:1]}
    checks.append(('total vertical force', ok,
                   f'{mean:.4g} N, robot weight {weight:.2f} N{hint}'))
    checks.append(('wrench frame_id set', all(frames), ', '.join(sorted(frames)) or 'none'))
    return [Check(*c) for c in checks]


def print_table(checks: List[Check]) -> None:
    checks = [Check(*c) for c in checks]
    width = max(len(c.name) for c in checks)
    for c in checks:
        label = 'FAIL' if not c.ok else 'WARN' if c.warning else 'PASS'
        print(f'{label}  {c.name:<{width}}  {c.detail}')
    failed = sum(1 for c in checks if not c.ok)
    warned = sum(1 for c in checks if c.ok and c.warning)
    print(f'{len(checks) - failed} passed, {failed} failed'
          + (f' ({warned} passed with a warning)' if warned else ''))
