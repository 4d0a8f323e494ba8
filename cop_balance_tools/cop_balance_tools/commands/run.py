"""``cop-balance run`` and ``cop-balance report``: the whole graph as OS processes, its bag,
figure and metrics."""

from collections import Counter
import json
import os
import re
from pathlib import Path
import sys
import time

from cop_balance_msgs_py.cdr import header_stamp_ns
from cop_balance_msgs_py.runtime import take
from cop_balance_tools.runs.launcher import (node_args, Process, RECORDERS, ros_environment,
                                             wait_recorder_matched, wait_until)
from cop_balance_tools.runs.output_lock import hold_output


def _round(value, digits):
    return None if value is None else round(value, digits)


def _print_metrics(m) -> None:
    print(f"CoP of the load cells (eq. 18, {m['cop_smoothing_s'] * 1e3:g} ms mean): "
          f"samples {m['samples']}, duration {m['duration_s']:.3f} s, "
          f"{m['desired_changes']} changes of P_d")
    for g in m['segments']:
        tail = g['tail_mean_abs_error_mm']
        after = g['max_abs_error_after_1s_mm']
        print(f"  t={g['start']:6.3f}..{g['end']:6.3f} s  P_d={g['P_d'] * 1e3:+7.2f} mm  "
              f"settle {g['settling_time_s']:.3f} s  "
              f"tail mean |e| {_round(tail, 4)} mm  "
              f"max |e| after 1 s {_round(after, 3)} mm  "
              f"phi {_round(g['phi_tail_mean'], 5)} rad")
    print(f"max settling time {m['max_settling_time_s']:.3f} s (target <= 1.0), "
          f"max tail mean error {m['max_tail_mean_abs_error_mm']:.4f} mm (target <= 0.5)")
    for key, what in (('true', 'true CoP (sim)'), ('controller_view', "controller's estimate")):
        if key in m:
            v = m[key]
            implied = v.get('bias_implied_offset_mm')
            print(f"{what}: max settling time {v['max_settling_time_s']:.3f} s, max tail mean "
                  f"error {v['max_tail_mean_abs_error_mm']:.4f} mm, max |e| after settling "
                  f"{v['max_abs_error_after_settling_mm']:.3f} mm" +
                  ('' if implied is None else
                   f"; the cells' bias and scale imply {implied:.3f} mm"))
    if m['phi_asymmetry'] is not None:
        print(f"phi plateaus left {m['phi_left_plateau']:+.5f} / right "
              f"{m['phi_right_plateau']:+.5f} rad, asymmetry {m['phi_asymmetry'] * 100:.2f} %")
    if 'theta_final' in m:       # the upright model's balance (its plant's extra metrics)
        print(f"upright model: theta over the last 0.5 s {m['theta_final']:+.5f} rad, "
              f"(F_H - F_T) / (F_H + F_T) {m['heel_toe_imbalance_final'] * 100:+.4f} %, "
              f"F_H + F_T {m['total_force_final_N']:.3f} N; min end load "
              f"{m['min_foot_load_N']:.2f} N; fell: {m['fell']}")
    elif m['total_force_at_rest_N'] is not None:
        print(f"total vertical force at rest {m['total_force_at_rest_N']:.3f} N "
              f"({m['total_force_error_at_rest_pct']:.3f} % from the weight "
              f"{m['robot_weight_N']:.2f} N); min foot load "
              f"{m['min_foot_load_N']:.2f} N; fell: {m['fell']}")
    rt = m.get('realtime')
    if rt:
        print(f"real time: {rt['deadline_misses']:.0f} deadline misses in "
              f"{rt['commanded_steps']:.0f} commanded steps ({rt['miss_rate'] * 100:.2f} %); "
              f"command latency p50 {rt['latency_p50_ms']:.3f} / p99 {rt['latency_p99_ms']:.3f}"
              f" / max {rt['latency_max_ms']:.3f} ms")
        if rt.get('stalls'):
            print(f"real time: the loop stood still {rt['stalls']:.0f} times for longer than "
                  f"command_timeout (longest {rt['longest_stall_s']:.3f} s)")
    cs = m.get('controller_samples')
    if cs and (cs.get('dropped_incomplete') or cs.get('skipped_stale_samples')
               or cs.get('unmatched_cell_messages')):
        print(f"controller: {cs['samples']} samples computed, {cs['dropped_incomplete']} "
              f"incomplete dropped, {cs['skipped_stale_samples']} stale skipped, "
              f"{cs.get('unmatched_cell_messages', 0)} cell messages without joint states")
    if m.get('min_edge') is not None:
        print(f"min edge force {m['min_edge_force_N']:.2f} N ({m['min_edge']}, "
              f"t = {m['min_edge_time_s']:.3f} s); edge lifted: {m['edge_lifted']}")


def sim_cell_errors(setup):
    """(bias, scale error) of the sim's load cells in this run (resolve.RunSetup)."""
    from cop_balance_msgs_py import NODE_SIM
    v = setup.values(NODE_SIM)
    return v['load_cell_bias'], v['load_cell_scale_error']


def node_files(setup, out: Path) -> list:
    """The parameter files ``run`` hands every node, in order: config/cop_balance.yaml, the
    run's own parameters (``run --robot``'s: OUT/robot_params.yaml, written here, the file
    replay-check of the bag takes as --params-file), the user's files. The launch file hands
    its nodes the same (resolve.RunSetup.node_sources; tests/e2e/test_ros2_tools.py)."""
    files = [setup.defaults, *setup.user_files]
    if setup.own:
        import yaml
        robot_params = Path(out) / 'robot_params.yaml'
        robot_params.write_text(yaml.safe_dump(setup.own_document()))
        files.insert(1, robot_params)
    return files


#: nice value of the nodes off the lockstep loop (recorder, trajectory) in `run`.
BACKGROUND_NICE = 10


def run_scenario(out: Path, bag: Path, duration: float, setup, gui: bool = False,
                 timeout_factor: float = 30.0, quiet: bool = False, record: bool = True,
                 background_nice: int = BACKGROUND_NICE, sim: bool = True,
                 namespace: str = '/', markers: bool = True, recorder: str = 'project',
                 secure=None):
    """Start recorder, controller, trajectory and the sim (which waits for their
    subscriptions; the controller waits for the robot description the sim publishes); run to
    ``duration`` s of sim time; stop them all; returns the bag path and timing figures.

    ``setup``: the run's parameters and robot (resolve.resolve: the parameter files, and with
    ``run --robot`` the robot's URDF with gains and schedule designed for it where the files set
    none). ``namespace``: all four nodes and their topics (and /clock) in it. ``recorder``:
    the project's recorder node or ``rosbag2`` (launcher.RECORDERS: ``ros2 bag record``,
    behind the same start gate). ``secure``: (keystore, protection) for a secured run
    (runs/security.py: every node and this monitor in its enclave), or None.

    Without ``sim`` (a hardware driver is running already): recorder and controller first;
    once both have matched the driver's sensor streams and the controller commands (its first
    state), the trajectory, whose schedule starts with it; ``duration`` s of wall time later
    all three are stopped (the driver keeps running).

    Recorder and trajectory run at nice ``background_nice``: the lockstep loop is sim ->
    controller -> sim, and on 2 cores their wake-ups otherwise preempt it (1.28 -> 1.44 x
    real time at nice 10, bench/bench.py). OUT is held for the run (runs/output_lock.py): a
    second run into it is refused."""
    with hold_output(out):          # one run at a time in OUT (its logs, files, bag)
        return _run_scenario(out, bag, duration, setup, gui, timeout_factor, quiet, record,
                             background_nice, sim, namespace, markers, RECORDERS[recorder],
                             secure)


def _run_scenario(out, bag, duration, setup, gui, timeout_factor, quiet, record,
                  background_nice, sim, namespace, markers, recorder, secure):
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from cop_balance_msgs_py import (PLANT_DOUBLE_SUPPORT, NODE_CONTROLLER, NODE_MARKERS,
                                     NODE_RECORDER, NODE_SIM, NODE_TRAJECTORY, plant_streams,
                                     normalize_namespace, qualified, TOPIC_CLOCK,
                                     TOPIC_COMMANDS, TOPIC_CONTROLLER_STATE, TOPIC_COP_DESIRED)
    from cop_balance_msgs_py.qos import STATUS_QOS
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import QoSProfile

    if bag.exists():
        raise FileExistsError(f'bag {bag} exists already; choose another --bag or remove it')
    files = node_files(setup, out)
    if setup.own and not quiet:
        print(f'the run\'s own parameters (designed for its robot): {files[1]}')
    over = {NODE_SIM: [], NODE_CONTROLLER: [], NODE_TRAJECTORY: [], NODE_RECORDER: [],
            NODE_MARKERS: []}
    plant = setup.plant
    # The controller gets the description the sim loads as a parameter (as launch files hand
    # it to ros2_control), so it is subscribed before the sim starts; without --robot and
    # without a sim it reads the driver's robot_description topic.
    if sim or setup.robot_file:
        from cop_balance_tools.runs.launcher import description_params
        description = description_params(log_dir_of(out), setup.robot.text)
        over[NODE_CONTROLLER].append(f'__params:={description}')
        over[NODE_MARKERS].append(f'__params:={description}')
    streams = plant_streams(plant)
    ns = normalize_namespace(namespace)
    log_dir = log_dir_of(out)
    enclave_of = None
    if secure is not None:
        from cop_balance_tools.runs.security import enclave, prepare, TOOLS
        keystore, protection = secure
        # This process too (its monitor node), before rclpy reads the environment.
        os.environ.update(prepare(keystore, ns, protection))
        enclave_of = enclave
        if not quiet:
            print(f'secured: keystore {keystore}, {protection} governance, one enclave per '
                  'node')
    env = ros_environment()

    def args_of(name, extra=()):
        enclave_args = ['--enclave', enclave_of(name)] if enclave_of else []
        return node_args(name, files, over[name] + list(extra), namespace=ns,
                         directory=log_dir) + enclave_args

    def q(topic):
        return qualified(topic, ns)
    procs = []
    rclpy.init(args=['cop_balance_run', '--ros-args', '-r', '__node:=cop_balance_run_monitor',
                     *(['--enclave', enclave_of(TOOLS)] if enclave_of else [])])
    node = Node('cop_balance_run_monitor')
    # The monitor only needs the newest controller state: it takes it every 20 ms from a
    # depth-1 reader (no executor) instead of waking up for each of the 1000 a second; on 2
    # cores those wake-ups cost the lockstep loop about 4 % of its rate.
    state_sub = node.create_subscription(
        JointState, q(TOPIC_CONTROLLER_STATE), lambda _: None,
        QoSProfile(depth=1, reliability=STATUS_QOS.reliability), raw=True)
    final = {'state': -1, 'first': None, 'last': None}
    status = None if quiet else Status(node, q)

    def spin():
        time.sleep(0.02)
        if not rclpy.ok():   # SIGTERM: rclpy's handler shut the context down
            raise ExternalShutdownException()
        take_state()

    def take_state():
        """The controller's newest state, if one came since the last call."""
        taken = take(state_sub)
        if taken is None:
            return
        data, info = taken
        # Raw CDR of sensor_msgs/JointState: 4-byte encapsulation, then header.stamp
        # (int32 sec, uint32 nanosec).
        seen = (header_stamp_ns(data), info['received_timestamp'])
        if final['first'] is None:
            final['first'] = seen
        final['last'] = seen
        final['state'] = seen[0]
        if status is not None:
            status.update(data, seen)

    t_wall = time.monotonic()
    try:
        # The markers go into the bag (no bag, no markers); they draw the double support model.
        markers = markers and record and plant == PLANT_DOUBLE_SUPPORT
        rec_ns = recorder.namespace(ns)
        if record:
            procs.append(recorder.process(
                bag, args_of, log_dir, env, background_nice, q,
                bool(setup.params(NODE_RECORDER).get('use_sim_time', False))))

        def start_markers():
            procs.append(Process(NODE_MARKERS, args_of(NODE_MARKERS), log_dir, env,
                                 nice=background_nice))
        if markers and sim:
            start_markers()
        readers = 2 if record else 1
        # /clock readers: the time sources of controller and trajectory, and the recorder's
        # subscription (its log times come from the /clock it records).
        clock_readers = 2 + record
        # Another run's nodes in this domain and namespace: checked before this run's
        # controller starts (it would answer the other sim's samples). Once the graph shows
        # the recorder started after this monitor, it shows the nodes that were up before it
        # too (discovery of a running node: 10-65 ms here).
        commanding = [NODE_CONTROLLER, NODE_TRAJECTORY] + ([NODE_SIM] if sim else [])
        if record:
            wait_until(lambda: (NODE_RECORDER, rec_ns) in node.get_node_names_and_namespaces(),
                       60.0, procs, 'the recorder', spin)
        refuse_another_system(node, ns, {name: 0 for name in commanding})
        # Against a driver (it streams already) the controller's start gate waits for the
        # driver's and the recorder's readers of its outputs: the bag holds the first command.
        gate = [] if sim or not record else [
            'min_command_subscribers:=2', 'min_state_subscribers:=1']
        procs.append(Process(NODE_CONTROLLER, args_of(NODE_CONTROLLER, gate), log_dir, env))
        if not sim:
            if record:
                # A driver that is a lockstep sim (on another host) starts once all its
                # readers are there, the markers node among them: the recorder has matched
                # the driver's and the controller's writers before, so the bag holds the first
                # sample (scripts/two_hosts.sh; 5495 of 6001 samples when the recorder's
                # readers matched 0.5 s after the sim's writers had matched them).
                wait_recorder_matched(node, q, procs, spin, namespace=ns, recorder=recorder)
            if markers:
                start_markers()
            stats = _run_against_driver(node, procs, streams, readers, duration, args_of,
                                        log_dir, env, background_nice, spin, take_state,
                                        final, quiet, q, timeout_factor)
        else:
            procs.append(Process(NODE_TRAJECTORY, args_of(NODE_TRAJECTORY), log_dir, env,
                                 nice=background_nice))

            nodes = [(n, ns) for n in [NODE_CONTROLLER, NODE_TRAJECTORY] +
                     [NODE_MARKERS] * markers] + [(NODE_RECORDER, rec_ns)] * record
            # What the sim's start waits for: (topic, readers or writers, count, needed).
            needs = [(q(t), 'readers', node.count_subscribers, readers + markers)
                     for t in streams.sensor_topics] + [
                (q(TOPIC_COMMANDS), 'writers', node.count_publishers, 1),
                (q(TOPIC_COP_DESIRED), 'writers', node.count_publishers, 1),
                (q(TOPIC_COP_DESIRED), 'readers', node.count_subscribers, readers),
                (q(TOPIC_CLOCK), 'readers', node.count_subscribers, clock_readers)]

            def unmet():
                # The late check: nodes of another run that came up after the first check.
                refuse_another_system(node, ns, {NODE_CONTROLLER: 1, NODE_TRAJECTORY: 1,
                                                 NODE_SIM: 0})
                return not_shown(node, nodes, needs, log_dir)
            names = [n for n, _ in nodes]
            wait_until(lambda: not unmet(), 60.0, procs,
                       ', '.join(names[:-1]) + ' and ' + names[-1], spin,
                       explain=lambda: '; '.join(unmet()))
            if record:
                wait_recorder_matched(node, q, procs, spin, namespace=ns, recorder=recorder)
            # The sim's readers: controller, recorder, markers node.
            sim_over = [f'max_sim_time:={duration}', f'min_subscribers:={readers + markers}',
                        f'min_clock_subscribers:={clock_readers}',
                        f'min_truth_subscribers:={int(record)}']
            if gui:
                sim_over.append('gui:=true')
            procs.append(Process(NODE_SIM, args_of(NODE_SIM, sim_over), log_dir, env))
            end_ns = int(round(duration * 1e9))
            wait_until(lambda: final['state'] >= end_ns, 60.0 + timeout_factor * duration, procs,
                       f'the scenario to reach {duration} s of sim time', spin)
            if status is not None and status.tty:
                print()                  # end the rewritten status line
            # Rate from the first to the last state the monitor took: sim time over the DDS
            # reception times (wall clock) of the two.
            (t0, r0), (t1, r1) = final['first'], final['last']
            factor = (t1 - t0) / (r1 - r0) if r1 > r0 and t1 > t0 else None
            stats = {'sim_time_s': duration,
                     'loop_wall_time_s': duration / factor if factor else None,
                     'real_time_factor': factor, 'timed_sim_span_s': (t1 - t0) * 1e-9,
                     'total_wall_time_s': time.monotonic() - t_wall}
            if not quiet:
                timing = (f"simulated in {stats['loop_wall_time_s']:.2f} s of loop wall time "
                          f"({factor:.2f} x real time; " if factor else
                          '(too short to time the loop; ')
                print(f"scenario of {duration} s {timing}"
                      f"{stats['total_wall_time_s']:.1f} s with start-up)")
    finally:
        codes = {}
        # The producers stop one after the other (each waits, bounded, until its readers have
        # acknowledged all it sent), then the recorder. Not together: a node whose Fast DDS
        # participant is deleted while another node's endpoints are being removed can livelock
        # in the deletion (Fast DDS 2.14.5's set_listener spins on the lock the discovery
        # callback needs, eProsima/Fast-DDS#6513): of 78 runs stopped together, one controller
        # hung until killed (gdb: rmw_destroy_node -> set_listener against onWriterDiscovery).
        # The controller first: it closes the loop, so a lockstep sim stands still from then
        # on instead of stepping on past the duration while the others stop (0.1-0.4 s each).
        for p in sorted((p for p in procs if p.name != NODE_RECORDER),
                        key=lambda p: p.name != NODE_CONTROLLER):
            codes[p.name] = p.stop()
        # The recorder goes last so it takes everything the others sent.
        for p in [p for p in procs if p.name == NODE_RECORDER]:
            codes[p.name] = p.stop(timeout=60.0)
        node.destroy_node()
        rclpy.try_shutdown()
    bad = {k: v for k, v in codes.items() if v not in (0, -2)}
    _check_stopped(procs, bad, record, bag)
    if record and recorder.reports_status:
        stats['recorder_lost'] = recorder_lost(log_dir / f'{NODE_RECORDER}.log')
        if stats['recorder_lost']:
            print(f"warning: the middleware dropped {stats['recorder_lost']} messages before "
                  f'the recorder took them (it fell more than the history depth behind; its '
                  f'log names the topics: {log_dir / (NODE_RECORDER + ".log")}); on a shared '
                  'machine --background-nice 0 gives it the loop\'s priority', file=sys.stderr)
    return bag, stats


def not_shown(node, nodes, needs, log_dir: Path) -> list:
    """What the ROS graph does not show yet of what a run waits for, each with where to look:
    the ``nodes`` ((name, namespace) pairs) missing, with their logs in ``log_dir``, and each
    of ``needs`` - (topic, 'readers' or 'writers', its count function, the count needed) -
    short of its count. Empty: all there."""
    shown = set(node.get_node_names_and_namespaces())
    missing = [f'{n} not in the graph (its log: {Path(log_dir) / (n + ".log")})'
               for n, n_ns in nodes if (n, n_ns) not in shown]
    return missing + [f'{topic}: {count(topic)} of {need} {kind}'
                      for topic, kind, count, need in needs if count(topic) < need]


def refuse_another_system(node, namespace: str, started: dict) -> None:
    """Raise RuntimeError when the graph shows, in ``namespace``, more nodes of a name in
    ``started`` (name -> how many of them this run has started so far) than this run started:
    another run (or a node started by hand) whose streams would mix with this run's - two
    controllers answering one sim's samples, two sims feeding one controller. A second
    recorder or markers node only reads, and is not refused."""
    seen = Counter(n for n, ns in node.get_node_names_and_namespaces() if ns == namespace)
    extra = {name: seen[name] - n for name, n in started.items() if seen[name] > n}
    if extra:
        others = ', '.join(f'{n} {name}' for name, n in extra.items())
        raise RuntimeError(
            f'another cop_balance system is up in ROS_DOMAIN_ID '
            f"{os.environ.get('ROS_DOMAIN_ID', '0')}, namespace {namespace}: the graph shows "
            f'{others} this run did not start, and their streams would mix with this run\'s. '
            'Stop it, or run this one with --namespace NS or another ROS_DOMAIN_ID')


def recorder_lost(log: Path) -> int:
    """The messages the recorder's closing line in its ``log`` says the middleware reported
    lost (0 without that line)."""
    found = re.findall(r'(\d+) reported lost by the middleware', log.read_text(errors='replace'))
    return int(found[-1]) if found else 0


def _hung_after_closing(p, bag) -> bool:
    """A recorder that was killed (-9) after it had closed ``bag`` (its log says so, and
    metadata.yaml is there): the bag is complete, only the node's teardown hung."""
    from cop_balance_msgs_py import NODE_RECORDER
    return (p.name == NODE_RECORDER and p.popen.returncode == -9
            and (Path(bag) / 'metadata.yaml').exists() and f'closed {bag}:' in p.tail(200))


class Status:
    """The live status line of a run, at most twice a second: sim time, real-time factor,
    the present CoP error (the controller's P_d less the CoP it measured) and the worst
    /diagnostics level. On a terminal it rewrites one line; into a file or a pipe it prints
    lines."""

    PERIOD = 0.5   # [s]
    LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}

    def __init__(self, node, q) -> None:
        import sys
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped
        from rclpy.qos import QoSProfile
        from cop_balance_msgs_py import TOPIC_COP_MEASURED, TOPIC_DIAGNOSTICS
        from cop_balance_msgs_py.qos import STATUS_QOS
        depth1 = QoSProfile(depth=1, reliability=STATUS_QOS.reliability)
        self._cop = node.create_subscription(PointStamped, q(TOPIC_COP_MEASURED),
                                             lambda _: None, depth1, raw=True)
        self._diag = node.create_subscription(DiagnosticArray, q(TOPIC_DIAGNOSTICS),
                                              lambda _: None, depth1, raw=True)
        self._types = (PointStamped, DiagnosticArray)
        self.tty = sys.stdout.isatty()
        self._next = 0.0
        self._last = None
        self._level = 0
        self._P_cop = None

    def _take(self, sub, msgtype, decode, from_msg):
        """The newest message read by ``decode`` from its bytes (runtime.decode_raw: rclpy only
        for another encoding), or None. Not rclpy's conversion first: a SIGINT landing inside
        it surfaces as pybind11's TypeError instead of the KeyboardInterrupt that stops the
        run cleanly (tests/unit/test_cdr.py)."""
        from cop_balance_msgs_py.cdr import CdrError
        from cop_balance_msgs_py.runtime import decode_raw
        taken = take(sub)
        if taken is None:
            return None
        try:
            return decode_raw(taken[0], decode, msgtype, from_msg)
        except CdrError:
            return None       # unreadable: the status line goes without it

    def update(self, state_cdr: bytes, seen) -> None:
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.PERIOD
        from cop_balance_msgs_py.cdr import (decode_diagnostic_levels, decode_joint_state,
                                             decode_point_x)
        cop = self._take(self._cop, self._types[0], decode_point_x,
                         lambda m: (None, m.point.x))
        if cop is not None:
            self._P_cop = cop[1]
        levels = self._take(self._diag, self._types[1], decode_diagnostic_levels,
                            lambda m: tuple(st.level[0] for st in m.status))
        if levels:
            self._level = max(levels)
        t_ns, recv = seen
        rate = ''
        if self._last is not None and recv > self._last[1]:
            rate = f'{(t_ns - self._last[0]) / (recv - self._last[1]):5.2f} x real time  '
        self._last = seen
        P_d = decode_joint_state(state_cdr)[2][2]
        error = '' if self._P_cop is None else f'CoP error {(P_d - self._P_cop) * 1e3:+7.2f} mm  '
        line = (f't = {t_ns * 1e-9:7.2f} s  {rate}{error}'
                f'diagnostics {self.LEVELS.get(self._level, self._level)}')
        print(('\r' + line) if self.tty else line, end='' if self.tty else '\n', flush=True)


def _check_stopped(procs, bad, record, bag) -> None:
    for p in procs:
        if p.name in bad and _hung_after_closing(p, bag):
            # Its stacks are in its log (Process.stop asked for them before the kill).
            print(f'warning: the recorder closed {bag} (complete) but then did not exit; it '
                  f'was killed, its threads\' stacks are in {p.log_path}', file=sys.stderr)
            del bad[p.name]
    if bad:
        # A killed node (-9) printed its threads' stacks before (Process.stop): show them.
        logs = '\n'.join(f'--- {p.name}:\n{p.tail(80 if bad[p.name] == -9 else 15)}'
                         for p in procs if p.name in bad)
        raise RuntimeError(f'nodes exited with errors {bad}:\n{logs}')
    if record and not (bag / 'metadata.yaml').exists():
        raise RuntimeError(f'recorder did not close {bag} (no metadata.yaml)')


def log_dir_of(out: Path) -> Path:
    d = Path(out) / 'logs'
    d.mkdir(parents=True, exist_ok=True)
    return d


def _run_against_driver(node, procs, streams, readers, duration, args_of, log_dir, env,
                        background_nice, spin, take_state, final, quiet, q,
                        timeout_factor):
    """run --no-sim, after recorder and controller are started: see run_scenario."""
    from geometry_msgs.msg import PointStamped
    from rclpy.qos import QoSProfile

    from cop_balance_msgs_py import NODE_TRAJECTORY, TOPIC_COMMANDS, TOPIC_COP_DESIRED
    from cop_balance_msgs_py.qos import STATUS_QOS
    wait_until(lambda: all(node.count_publishers(q(t)) >= 1
                           and node.count_subscribers(q(t)) >= readers
                           for t in streams.sensor_topics)
               and node.count_subscribers(q(TOPIC_COMMANDS)) >= 1, 60.0, procs,
               'the driver\'s sensor streams and command subscriber (is the driver running?)',
               spin)
    # The controller's first state: it has matched the streams and commands.
    wait_until(lambda: final['first'] is not None, 30.0, procs,
               'the controller\'s first command (are the five streams complete?)', spin)
    # The schedule starts with the trajectory's first desired CoP: ``duration`` counts from
    # there, not from the controller's first state (recorder match and markers start-up can
    # come between the two: a 10 s run then held only 6.5 s of the schedule).
    desired = node.create_subscription(PointStamped, q(TOPIC_COP_DESIRED), lambda _: None,
                                       QoSProfile(depth=1, reliability=STATUS_QOS.reliability),
                                       raw=True)

    def schedule_started() -> bool:
        return take(desired) is not None
    procs.append(Process(NODE_TRAJECTORY, args_of(NODE_TRAJECTORY), log_dir, env,
                         nice=background_nice))
    wait_until(schedule_started, 60.0, procs, 'the trajectory\'s first desired CoP', spin)
    # ``duration`` in the driver's time (the stamps of the controller's states, which are its
    # joint states'): wall time for a robot, sim time for a sim in lockstep on another host.
    # The newest state once the first desired CoP is seen marks the schedule's start in that
    # time (taken then, not at the last poll: on a loaded machine this process can sleep far
    # longer than its 20 ms poll, and a stale start ended a run before its schedule did); the
    # trajectory's own stamps are another host's clock.
    take_state()
    t_start, t0 = time.monotonic(), final['state']
    end_ns = t0 + int(round(duration * 1e9))
    wait_until(lambda: final['state'] >= end_ns, 60.0 + timeout_factor * duration, procs,
               f'the driver\'s stamps to advance {duration} s (a stalled driver?)', spin)
    wall = time.monotonic() - t_start
    span = (final['last'][0] - t0) * 1e-9
    if not quiet:
        print(f'ran the schedule for {span:.3f} s of driver stamps in {wall:.1f} s of wall time')
    return {'wall_time_s': wall, 'driver_span_s': span}


def cmd_run(args) -> int:
    out = Path(args.out)
    bag = Path(args.bag) if args.bag else out / 'bag'
    from cop_balance_tools.runs.resolve import resolve
    setup = resolve(args.params_file, args.robot, sim=not args.no_sim,
                    log=None if args.quiet else print)
    with hold_output(out):           # through the report, which writes into OUT too
        _, stats = run_scenario(out, bag, args.duration, setup, gui=args.gui,
                                quiet=args.quiet, record=not args.no_record,
                                background_nice=args.background_nice,
                                markers=not args.no_markers, sim=not args.no_sim,
                                namespace=args.namespace, recorder=args.recorder,
                                secure=(args.secure, args.governance) if args.secure
                                else None)
        if args.no_record:
            print(json.dumps(stats))
            return 0
        from cop_balance_tools.reports.analysis import write_report
        metrics = write_report(bag, out, title=args.title, extra={'loop': stats},
                               smoothing=args.smoothing, cell_errors=None if args.no_sim
                               else sim_cell_errors(setup))
    _print_metrics(metrics)
    print(f'bag: {bag}\nfigure: {out / "cop.png"}\nmetrics: {out / "metrics.json"}')
    return 0


def cmd_report(args) -> int:
    from cop_balance_tools.reports.analysis import write_report
    bag = Path(args.bag)
    if not (bag / 'metadata.yaml').exists():
        raise FileNotFoundError(f'{bag} is not a rosbag2 directory (no metadata.yaml)')
    metrics = write_report(bag, Path(args.output or bag.parent / (bag.name + '_report')),
                           robot_file=args.robot, smoothing=args.smoothing)
    _print_metrics(metrics)
    return 0


def add_parser(sub) -> None:
    run = sub.add_parser('run', help='run the scenario through the four nodes and record it')
    run.add_argument('--out', default='out/run', help='output directory (figure, metrics, logs)')
    run.add_argument('--bag', default=None, help='bag directory to create (default OUT/bag)')
    run.add_argument('--duration', type=float, default=10.0,
                     help='sim time to run [s]; with --no-sim, time of the driver\'s stamps')
    run.add_argument('--params-file', action='append', default=[],
                     help='ROS parameter YAML layered over config/cop_balance.yaml (repeatable)')
    run.add_argument('--robot', default=None, metavar='URDF',
                     help='run this robot (its model from its structure); gains and schedule '
                          'designed for it unless a params file sets them')
    run.add_argument('--namespace', default='/',
                     help='run the four nodes and their topics in this namespace (several '
                          'robots on one network)')
    run.add_argument('--gui', action='store_true', help='show the pybullet window')
    run.add_argument('--background-nice', type=int, default=BACKGROUND_NICE,
                     help='nice value of recorder and trajectory, off the lockstep loop '
                     f'(default {BACKGROUND_NICE}; 0 = same priority as sim and controller)')
    run.add_argument('--no-sim', action='store_true',
                     help='no sim: controller, trajectory and recorder against a driver that is '
                          'running already (use --params-file config/hardware.yaml: wall time)')
    run.add_argument('--no-record', action='store_true',
                     help='no recorder (no bag, figure or metrics): for timing comparisons')
    from cop_balance_tools.runs.security import GOVERNANCE
    run.add_argument('--secure', default=None, metavar='KEYSTORE',
                     help='run secured with SROS2: this keystore (created if missing), one '
                          'enclave per node, permissions from the topic contract (docs/'
                          'hardware.md, "Who may command the robot")')
    run.add_argument('--governance', choices=GOVERNANCE, default=GOVERNANCE[0],
                     help='with --secure: authenticate (authentication and access control, '
                          'the default) or encrypt (also encrypted: slower)')
    run.add_argument('--recorder', choices=tuple(RECORDERS), default='project',
                     help='project: the cop_balance recorder node; rosbag2: ros2 bag record '
                          '(where rosbag2 is installed), behind the same start gate')
    run.add_argument('--no-markers', action='store_true',
                     help='no markers node (no /cop_balance/markers in the bag)')
    run.add_argument('--title', default='', help='figure title')
    _smoothing_argument(run)
    run.add_argument('--quiet', action='store_true',
                     help='no live status line (sim time, rate, CoP error, diagnostics)')
    run.set_defaults(func=cmd_run)
    rep = sub.add_parser('report', help='metrics and figure of a recorded bag')
    rep.add_argument('bag')
    rep.add_argument('-o', '--output', default=None, help='output directory')
    rep.add_argument('--robot', default=None, metavar='URDF',
                     help='the robot (default: the bag\'s /robot_description)')
    _smoothing_argument(rep)
    rep.set_defaults(func=cmd_report)


def _smoothing_argument(parser) -> None:
    from cop_balance_tools.reports.analysis import SMOOTHING
    parser.add_argument('--smoothing', type=float, default=SMOOTHING, metavar='S',
                        help='the metrics grade the CoP of the recorded load cells after a '
                             f'trailing moving mean over S seconds (default {SMOOTHING:g}; 0: '
                             'none)')
