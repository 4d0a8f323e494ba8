"""Bring-up without ros2 launch: start the four nodes as OS processes and supervise them.

Each node runs as ``python -m <module> --ros-args ...`` (the same executables ``ros2 run``
starts on a full install). Readiness is checked on the ROS graph, never by sleeping.
"""

import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time
from typing import Dict, List, Optional, Sequence

from cop_balance_msgs_py import (NODE_CONTROLLER, NODE_MARKERS, NODE_RECORDER, NODE_SIM,
                                 NODE_TRAJECTORY)

MODULES = {
    NODE_MARKERS: 'cop_balance_tools.nodes.markers_node',
    NODE_SIM: 'cop_balance_sim.sim_node',
    NODE_CONTROLLER: 'cop_balance_controller.controller_node',
    NODE_TRAJECTORY: 'cop_balance_controller.trajectory_node',
    NODE_RECORDER: 'cop_balance_tools.nodes.recorder_node',
}


def ros_environment(base: Optional[Dict[str, str]] = None) -> Dict[str, str]:
    """The environment for the nodes: the caller's, with local-only discovery unless the user
    chose a range (a lab network never sees a simulated robot), and the project's Fast DDS
    profile unless the user has one (cop_balance_msgs_py.qos.FASTDDS_PROFILE)."""
    from cop_balance_msgs_py.qos import FASTDDS_PROFILE, PROFILE_VARIABLES
    env = dict(os.environ if base is None else base)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if not any(env.get(v) for v in PROFILE_VARIABLES):
        env[PROFILE_VARIABLES[0]] = str(FASTDDS_PROFILE)
    env.setdefault('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    env.setdefault('PYTHONUNBUFFERED', '1')
    return env


def clean_shared_memory() -> Optional[str]:
    """Remove the Fast DDS shared-memory files of processes that are gone with the tool Fast
    DDS ships for it, ``fastdds shm clean`` (it removes only files no living process holds
    locked, so running nodes keep theirs); returns its report in one line, or None where the
    tool is not installed. A node that is killed leaves its segment in /dev/shm (memory, about
    0.5 MB each): 80 of them, 43 MB, after a day of test runs here."""
    path = os.pathsep.join([str(Path(sys.executable).parent), os.environ.get('PATH', '')])
    tool = shutil.which('fastdds', path=path)
    if tool is None:
        return None
    try:
        p = subprocess.run([tool, 'shm', 'clean'], capture_output=True, text=True, timeout=60,
                           stdin=subprocess.DEVNULL)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f'fastdds shm clean failed: {exc}'
    lines = [x.strip() for x in p.stdout.splitlines() if 'cleaned' in x]
    return 'fastdds shm clean: ' + (', '.join(lines) if p.returncode == 0 and lines
                                    else f'exit {p.returncode} {p.stderr.strip()[-200:]}')


class Process:
    """One node process with its log file: the node ``name``'s module with ``args``, or the
    command ``cmd`` (another program, e.g. ``ros2 bag record``)."""

    def __init__(self, name: str, args: Sequence[str], log_dir: Path, env: Dict[str, str],
                 nice: int = 0, cmd: Optional[Sequence[str]] = None):
        self.name = name
        self.log_path = log_dir / f'{name}.log'
        self._log = open(self.log_path, 'w')
        cmd = list(cmd) if cmd is not None else [sys.executable, '-m', MODULES[name], *args]
        self.cmd = cmd
        self.popen = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT, env=env,
                                      stdin=subprocess.DEVNULL)
        if nice:
            # Lower CPU priority for a node off the critical path (set from here: a
            # preexec_fn is unsafe in this multi-threaded rclpy process).
            try:
                os.setpriority(os.PRIO_PROCESS, self.popen.pid, nice)
            except OSError as exc:
                print(f'warning: could not renice {name}: {exc}', file=sys.stderr)

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, then SIGKILL after ``timeout`` s; returns the exit code. Before the kill,
        SIGUSR1 has the node print its Python threads' stacks into its log (run_node registers
        it), and where gdb is installed the native stacks of all its threads (the middleware's
        own threads, which hold no Python frame) go to ``<node>.native_stacks.txt`` beside
        the log, which names the file. After the kill the shared-memory files the node left
        are removed (:func:`clean_shared_memory`; its report goes into the log)."""
        if self.alive():
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.send_signal(signal.SIGUSR1)
                try:
                    self.popen.wait(1.0)
                except subprocess.TimeoutExpired:
                    self._native_stacks()
                self.popen.kill()
                self.popen.wait()
                report = clean_shared_memory() or ('fastdds not installed: its shared-memory '
                                                   'files stay in /dev/shm')
                self._log.write(f'killed (SIGKILL); {report}\n')
        self._log.close()
        return self.popen.returncode

    def _native_stacks(self) -> None:
        gdb = shutil.which('gdb')
        if gdb is None:
            return
        path = self.log_path.with_name(f'{self.name}.native_stacks.txt')
        try:
            with open(path, 'w') as out:
                subprocess.run([gdb, '-p', str(self.popen.pid), '-batch', '-nx', '-q',
                                '-ex', 'thread apply all bt 30'], stdout=out,
                               stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, timeout=60)
            self._log.write(f'native stacks of all threads (gdb): {path}\n')
        except (OSError, subprocess.TimeoutExpired) as exc:
            self._log.write(f'native stacks: gdb failed: {exc}\n')
        self._log.flush()

    def tail(self, lines: int = 15) -> str:
        try:
            return ''.join(self.log_path.read_text().splitlines(True)[-lines:])
        except OSError:
            return ''


#: What ``ros2 bag record`` takes of a run: every topic of the contract and /rosout.
def recorded_topics(q) -> List[str]:
    """The topics a rosbag2 recorder of a run records, qualified by ``q`` (the namespace's)."""
    from cop_balance_msgs_py import TOPIC_TYPES
    return sorted(q(t) for t in TOPIC_TYPES) + ['/rosout']


class ProjectRecorder:
    """The project's recorder node (cop_balance_tools.nodes.recorder_node): the run's bag, its
    status on /diagnostics (what it has matched), its count of messages the middleware lost."""

    name = 'project'
    reports_status = True

    def namespace(self, ns: str) -> str:
        return ns

    def process(self, bag: Path, args_of, log_dir: Path, env, nice: int, q,
                use_sim_time: bool) -> Process:
        return Process(NODE_RECORDER, args_of(NODE_RECORDER, [f'bag_path:={bag}']), log_dir,
                       env, nice=nice)


class Rosbag2Recorder:
    """The genuine ``ros2 bag record`` (rosbag2, where it is installed) of the run's topics,
    MCAP with zstd chunks (``--storage-preset-profile zstd_fast``), its node named as the
    project's recorder (in the root namespace: it takes no --ros-args) so the run's graph
    checks find it, with its log times from the wall clock (with ``--use-sim-time`` it would
    subscribe nothing before the first /clock, and the sim sends none before the recorder's
    readers are there). ``--include-unpublished-topics``: it subscribes a topic as soon as any
    endpoint shows its type - the controller's subscriptions before the sim exists - so with
    the sim's start gate (it waits for the recorder's readers of its streams) it records from
    the first sample instead of losing its first ~120 ms per topic. Its readers keep 10
    messages (rosbag2's default QoS for a topic it subscribes before a publisher offers one):
    while it starts it falls further behind than that and loses messages, which it does not
    report (docs/bags.md). Its QoS override file, which would deepen them, fails in this
    rosbag2 build against the PyPI wheels' rclpy ("Unable to cast Python instance of type
    rmw_qos_profile_t")."""

    name = 'rosbag2'
    reports_status = False

    def namespace(self, ns: str) -> str:
        return '/'

    def process(self, bag: Path, args_of, log_dir: Path, env, nice: int, q,
                use_sim_time: bool) -> Process:
        ros2 = shutil.which('ros2', path=env.get('PATH'))
        if ros2 is None:
            raise RuntimeError('--recorder rosbag2 needs ros2 bag on the PATH (source the '
                               'rosbag2 install)')
        # Log times are its wall clock: with --use-sim-time it subscribes nothing before the
        # first /clock, which the sim sends only once the recorder's readers are there.
        cmd = [ros2, 'bag', 'record', '-s', 'mcap', '--storage-preset-profile', 'zstd_fast',
               '-o', str(bag), '--node-name', NODE_RECORDER, '--include-unpublished-topics',
               '--topics', *recorded_topics(q)]
        # At the loop's priority, not the run's background nice: with 10 messages of history
        # a recorder that waits behind the loop for 10 ms loses messages.
        return Process(NODE_RECORDER, [], log_dir, env, nice=0, cmd=cmd)


RECORDERS = {r.name: r for r in (ProjectRecorder(), Rosbag2Recorder())}


def description_params(directory, text: str) -> Path:
    """DIRECTORY/robot_description.yaml: a parameter file giving controller and markers node
    the robot's URDF ``text``, as launch files hand ``robot_description`` to ros2_control."""
    import yaml
    from cop_balance_msgs_py import NODE_CONTROLLER, NODE_MARKERS
    path = Path(directory) / 'robot_description.yaml'
    path.write_text(yaml.safe_dump({node: {'ros__parameters': {'robot_description': text}}
                                    for node in (NODE_CONTROLLER, NODE_MARKERS)}))
    return path


def in_namespace(params_file, ns: str, directory) -> Path:
    """``params_file`` with its node sections moved into namespace ``ns`` (rcl matches a section
    ``cop_balance_controller`` only to the node of that name in the root namespace; ``/**`` and
    sections that name a namespace already stay), written into ``directory``. The file itself
    in the root namespace."""
    if ns == '/':
        return Path(params_file)
    import hashlib
    import yaml
    doc = yaml.safe_load(Path(params_file).read_text()) or {}
    moved = {k if k.startswith('/**') or '/' in k.strip('/') else f'{ns}/{k.lstrip("/")}': v
             for k, v in doc.items()}
    # One file per source file (two files may share a name).
    tag = hashlib.sha1(str(Path(params_file).resolve()).encode()).hexdigest()[:8]
    out = Path(directory) / f'ns_{tag}_{Path(params_file).name}'
    out.write_text(yaml.safe_dump(moved))
    return out


def node_args(name: str, params_files: Sequence[Path], overrides: Sequence[str],
              namespace: str, directory: Path) -> List[str]:
    """--ros-args for a node: parameter files, then overrides (``__params:=FILE`` entries are
    parameter files too); in a namespace other than '/', the node and its topics move there,
    /clock with them (rclpy's time source subscribes the absolute /clock), and the files
    with their sections moved go into ``directory`` (:func:`in_namespace`)."""
    from cop_balance_msgs_py import normalize_namespace
    args = ['--ros-args']
    ns = normalize_namespace(namespace)
    if ns != '/':
        args += ['-r', f'__ns:={ns}', '-r', f'/clock:={ns}/clock']
    for f in params_files:
        args += ['--params-file', str(in_namespace(f, ns, directory))]
    for o in overrides:
        if o.startswith('__params:='):
            args += ['--params-file', str(in_namespace(o.split(':=', 1)[1], ns, directory))]
        else:
            args += ['-p', o]
    return args


def wait_until(predicate, timeout: float, procs: Sequence[Process], what: str,
               spin=None, explain=None) -> None:
    """Spin (or poll) until ``predicate()``; raise with the log if a node dies or time is up.
    The timeout's error says what is still missing (``explain()``, where given) and where the
    nodes' logs are."""
    deadline = time.monotonic() + timeout
    while not predicate():
        for p in procs:
            if not p.alive():
                raise RuntimeError(f'{p.name} exited with code {p.popen.returncode} while '
                                   f'waiting for {what}:\n{p.tail()}')
        if time.monotonic() > deadline:
            missing = f': {explain()}' if explain is not None else ''
            logs = f' (node logs: {procs[0].log_path.parent})' if procs else ''
            raise TimeoutError(f'timed out after {timeout:.0f} s waiting for {what}{missing}'
                               f'{logs}')
        if spin is not None:
            spin()
        else:
            time.sleep(0.01)


MATCH_TIMEOUT = 10.0   # [s] how long the sim waits for the recorder to match (then: a warning)


def wait_recorder_matched(node, q, procs, spin, timeout: float = MATCH_TIMEOUT,
                          namespace: str = '/', recorder=None) -> None:
    """Until the controller's publishers have matched every reader and the recorder's readers
    every publisher the graph shows (their /diagnostics, contract.MATCHED_READERS and
    MATCHED_WRITERS), and the graph shows the recorder's reader and the controller's writer of
    each output of the controller the recorder records: a sample written before its writer
    has matched the recorder's reader does not reach the bag (a volatile writer sends a newly
    matched reader only what it writes from then on), and the graph shows endpoints, not
    matches. Counts alone are not enough: a reader whose announcement has not reached this
    node yet is neither counted by the graph nor matched by the controller ('2 of 2'). Bounded:
    after ``timeout`` s a warning names what has not matched (an incompatible QoS, say), and
    the run goes on. A recorder without a status (``ros2 bag record``: Rosbag2Recorder) is
    waited for through the controller's side only: its writers matched every reader the graph
    shows, the recorder's among them."""
    recorder = recorder or RECORDERS['project']
    recorder_ns = recorder.namespace(namespace)
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile
    from cop_balance_msgs_py import (MATCHED_READERS, MATCHED_WRITERS, NODE_CONTROLLER,
                                     NODE_RECORDER, STATUS_CONTROLLER, STATUS_RECORDER,
                                     TOPIC_DIAGNOSTICS)
    from cop_balance_msgs_py.qos import STATUS_QOS
    from cop_balance_msgs_py.runtime import take
    sub = node.create_subscription(DiagnosticArray, q(TOPIC_DIAGNOSTICS), lambda _: None,
                                   QoSProfile(depth=100, reliability=STATUS_QOS.reliability))
    reports = {}
    pending = ['no status yet']

    def counts(name, prefix):
        return {k[len(prefix):]: int(v) for k, v in reports[name].items()
                if k.startswith(prefix)}

    def unmatched(name, prefix, count):
        if name not in reports:
            return [f'{name}: no status yet']
        return [f'{name}: {t} ({n} of {count(t)})' for t, n in counts(name, prefix).items()
                if n < count(t)]

    def in_graph(endpoints, node_name, ns=namespace):
        return any(i.node_name == node_name and i.node_namespace == ns for i in endpoints)

    def undiscovered():
        if STATUS_CONTROLLER not in reports or \
                (recorder.reports_status and STATUS_RECORDER not in reports):
            return []
        outputs = counts(STATUS_CONTROLLER, MATCHED_READERS)
        recorded = counts(STATUS_RECORDER, MATCHED_WRITERS) if recorder.reports_status \
            else outputs
        missing = []
        for t in outputs:
            if t not in recorded:
                continue
            if not in_graph(node.get_subscriptions_info_by_topic(t), NODE_RECORDER,
                            recorder_ns):
                missing.append(f'{t}: the recorder\'s reader not in the graph yet')
            if not in_graph(node.get_publishers_info_by_topic(t), NODE_CONTROLLER):
                missing.append(f'{t}: the controller\'s writer not in the graph yet')
        return missing

    def matched():
        while True:
            taken = take(sub)
            if taken is None:
                break
            for st in taken[0].status:
                reports[st.name] = {kv.key: kv.value for kv in st.values}
        pending[:] = (undiscovered() +
                      unmatched(STATUS_CONTROLLER, MATCHED_READERS, node.count_subscribers) +
                      (unmatched(STATUS_RECORDER, MATCHED_WRITERS, node.count_publishers)
                       if recorder.reports_status else []))
        return not pending
    try:
        wait_until(matched, timeout, procs, 'the recorder to match', spin)
    except TimeoutError:
        print(f'warning: after {timeout:.0f} s not matched: {"; ".join(pending)}; the '
              'bag may lack the first samples of those topics', file=sys.stderr)
    finally:
        node.destroy_subscription(sub)
