"""Bag tools: info, plot, play (every message, same bytes), replay-check (deterministic
regression on the committed bags) and clear errors for bad bags."""

import os
import re
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import pytest

from cop_balance_tools.bags.bag import bag_info, read_messages
from cop_balance_msgs_py import TOPIC_TYPES
from helpers import running_argvs
from robots import description_params

ROOT = Path(__file__).resolve().parents[2]
BAGS = ROOT / 'bags'
CONTRACT = sorted(TOPIC_TYPES)


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, '-m', 'cop_balance_tools.cli', *args],
                          capture_output=True, text=True, timeout=timeout)


def test_info_lists_topics_counts_rates():
    r = cli('info', str(BAGS / 'paper_fx0'))
    assert r.returncode == 0, r.stderr
    # 10 s at 1 kHz: 10001 samples of each sensor stream.
    line = [x for x in r.stdout.splitlines() if '/joint_states' in x][0]
    assert '10001' in line and '1000.00 Hz' in line and 'sensor_msgs/msg/JointState' in line


def test_plot_writes_png(tmp_path):
    out = tmp_path / 'fig.png'
    r = cli('plot', str(BAGS / 'paper_fx0.1Mg'), '-o', str(out))
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and out.stat().st_size > 10000


@pytest.mark.parametrize('bag', ['paper_fx0', 'paper_fx0.1Mg'])
def test_replay_check_reproduces_recorded_commands(bag):
    # Same parameters as the recording (the fx bag differs only in the sim's external force,
    # which the controller does not know): commands identical to 1e-9.
    r = cli('replay-check', str(BAGS / bag))
    assert r.returncode == 0, r.stdout + r.stderr
    assert 'OK' in r.stdout and 'replayed 10001 samples' in r.stdout


def test_replay_check_detects_other_parameters(tmp_path):
    params = tmp_path / 'p.yaml'
    params.write_text('cop_balance_controller:\n  ros__parameters:\n    kf: 700.0\n')
    r = cli('replay-check', str(BAGS / 'paper_fx0'), '--params-file', str(params))
    assert r.returncode == 1 and 'MISMATCH' in r.stdout


def test_play_while_recording_gives_same_messages(tmp_path):
    # Record the replay of the contract topics at 5x speed: per topic the same count and the
    # same payload bytes in the same order (besides the recorder's own status on
    # /diagnostics, which it records too).
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message
    from cop_balance_msgs_py import STATUS_RECORDER, TOPIC_DIAGNOSTICS

    bag2 = tmp_path / 'rerecorded'

    def own_status(topic, data):
        # This recorder's, not the recorded run's recorder's (the bag holds those too).
        return topic == TOPIC_DIAGNOSTICS and any(
            st.name == STATUS_RECORDER and any(kv.key == 'bag' and kv.value == str(bag2)
                                               for kv in st.values)
            for st in deserialize_message(bytes(data), DiagnosticArray).status)
    rec = subprocess.Popen(
        [sys.executable, '-m', 'cop_balance_tools.nodes.recorder_node', '--ros-args',
         '-p', f'bag_path:={bag2}', '-p', 'use_sim_time:=true'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        r = cli('play', str(BAGS / 'paper_fx0'), '--rate', '5', '--topics', *CONTRACT,
                '--wait-subscribers', '1')
        assert r.returncode == 0, r.stdout + r.stderr
    finally:
        rec.send_signal(signal.SIGINT)
        out, _ = rec.communicate(timeout=60)
    assert rec.returncode == 0, out
    original, again = {}, {}
    for topic, _, _, data in read_messages(BAGS / 'paper_fx0', CONTRACT):
        original.setdefault(topic, []).append(bytes(data))
    own = 0
    for topic, _, _, data in read_messages(bag2, CONTRACT):
        if own_status(topic, data):
            own += 1
            continue
        again.setdefault(topic, []).append(bytes(data))
    assert own >= 1      # at least its first status, and one a second
    assert {t: len(v) for t, v in again.items()} == {t: len(v) for t, v in original.items()}
    assert again == original


def _bad_bags(tmp_path):
    src = BAGS / 'paper_fx0'
    bags = {}
    missing = tmp_path / 'missing'
    bags['missing'] = missing
    trunc = tmp_path / 'truncated'
    shutil.copytree(src, trunc)
    mcap = next(trunc.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])
    bags['truncated'] = trunc
    garbage = tmp_path / 'not_mcap'
    shutil.copytree(src, garbage)
    next(garbage.glob('*.mcap')).write_bytes(os.urandom(4096))
    bags['not_mcap'] = garbage
    nometa = tmp_path / 'no_metadata'
    shutil.copytree(src, nometa)
    (nometa / 'metadata.yaml').unlink()
    bags['no_metadata'] = nometa
    bags['a_file'] = next(src.glob('*.mcap'))
    return bags


@pytest.mark.parametrize('command', ['info', 'plot', 'play', 'replay-check'])
def test_bad_bags_give_one_line_errors(tmp_path, command):
    for name, bag in _bad_bags(tmp_path).items():
        extra = ['-o', str(tmp_path / 'x.png')] if command == 'plot' else []
        r = cli(command, str(bag), *extra, timeout=120)
        if command == 'info' and name == 'truncated' and r.returncode == 0:
            continue  # the summary is at the end: info of a truncated bag may still be read
        assert r.returncode != 0, (command, name, r.stdout)
        assert 'Traceback' not in r.stderr, (command, name, r.stderr)
        lines = [x for x in r.stderr.splitlines() if x.strip()]
        assert len(lines) == 1 and lines[0].startswith('error:'), (command, name, r.stderr)


def test_unknown_message_type_is_a_clear_error(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    bag = tmp_path / 'custom'
    w = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    conn = w.add_connection('/custom', 'my_robot_msgs/msg/Thing', msgdef='float64 x\n',
                            rihs01='RIHS01_' + '0' * 64)
    w.write(conn, 1000, b'\x00\x01\x00\x00' + b'\x00' * 8)
    w.close()
    assert bag_info(bag)['topics'][0]['type'] == 'my_robot_msgs/msg/Thing'
    for command in ('play', 'plot'):
        r = cli(command, str(bag), timeout=120)
        assert r.returncode == 1 and 'Traceback' not in r.stderr, (command, r.stderr)
        assert 'my_robot_msgs/msg/Thing' in r.stderr or 'no /cop' in r.stderr, r.stderr


def test_controller_runs_unchanged_against_play_as_driver():
    # The swap: `cop-balance play` replays the recorded sensor streams (and P_d) as a driver
    # would publish them, at the recorded 1 kHz; the unchanged controller node computes one
    # command per complete sample: 2 s of the bag (--start 8), about 2001 samples; a sample
    # whose five messages were not all logged after 8 s is not complete in the replay.
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from cop_balance_msgs_py import (SENSOR_TOPICS, TOPIC_COMMANDS, TOPIC_COP_DESIRED)
    from cop_balance_msgs_py.runtime import make_executor
    ctrl = subprocess.Popen(
        [sys.executable, '-m', 'cop_balance_controller.controller_node', '--ros-args',
         '--params-file', str(ROOT / 'config' / 'cop_balance.yaml'), '--params-file',
         description_params(), '-p', 'use_sim_time:=false'], stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    rclpy.init()
    node = Node('test_command_counter')
    executor = make_executor()
    executor.add_node(node)
    got = []
    # KEEP_ALL and the fast executor: this counter must not be the one that loses messages.
    node.create_subscription(Float64MultiArray, TOPIC_COMMANDS, lambda m: got.append(m.data),
                             QoSProfile(history=HistoryPolicy.KEEP_ALL,
                                        reliability=ReliabilityPolicy.RELIABLE))
    try:
        deadline = time.monotonic() + 20
        while node.count_publishers(TOPIC_COMMANDS) < 1 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        player = subprocess.Popen(
            [sys.executable, '-m', 'cop_balance_tools.cli', 'play', str(BAGS / 'paper_fx0'),
             '--start', '8', '--topics', *SENSOR_TOPICS, TOPIC_COP_DESIRED,
             '--wait-subscribers', '1'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True)
        while player.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        deadline = time.monotonic() + 10
        while len(got) < 2000 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert player.returncode == 0, player.stdout.read()
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        ctrl.terminate()
        ctrl.wait(timeout=30)
    from replay_helpers import complete_samples_after
    expected = complete_samples_after(BAGS / 'paper_fx0', 8.0)
    assert expected in (2000, 2001)
    # When the replay ends, the controller's sensor timeout (0.1 s) sends its one safe-mode
    # zero command; every other command answers a replayed sample (none is zero: the robot
    # holds 0.4 N m at the ankles then). A sample the controller took together with a newer
    # one (it fell behind the replay) is skipped as stale and counted, never computed late.
    computed = [c for c in got if list(c) != [0.0] * 4]
    log = ctrl.stdout.read() if ctrl.stdout else ''
    skipped = int(re.search(r'skipped stale (\d+)', log).group(1))
    assert len(computed) + skipped == expected, log[-2000:]
    # How many it keeps up with is the loop's speed on this machine (bench/bench.py prints the
    # loop's figures), not this test's claim: the replay's 5 messages a millisecond share the
    # two cores with the controller and this counter (a slow CI spell: 1000 of 2001 computed,
    # every other sample).
    assert len(computed) >= expected // 4, log[-2000:]
    assert len(got) - len(computed) <= 1
    assert all(len(c) == 4 for c in got)


def test_sqlite3_bag_info_and_play(tmp_path):
    # A rosbag2 sqlite3 bag (the other storage of ros2 bag record), written with rosbags from
    # the first second of the sample bag: info reads it, play publishes every message of it.
    from rosbags.rosbag2 import StoragePlugin, Writer
    from cop_balance_tools.bags.bag import typestore
    src = list(read_messages(BAGS / 'paper_fx0', ['/cop/measured', '/joint_states']))
    src = [m for m in src if m[2] < 1_000_000_000]
    bag = tmp_path / 'sqlite_bag'
    w = Writer(bag, version=8, storage_plugin=StoragePlugin.SQLITE3)
    w.open()
    conns = {}
    for topic, msgtype, t, data in src:
        if topic not in conns:
            conns[topic] = w.add_connection(topic, msgtype, typestore=typestore())
        w.write(conns[topic], t, data)
    w.close()
    info = cli('info', str(bag))
    assert info.returncode == 0 and 'sqlite3' in info.stdout, info.stdout + info.stderr
    r = cli('play', str(bag), '--rate', '4')
    assert r.returncode == 0, r.stderr
    assert f'published {len(src)} messages' in r.stdout


def test_play_clock_and_ctrl_c():
    import rclpy
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    rclpy.init()
    node = Node('test_clock_listener')
    clocks = []
    node.create_subscription(Clock, '/clock',
                             lambda m: clocks.append(m.clock.sec + m.clock.nanosec * 1e-9), 10)
    player = subprocess.Popen(
        [sys.executable, '-m', 'cop_balance_tools.cli', 'play', str(BAGS / 'paper_fx0'),
         '--clock', '--start', '9', '--topics', '/cop/desired', '--loop',
         '--wait-subscribers', '0'], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 20
        while len(clocks) < 50 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        player.send_signal(signal.SIGINT)
        out, err = player.communicate(timeout=30)
        node.destroy_node()
        rclpy.try_shutdown()
    # /clock carries the bag's time: the played window starts 9 s into the bag.
    assert len(clocks) >= 50
    assert all(8.99 <= c <= 10.0 for c in clocks)
    assert player.returncode == 0 and 'interrupted' in err and 'Traceback' not in err


def test_play_delivers_every_message_to_a_subscriber_that_was_up_before(tmp_path):
    # A reliable subscriber (KEEP_ALL) that is up before the replay starts must get every
    # recorded message of its topics, the first ones too: play waits until its publishers
    # have matched the subscriptions the graph shows (before: 3931 of 4001 per sensor stream).
    import json
    topics = ['/joint_states', '/foot_forces/right_outer', '/foot_forces/left_inner',
              '/cop/desired']
    sub = subprocess.Popen([sys.executable, str(ROOT / 'tests' / 'count_subscriber.py'),
                            *topics], stdout=subprocess.PIPE, text=True)
    try:
        assert sub.stdout.readline().strip() == 'ready'
        r = subprocess.run([str(ROOT / '.venv' / 'bin' / 'cop-balance'), 'play',
                            str(BAGS / 'paper_fx0'), '--rate', '5', '--topics', *topics],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
    finally:
        sub.send_signal(signal.SIGINT)
        out, _ = sub.communicate(timeout=30)
    counts = json.loads(out.strip().splitlines()[-1])
    expected = {t: 0 for t in topics}
    for topic, _, _, _ in read_messages(BAGS / 'paper_fx0', topics):
        expected[topic] += 1
    assert expected['/joint_states'] == 10001
    assert counts == expected


def test_play_says_so_when_a_reader_has_not_acknowledged_everything_at_the_end():
    # A reliable reader whose process stops 3 s into a 10 s replay of the desired CoPs (about
    # 100 a second: the rest stays within the writer's history): play waits --ack-timeout at
    # the end, then names the topic with an error and exit 1 instead of ending as if all had
    # been delivered. (Stopped before play starts, the reader is never matched: nothing to
    # wait for.)
    import time
    sub = subprocess.Popen([sys.executable, str(ROOT / 'tests' / 'count_subscriber.py'),
                            '/cop/desired'], stdout=subprocess.PIPE, text=True)
    try:
        assert sub.stdout.readline().strip() == 'ready'
        player = subprocess.Popen([str(ROOT / '.venv' / 'bin' / 'cop-balance'), 'play',
                                   str(BAGS / 'paper_fx0'), '--topics', '/cop/desired',
                                   '--ack-timeout', '2'], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)
        time.sleep(3.0)     # play's match wait is at most 2 s
        sub.send_signal(signal.SIGSTOP)
        out, err = player.communicate(timeout=120)
    finally:
        sub.send_signal(signal.SIGCONT)
        sub.send_signal(signal.SIGINT)
        sub.communicate(timeout=30)
    assert player.returncode == 1, out + err
    errors = [ln for ln in err.splitlines() if ln.startswith('error:')]
    assert len(errors) == 1 and '/cop/desired' in errors[0], err
    assert 'Traceback' not in err


def test_replay_check_pairs_commands_with_their_samples_by_stamp(tmp_path):
    # The first 2 s of the sample bag, its states without the command entries (as a
    # controller without them recorded: pairing falls back on the commands topic), with one
    # recorded command lost (the 500th): the check pairs each command with the state (stamp)
    # published after it, so only that sample goes uncompared and every other command still
    # matches to 1e-9 N m (paired by position, all 1500 after it would be compared with their
    # neighbour's command).
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    from cop_balance_tools.bags.bag import BagWriter
    src = BAGS / 'paper_fx0'
    out = tmp_path / 'lost_command'
    writer = BagWriter(out)
    n_cmd = 0
    for topic, msgtype, t, data in read_messages(src):
        if t > 2_000_000_000:
            break
        if topic == '/effort_controller/commands':
            n_cmd += 1
            if n_cmd == 500:
                continue
        if topic == '/cop_balance_controller/state':
            m = deserialize_message(bytes(data), JointState)
            m.name, m.position, m.velocity, m.effort = (list(x)[:3] for x in (
                m.name, m.position, m.velocity, m.effort))
            data = serialize_message(m)
        writer.add_topic(topic, msgtype)
        writer.write(topic, t, data)
    writer.close()
    import tempfile
    scratch = set(Path(tempfile.gettempdir()).glob('cop_balance_replay_*'))
    r = subprocess.run([str(ROOT / '.venv' / 'bin' / 'cop-balance'), 'replay-check', str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    # The controller's description file is not left in the temporary directory.
    assert set(Path(tempfile.gettempdir()).glob('cop_balance_replay_*')) == scratch
    m = re.search(r'replayed (\d+) samples into a fresh controller \((\d+) with a recorded '
                  r'command\)', r.stdout)
    assert m and int(m.group(2)) == int(m.group(1)) - 1, r.stdout
    assert 'OK' in r.stdout


def test_replay_check_pairs_by_the_command_in_the_state_when_topics_arrive_out_of_order(
        tmp_path):
    # The first 2 s of the sample bag rewritten as the controller records now - each state
    # carries the command it answered with (contract: the entries after the model's names) -
    # and with every command from 0.5 s on arriving two samples late (after the next states, as
    # a retransmitted sample does). Paired by reception order, 1500 samples would be compared
    # with another sample's command; by the command in the state all 2001 match to 1e-9 N m.
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from cop_balance_tools.bags.bag import BagWriter
    from cop_balance_msgs_py import JOINT_NAMES
    out = tmp_path / 'late_commands'
    writer = BagWriter(out)
    pending, late = None, []
    for topic, msgtype, t, data in read_messages(BAGS / 'paper_fx0'):
        if t > 2_000_000_000:
            break
        writer.add_topic(topic, msgtype)
        if topic == '/effort_controller/commands':
            pending = list(deserialize_message(data, Float64MultiArray).data)
            if t >= 500_000_000:
                late.append(data)
                continue
        elif topic == '/cop_balance_controller/state':
            st = deserialize_message(data, JointState)
            st.name = list(st.name) + list(JOINT_NAMES)
            st.position = list(st.position) + [0.0] * 4
            st.velocity = list(st.velocity) + [0.0] * 4
            st.effort = list(st.effort) + pending
            data = serialize_message(st)
            if len(late) > 2:
                writer.write('/effort_controller/commands', t, late.pop(0))
        writer.write(topic, t, data)
    writer.close()
    r = subprocess.run([str(ROOT / '.venv' / 'bin' / 'cop-balance'), 'replay-check', str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert 'replayed 2001 samples into a fresh controller (2001 with a recorded command)' \
        in r.stdout and 'OK' in r.stdout, r.stdout


def test_replay_check_names_samples_whose_controller_state_the_bag_lacks(tmp_path):
    # The first 2 s of the sample bag without the controller's states of 10 samples at the
    # start and of 20 in the middle (a recording that missed them): the fresh controller, fed
    # only the samples with a state, cannot reproduce the rest (MISMATCH), and the check says
    # where the states are missing. Expected counts: those dropped here.
    from cop_balance_tools.bags.bag import BagWriter
    from cop_balance_msgs_py.cdr import header_stamp_ns
    out = tmp_path / 'lost_states'
    writer = BagWriter(out)
    for topic, msgtype, t, data in read_messages(BAGS / 'paper_fx0'):
        if t > 2_000_000_000:
            break
        writer.add_topic(topic, msgtype)
        if topic == '/cop_balance_controller/state':
            k = round(header_stamp_ns(data) * 1e-6)    # sample number (1 kHz)
            if k < 10 or 1000 <= k < 1020:
                continue
        writer.write(topic, t, data)
    writer.close()
    r = cli('replay-check', str(out))
    assert r.returncode == 1 and 'MISMATCH' in r.stdout, r.stdout + r.stderr
    assert '20 complete sensor samples in between have no controller state in the bag (the ' \
        'first at t = 1.000 s)' in r.stdout, r.stdout
    assert "the bag's first controller state is at t = 0.010 s, after 10 complete sensor " \
        'samples' in r.stdout, r.stdout


def test_replay_check_ctrl_c_at_any_moment_says_interrupted():
    # Ctrl-C while replay-check reads the bag, starts the controller or feeds it: exit 130,
    # "interrupted", no traceback. (Inside rclpy's deserialize_message a SIGINT comes out as
    # pybind11's TypeError; reading the bag through it, 2 of 8 Ctrl-Cs between 0.6 and 1.3 s
    # ended in a traceback and exit 1 here.) The delays span the bag's reading (about 1-1.5 s
    # on this 2-core machine) and the first samples fed.
    cmd = [str(ROOT / '.venv' / 'bin' / 'cop-balance'), 'replay-check', str(BAGS / 'paper_fx0')]
    for delay in [0.4 + 0.15 * k for k in range(12)]:
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=60)
        if p.returncode == 0:         # finished before the signal (a fast machine)
            continue
        if p.returncode == -signal.SIGINT and ', in main' not in out:
            continue                  # still importing: Python's own KeyboardInterrupt exit
        assert p.returncode == 130 and 'Traceback' not in out, (delay, out[-1500:])
        assert out.rstrip().endswith('interrupted'), (delay, out[-500:])
        # ... and the controller it started is gone (its parameter file is in the scratch
        # directory cop_balance_replay_*; an interrupt before the finally left it running).
        assert not [argv for argv in running_argvs().values()
                    if any('cop_balance_replay_' in a for a in argv)], delay
