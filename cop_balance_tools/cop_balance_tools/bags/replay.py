"""Bag replay without rosbag2_py: ``cop-balance play`` and ``cop-balance replay-check``.

``play`` publishes a rosbag2 bag (MCAP or sqlite3) with its recorded timing scaled by ``rate``
and its recorded QoS, raw CDR as recorded, optionally with /clock from the bag's log time, and
waits at the end until every reliable subscriber has acknowledged every message.

``replay-check`` drives a fresh controller node (its own process, as in a real run) with the
recorded sensor samples in lockstep - one sample, then wait for its command - and compares the
commands with the recorded ones.
"""

import importlib
import math
import subprocess
import sys
import time
from typing import Dict, List, Optional, Sequence

from cop_balance_msgs_py import TOPIC_CLOCK
from cop_balance_msgs_py.cdr import header_stamp_ns
from cop_balance_msgs_py.qos import CLOCK_QOS

from cop_balance_tools.bags.bag import BagError, offered_qos, read_messages


def message_class(msgtype: str):
    """'pkg/msg/Name' -> the rclpy message class, or BagError if it is not installed."""
    try:
        pkg, kind, name = msgtype.split('/')
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        raise BagError(f'unknown message type {msgtype}: no Python message package for it')


def qos_profile(recorded):
    """rclpy QoSProfile from the bag's offered QoS (reliable when none recorded).

    Reliability and durability are the recorded ones; the history is KEEP_ALL so that a reliable
    subscriber slower than the replay slows the replay down instead of losing messages.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    if not recorded:
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    q = recorded[0]
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL,
        reliability=ReliabilityPolicy(q.reliability.value) if q.reliability.value in (1, 2)
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy(q.durability.value) if q.durability.value in (1, 2)
        else DurabilityPolicy.VOLATILE)


def _publish_blocking(pub, data, stats, patience: float = 30.0) -> None:
    """publish(); when a reliable KEEP_ALL writer's history is full because a reader lags,
    Fast DDS gives up after its max_blocking_time ("cannot publish data"): try again, so a
    slow reader slows the replay instead of losing the message (counted in ``stats``)."""
    deadline = None
    while True:
        try:
            pub.publish(data)
            return
        except Exception as exc:  # rclpy raises RCLError
            if 'cannot publish' not in str(exc):
                raise
            stats['publish_retries'] = stats.get('publish_retries', 0) + 1
            deadline = deadline or time.monotonic() + patience
            if time.monotonic() > deadline:
                raise RuntimeError(f'{pub.topic}: a reader took nothing for {patience} s') \
                    from None
            time.sleep(0.001)


def wait_for_graph_subscribers(node, pubs, timeout: float = 2.0, settle: float = 0.3,
                               poll: float = 0.01) -> List[str]:
    """Wait until every publisher has matched the subscriptions the ROS graph shows for its
    topic, so that a subscriber that was up before the replay gets the first message too.

    A new participant learns the graph and matches the existing readers in the same discovery
    exchange, which takes a moment after start-up (measured: the first ~70 ms of a 1 kHz
    replay were lost to subscribers up 3 s before). So the wait ends when every publisher has
    matched what the graph shows and neither the graph (node names, subscriber counts) nor the
    publishers' matched counts have changed for ``settle`` s; after ``timeout`` s it ends
    anyway. The matched counts are the writers' side; the reader matches the writer in its own
    step of the exchange and drops what a writer it has not matched sends, so the replay starts
    ``settle`` s after the last match as well (counted from the graph's change alone, a match
    late in that window left the reader side a few milliseconds at most; a fresh-clone suite
    once delivered 10000 of 10001 joint states, cause not established). Returns the topics
    whose graph subscribers were not all matched then (the caller warns)."""
    start = time.monotonic()
    last, changed = None, start
    while True:
        now = time.monotonic()
        graph = (tuple(sorted(node.get_node_names_and_namespaces())),
                 tuple(node.count_subscribers(t) for t in pubs),
                 tuple(p.get_subscription_count() for p in pubs.values()))
        if graph != last:
            last, changed = graph, now
        short = [t for (t, p), n in zip(pubs.items(), graph[1]) if p.get_subscription_count() < n]
        if not short and now - changed >= settle:
            return []
        if now - start >= timeout:
            return short
        time.sleep(poll)


def play(bag, rate: float = 1.0, topics: Optional[Sequence[str]] = None, loop: bool = False,
         start: float = 0.0, clock: bool = False, wait_subscribers: int = 0,
         quiet: bool = False, namespace: Optional[str] = None,
         ack_timeout: float = 60.0) -> Dict:
    """Publish the bag; returns counts and the timing error statistics [s]; at the end, waits
    up to ``ack_timeout`` s until every reliable reader has acknowledged everything (a writer's
    unacknowledged messages die with it: a reader taking 2000 messages a second lacked the
    last 3749 of 10001 joint states after a wait of 10 s) and lists in ``unacknowledged`` the
    topics whose readers had not. ``namespace``:
    publish the robot's topics in this namespace instead of the one they were recorded in
    (topics outside the bag's namespace keep their names); ``topics`` are bag names."""
    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    from cop_balance_msgs_py.runtime import Interrupts

    if not rate > 0 or not math.isfinite(rate):
        raise ValueError('--rate must be a positive number')
    messages = list(read_messages(bag, topics))
    if not messages:
        raise BagError(f'{bag}: no messages' + (f' on {list(topics)}' if topics else ''))
    qos = offered_qos(bag)
    if namespace is not None:
        from cop_balance_msgs_py import normalize_namespace
        from cop_balance_tools.reports.analysis import bag_namespace
        old = bag_namespace(bag).rstrip('/') + '/'
        new = normalize_namespace(namespace).rstrip('/') + '/'

        def moved(topic):
            return new + topic[len(old):] if topic.startswith(old) else topic
        messages = [(moved(t), *rest) for t, *rest in messages]
        qos = {moved(t): q for t, q in qos.items()}
    types = {}
    for topic, msgtype, _, _ in messages:
        types.setdefault(topic, msgtype)
    classes = {topic: message_class(msgtype) for topic, msgtype in types.items()}
    if clock:
        messages = [m for m in messages if m[0] != TOPIC_CLOCK]
        classes.pop(TOPIC_CLOCK, None)
    rclpy.init(args=['cop_balance_play'], signal_handler_options=SignalHandlerOptions.NO)
    node = Node('cop_balance_player')
    stats = {'published': {}, 'lateness': [], 'unacknowledged': []}
    try:
        # A Ctrl-C is raised between rclpy calls, where the loop checks for it.
        with Interrupts() as interrupts:
            pubs = {t: node.create_publisher(cls, t, qos_profile(qos.get(t, [])))
                    for t, cls in classes.items()}
            clock_pub = node.create_publisher(Clock, TOPIC_CLOCK, CLOCK_QOS) if clock else None
            everyone = dict(pubs, **({TOPIC_CLOCK: clock_pub} if clock_pub else {}))
            for topic in wait_for_graph_subscribers(node, everyone):
                node.get_logger().warning(
                    f'{topic}: not every subscription the ROS graph shows was matched within 2 s; '
                    'it may miss the first messages')
            if wait_subscribers:
                deadline = time.monotonic() + 30.0
                while not all(p.get_subscription_count() >= wait_subscribers
                              for p in pubs.values()):
                    if time.monotonic() > deadline:
                        raise TimeoutError(f'fewer than {wait_subscribers} subscribers matched '
                                           'within 30 s')
                    interrupts.check()
                    time.sleep(0.01)
            t_first = messages[0][2] + int(start * 1e9)
            messages = [m for m in messages if m[2] >= t_first]
            clock_msg = Clock()
            while True:
                wall0 = time.perf_counter()
                last_clock = None
                for topic, _, t, data in messages:
                    target = wall0 + (t - t_first) * 1e-9 / rate
                    while target - time.perf_counter() > 0.002:
                        interrupts.check()
                        time.sleep(min(0.05, target - time.perf_counter() - 0.001))
                    interrupts.check()
                    while time.perf_counter() < target:
                        pass
                    stats['lateness'].append(time.perf_counter() - target)
                    if clock_pub is not None and t != last_clock:
                        clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(t, 1_000_000_000)
                        clock_pub.publish(clock_msg)
                        last_clock = t
                    _publish_blocking(pubs[topic], data, stats)
                    stats['published'][topic] = stats['published'].get(topic, 0) + 1
                if not loop:
                    break
            pending = list(pubs)
            deadline = time.monotonic() + ack_timeout

            def acked(topic):
                left = max(deadline - time.monotonic(), 0)
                return pubs[topic].wait_for_all_acked(
                    rclpy.duration.Duration(seconds=min(0.5, left)))
            while pending:
                interrupts.check()
                pending = [t for t in pending if not acked(t)]
                if time.monotonic() >= deadline:
                    break
            stats['unacknowledged'] = pending
    except KeyboardInterrupt:
        if not quiet:
            print('interrupted', file=sys.stderr)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    lat = sorted(stats['lateness'])
    stats['lateness_p50_s'] = lat[len(lat) // 2] if lat else 0.0
    stats['lateness_p99_s'] = lat[min(len(lat) - 1, int(0.99 * len(lat)))] if lat else 0.0
    stats['messages'] = len(lat)
    del stats['lateness']
    return stats


def replay_check(bag, params_files: Sequence[str] = (), tolerance: float = 1e-9,
                 timeout: float = 10.0, robot_file=None, progress: bool = False) -> Dict:
    """Feed the bag's sensor samples to a fresh controller node in lockstep; compare commands.
    The controller gets the bag's robot description (or ``robot_file``); a bag recorded in a
    namespace is fed to it in the root namespace."""
    import rclpy
    from geometry_msgs.msg import PointStamped, WrenchStamped
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from cop_balance_controller.plants import plant_of_state
    from cop_balance_msgs_py import (STATE_JOINT_DESIRED, TOPIC_COMMANDS,
                                     TOPIC_CONTROLLER_STATE, TOPIC_COP_DESIRED,
                                     TOPIC_JOINT_STATES)
    from cop_balance_msgs_py.qos import COMMAND_QOS, SENSOR_QOS, STATUS_QOS
    from cop_balance_msgs_py import qualified
    from cop_balance_tools.reports.analysis import bag_namespace, bag_robot, group_by_stamp
    from cop_balance_tools.runs.launcher import description_params, ros_environment
    from cop_balance_tools.runs.resolve import resolve
    import shutil
    import tempfile

    # The bag's messages through the contract's decoders (runtime.decode_raw): pure Python, so
    # a Ctrl-C while reading is a KeyboardInterrupt (inside rclpy's deserialize_message it
    # comes out as pybind11's TypeError).
    from cop_balance_msgs_py.cdr import decode_float64_array, JointStateDecoder
    from cop_balance_msgs_py.runtime import decode_raw, Interrupts
    decode_state = JointStateDecoder()

    def state_of(data):     # (names, position, effort) of a JointState
        def fast(buf):
            _, names, position, _, effort = decode_state(buf)
            return names, position, effort
        return decode_raw(data, fast, JointState,
                          lambda m: (tuple(m.name), tuple(m.position), tuple(m.effort)))

    def command_of(data):
        return list(decode_raw(data, decode_float64_array, Float64MultiArray, lambda m: m.data))

    robot = bag_robot(bag, robot_file)
    ns = bag_namespace(bag)
    # The model the bag was recorded with, by the names of the controller's state.
    plant = None
    for topic, _, _, data in read_messages(bag, [qualified(TOPIC_CONTROLLER_STATE, ns)]):
        plant = plant_of_state(list(state_of(data)[0]))
        break
    if plant is None:
        raise BagError(f'{bag}: no {TOPIC_CONTROLLER_STATE} messages (no controller recorded)')
    streams = plant.streams
    sensor_topics = list(streams.sensor_topics)
    wanted = sensor_topics + [TOPIC_COMMANDS, TOPIC_CONTROLLER_STATE]
    raw = {t: [] for t in sensor_topics}       # topic -> [(stamp, bytes)]
    recorded: Dict[int, List[float]] = {}      # sample stamp -> the command that answered it
    used_desired: Dict[int, float] = {}        # sample stamp -> the P_d its step used
    pending = None
    # The recorded command of a sample: the efforts of the controller's state after the
    # model's names (the command it published, with the sample's stamp). A state without them
    # pairs with the command just before it in the bag's (reception) order, which the two
    # topics keep only while the recorder takes them as they were sent.
    n_model = len(streams.state_names)
    in_bag = {qualified(t, ns): t for t in wanted}
    for topic, _, _, data in read_messages(bag, list(in_bag)):
        topic = in_bag[topic]
        if topic in raw:
            raw[topic].append((header_stamp_ns(data), data))
        elif topic == TOPIC_COMMANDS:
            pending = command_of(data)
        else:
            names, position, effort = state_of(data)
            stamp = header_stamp_ns(data)
            if STATE_JOINT_DESIRED in names:
                used_desired[stamp] = position[names.index(STATE_JOINT_DESIRED)]
            if len(names) > n_model:
                recorded[stamp] = list(effort[n_model:])
            elif pending is not None:
                recorded[stamp], pending = pending, None
    joints = raw[TOPIC_JOINT_STATES]
    anchors = [t for t, _ in joints]
    idx, picks = group_by_stamp(anchors, [[t for t, _ in raw[c]] for c in streams.corner_topics])
    samples = {anchors[i]: [joints[i][1]] + [raw[c][int(p[k])][1] for c, p in
                                             zip(streams.corner_topics, picks)]
               for k, i in enumerate(idx)}
    # The samples the recorded controller computed (it has a state for them), in order.
    stamps = sorted(set(samples) & set(used_desired))
    if not stamps or not recorded:
        raise BagError(f'{bag}: no complete sensor samples or no commands to compare')
    n = len(stamps)
    # Complete samples between the first and the last computed one without a state: the
    # recorded controller skipped them (it fell behind: newer samples were waiting) or the bag
    # lacks their state; in the second case the fresh controller cannot reproduce the rest.
    between = [t for t in samples if stamps[0] < t < stamps[-1] and t not in used_desired]
    before = sum(t < stamps[0] for t in samples)
    # States of samples the bag holds no complete sensor messages for, before the first one it
    # does: a recorder that started after the streams (rosbag2 beside a run). The fresh
    # controller then starts later than the recorded one did.
    started_late = sorted(t for t in used_desired if t < stamps[0])

    # The description's parameter file lives as long as the check (removed in the finally).
    scratch = tempfile.mkdtemp(prefix='cop_balance_replay_')
    description = description_params(scratch, robot.text)
    # The files as a run resolves them (the sim's sections do not matter: no sim here).
    setup = resolve(params_files, sim=False)
    files = [setup.defaults, *setup.user_files, description]
    # The bag's model; a sensor timeout far beyond any pause of this feeding loop, so that the
    # fresh controller computes exactly the recorded samples (no safe-mode command between).
    args = ['--ros-args'] + sum([['--params-file', str(f)] for f in files], []) + \
        ['-p', f'plant:={plant.name}', '-p', 'sensor_timeout:=60.0']
    got: List[List[float]] = []
    fresh: Dict[int, List[float]] = {}
    # From here a Ctrl-C is raised only between rclpy calls (in spin_until), so the finally
    # always stops the controller.
    with Interrupts() as interrupts:
        proc = subprocess.Popen([sys.executable, '-m', 'cop_balance_controller.controller_node',
                                 *args], env=ros_environment(), stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        rclpy.init(args=['cop_balance_replay_check'],
                   signal_handler_options=SignalHandlerOptions.NO)
        node = Node('cop_balance_replay_check')
        try:
            pub_sensor = [node.create_publisher(JointState, TOPIC_JOINT_STATES, SENSOR_QOS)] + [
                node.create_publisher(WrenchStamped, t, SENSOR_QOS) for t in streams.corner_topics]
            pub_des = node.create_publisher(PointStamped, TOPIC_COP_DESIRED, STATUS_QOS)
            node.create_subscription(Float64MultiArray, TOPIC_COMMANDS,
                                     lambda m: got.append(list(m.data)), COMMAND_QOS)

            def spin_until(pred, what):
                deadline = time.monotonic() + timeout
                while not pred():
                    interrupts.check()
                    if proc.poll() is not None:
                        raise RuntimeError(f'controller exited: {proc.stdout.read()[-2000:]}')
                    if time.monotonic() > deadline:
                        raise TimeoutError(f'timed out waiting for {what}')
                    rclpy.spin_once(node, timeout_sec=0.01)
            spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pub_sensor + [pub_des])
                       and node.count_publishers(TOPIC_COMMANDS) >= 1, 'the controller')
            desired = PointStamped()
            last = None
            from cop_balance_tools.runs.progress import Progress
            bar = Progress(n, 'samples') if progress else None
            for k, stamp in enumerate(stamps):
                P_d = used_desired[stamp]
                if math.isfinite(P_d) and P_d != last:
                    desired.point.x = P_d
                    pub_des.publish(desired)
                    last = P_d
                    # Acknowledged before the sample goes out: a desired CoP that needed a
                    # retransmission would otherwise reach the controller samples late (seen: 10
                    # samples, 0.6 N m) and the step would not be the recorded one.
                    if not pub_des.wait_for_all_acked(rclpy.duration.Duration(seconds=timeout)):
                        raise TimeoutError('the controller did not acknowledge the desired CoP')
                for pub, data in zip(pub_sensor, samples[stamp]):
                    pub.publish(data)
                spin_until(lambda: len(got) > k, f'the command of sample {k}')
                fresh[stamp] = got[k]
                if bar is not None:
                    bar.update()
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
            proc.terminate()
            proc.wait(timeout=30)
            shutil.rmtree(scratch, ignore_errors=True)
    worst, worst_k = 0.0, 0
    compared = [k for k, stamp in enumerate(stamps) if stamp in recorded]
    for k in compared:
        d = max(abs(a - b) for a, b in zip(fresh[stamps[k]], recorded[stamps[k]]))
        if d > worst:
            worst, worst_k = d, k
    return {'samples': n, 'compared': len(compared), 'max_abs_difference': worst,
            'worst_sample': worst_k, 'worst_stamp_s': stamps[worst_k] * 1e-9,
            'tolerance': tolerance, 'ok': worst <= tolerance, 'without_state': len(between),
            'first_without_state_s': min(between) * 1e-9 if between else None,
            'before_first_state': before, 'first_state_s': stamps[0] * 1e-9,
            'states_without_samples_first': len(started_late),
            'first_recorded_state_s': started_late[0] * 1e-9 if started_late else None}
