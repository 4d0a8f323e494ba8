"""Fault-injection matrix, recording and bags: signals and SIGKILL to the recorder and to
`cop-balance run`, a full disk (file size limit), an unwritable path, and a 10x burst."""

import contextlib
import glob
import os
from pathlib import Path
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
import types

import pytest
from geometry_msgs.msg import PointStamped
from rclpy.node import Node

from cop_balance_tools.bags.bag import bag_info, read_messages
from cop_balance_msgs_py import TOPIC_COP_DESIRED
from cop_balance_msgs_py.qos import STATUS_QOS
from fault_tools import report, spin_until, stop, write_report

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def _report():
    yield
    write_report()


def recorder(bag, log, *params, preexec_fn=None, topics=TOPIC_COP_DESIRED):
    args = [sys.executable, '-m', 'cop_balance_tools.nodes.recorder_node', '--ros-args',
            '-p', f'bag_path:={bag}', '-p', 'use_sim_time:=false',
            '-p', f'topics:=[{topics}]']
    for p in params:
        args += ['-p', p]
    return subprocess.Popen(args, stdout=open(log, 'w'), stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, preexec_fn=preexec_fn)


class Source(Node):
    """Publishes PointStamped on /cop/desired stamped with the system time, point.x = index."""

    def __init__(self):
        super().__init__('fault_source')
        self.pub = self.create_publisher(PointStamped, TOPIC_COP_DESIRED, STATUS_QOS)
        self.sent = []   # system time [ns] of each message

    def burst(self, rate, seconds):
        """Paced by perf_counter: ``rate`` Hz for ``seconds`` s (busy-waits between)."""
        n = int(rate * seconds)
        t0 = time.perf_counter()
        msg = PointStamped()
        clock = self.get_clock()
        for k in range(n):
            while time.perf_counter() < t0 + k / rate:
                pass
            now = clock.now()
            msg.header.stamp = now.to_msg()
            msg.point.x = float(len(self.sent))
            self.pub.publish(msg)
            self.sent.append(now.nanoseconds)
        return time.perf_counter() - t0


def stamps_in(bag):
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    out = []
    for _, msgtype, _, data in read_messages(bag, [TOPIC_COP_DESIRED]):
        m = ts.deserialize_cdr(data, msgtype)
        out.append((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, int(m.point.x)))
    return out


@contextlib.contextmanager
def recording(ros, tmp_path, sig=signal.SIGINT, preexec_fn=None):
    """A recorder process on /cop/desired and a matched Source; on exit the recorder gets
    ``sig`` (unless it died already) and its exit code is in ``r.code``."""
    r = types.SimpleNamespace(bag=tmp_path / 'bag', log=tmp_path / 'rec.log', code=None)
    r.rec = recorder(r.bag, r.log, preexec_fn=preexec_fn)
    r.src = Source()
    ros.add_node(r.src)
    try:
        assert spin_until(ros, lambda: r.src.pub.get_subscription_count() >= 1, 30), \
            r.log.read_text()
        # The recorder's side of discovery: until it has matched us, messages may not reach it.
        r.src.burst(100, 0.5)
        yield r
    finally:
        r.code = stop(r.rec, sig)
        ros.remove_node(r.src)
        r.src.destroy_node()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_to_recorder_gives_a_complete_bag(ros, tmp_path, sig):
    with recording(ros, tmp_path, sig) as r:
        r.src.burst(1000, 2.0)
        spin_until(ros, lambda: False, 0.3)
    bag, src = r.bag, r.src
    assert r.code == 0, r.log.read_text()
    info = bag_info(bag)
    got = stamps_in(bag)
    # Everything from the first message the recorder saw to the last one sent: no gap.
    first = got[0][1]
    assert [i for _, i in got] == list(range(first, len(src.sent)))
    assert {t['topic']: t['count'] for t in info['topics']}[TOPIC_COP_DESIRED] == len(got)
    report('recording and bags', f'{signal.Signals(sig).name} to the recorder', 1,
           'complete bag (metadata.yaml, summary)', True, messages=len(got), lost=0)


def test_sigkill_loses_at_most_100_ms_and_bag_recover_rebuilds(ros, tmp_path):
    with recording(ros, tmp_path) as r:
        r.src.burst(1000, 2.0)
        t_kill = r.src.get_clock().now().nanoseconds
        r.rec.send_signal(signal.SIGKILL)
        r.rec.wait()
    bag = r.bag
    assert not (bag / 'metadata.yaml').exists()
    r = subprocess.run([sys.executable, '-m', 'cop_balance_tools.cli', 'info', str(bag)],
                       capture_output=True, text=True)
    assert r.returncode == 1 and 'metadata.yaml' in r.stderr and 'Traceback' not in r.stderr
    r = subprocess.run([sys.executable, '-m', 'cop_balance_tools.cli', 'bag', 'recover',
                        str(bag)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    got = stamps_in(bag)
    assert [i for _, i in got] == list(range(got[0][1], got[-1][1] + 1))  # no hole
    lost_ms = (t_kill - got[-1][0]) * 1e-6
    # flush_period 50 ms: the data written before the last flush survives.
    assert lost_ms <= 100.0
    assert list(bag.glob('*.mcap.unrecovered'))
    # The recovered bag replays.
    r = subprocess.run([sys.executable, '-m', 'cop_balance_tools.cli', 'play', str(bag),
                        '--rate', '20'], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    report('recording and bags', 'SIGKILL to the recorder', 1,
           'last flushed chunk kept; bag recover rebuilds metadata and summary', True,
           lost_ms=round(lost_ms, 1), recovered=len(got))


def test_full_disk_is_reported_and_the_written_part_recovers(ros, tmp_path):
    # A file size limit (RLIMIT_FSIZE) stands in for a full disk: the write fails with EFBIG
    # (Python ignores SIGXFSZ) exactly where ENOSPC would.
    limit = 64 * 1024
    with recording(ros, tmp_path, preexec_fn=lambda: resource.setrlimit(
            resource.RLIMIT_FSIZE, (limit, limit))) as r:
        r.src.burst(2000, 4.0)    # 8000 messages: well beyond 64 KiB even zstd-compressed
        spin_until(ros, lambda: 'failed' in r.log.read_text(), 5)
    bag, src = r.bag, r.src
    text = r.log.read_text()
    assert r.code == 1, text
    assert 'File too large' in text and 'bag recover' in text and 'Traceback' not in text
    r = subprocess.run([sys.executable, '-m', 'cop_balance_tools.cli', 'bag', 'recover',
                        str(bag)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    got = stamps_in(bag)
    assert len(got) > 100
    assert [i for _, i in got] == list(range(got[0][1], got[-1][1] + 1))
    report('recording and bags', 'disk full while recording', 1,
           'ERROR at the failure, exit 1; the written part recovers', True,
           recovered=len(got), sent=len(src.sent))


def test_unwritable_bag_path_is_a_clear_error(tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    log = tmp_path / 'rec.log'
    rec = recorder(blocker / 'bag', log)
    assert rec.wait(60) == 2
    lines = [ln for ln in log.read_text().splitlines() if ln.startswith('error:')]
    assert len(lines) == 1 and 'a_file' in lines[0], log.read_text()
    assert 'Traceback' not in log.read_text()
    report('recording and bags', 'unwritable bag path', 1, 'one-line error at start, exit 2',
           True)


def test_burst_of_ten_times_the_rate_loses_nothing(ros, tmp_path):
    with recording(ros, tmp_path) as r:
        n0 = len(r.src.sent)
        took = r.src.burst(10000, 5.0)   # 10 kHz: ten times the contract's 1 kHz, for 5 s
        spin_until(ros, lambda: False, 1.0)
    bag, log = r.bag, r.log
    assert r.code == 0, log.read_text()
    got = [i for _, i in stamps_in(bag)]
    burst = [i for i in got if i >= n0]
    lost = 50000 - len(burst)
    # Everything is stored, or what is not was counted: a reliable KEEP_LAST writer drops
    # what a reader that fell its history behind has not acknowledged, and the middleware
    # reports that to the reader as lost messages (the recorder's closing line); what is
    # stored is in order, without duplicates.
    from cop_balance_tools.commands.run import recorder_lost
    assert lost == 0 or recorder_lost(log) >= lost, (lost, log.read_text()[-2000:])
    assert burst == sorted(set(burst)) and set(burst) <= set(range(n0, n0 + 50000))
    report('recording and bags', 'burst 10x rate for 5 s', 50000,
           'everything stored (or counted as lost)', True, lost=lost,
           achieved_rate_hz=round(50000 / took))


def test_losses_in_bursts_are_counted_and_the_recorder_keeps_recording(tmp_path):
    # A reliable writer with a history of 2 samples (tests/flood_source.py, own process)
    # sends 2 kB messages at 5 kHz while the recorder is frozen (SIGSTOP) for 0.3 s of every
    # 0.5 s: 1500 messages a freeze, more than the shared-memory port holds for the frozen
    # reader, so the writer drops what the recorder has not acknowledged and the middleware
    # reports the drops to the recorder as lost messages, in bursts. With the executor taking
    # those events (rmw_fastrtps 8.4.3 and rclpy's EventsExecutor) the recorder deadlocked in
    # such a run: its receive path stopped and SIGINT no longer ended it (CI: three runs, their
    # recorders killed). runtime.PolledEvents reads the events instead.
    bag, log = tmp_path / 'bag', tmp_path / 'rec.log'
    rec = recorder(bag, log, topics='/flood')
    src_log = tmp_path / 'src.log'
    seconds = 10.0
    src = subprocess.Popen([sys.executable, str(ROOT / 'tests' / 'flood_source.py'), '5000',
                            str(seconds)], stdout=open(src_log, 'w'),
                           stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    cycles = 0
    try:
        deadline = time.monotonic() + 30
        while 'matched' not in src_log.read_text():
            assert time.monotonic() < deadline and src.poll() is None, src_log.read_text()
            time.sleep(0.05)
        time.sleep(0.5)
        while src.poll() is None and cycles < 2 * seconds:
            rec.send_signal(signal.SIGSTOP)
            time.sleep(0.3)
            rec.send_signal(signal.SIGCONT)
            time.sleep(0.2)
            cycles += 1
        assert src.wait(60) == 0, src_log.read_text()
    finally:
        rec.send_signal(signal.SIGCONT)
        stop(src)
        t_stop = time.monotonic()
        code = stop(rec)
        stopped_s = time.monotonic() - t_stop
    text = log.read_text()
    assert code == 0, text               # a wedged recorder ignores SIGINT: killed, -9
    assert stopped_s < 15.0, text        # the drain's bound is 10 s
    sent = int(src_log.read_text().split('sent ')[-1].split()[0])
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    got = [int(ts.deserialize_cdr(data, msgtype).data[:8])
           for _, msgtype, _, data in read_messages(bag, ['/flood'])]
    reported = [int(x.split()[0]) for x in text.split('middleware reports ')[1:]]
    lost = sum(reported)
    assert lost > 0, text                 # the freezes did cost messages, and they were said
    # ... also in the closing line, which `cop-balance run` reads to warn about them.
    from cop_balance_tools.commands.run import recorder_lost
    assert recorder_lost(log) == lost, text
    assert got == sorted(set(got)) and got[-1] == sent - 1, (got[-5:], sent)
    missing = sent - len(got)
    # What the bag lacks is what the middleware said it lost (Fast DDS counts each sample the
    # writer dropped unacknowledged), but for those sent before the recorder had matched.
    assert missing > 0 and missing - got[0] - 5 <= lost <= missing, (missing, lost, text)
    report('recording and bags', 'recorder frozen in bursts under a 5 kHz flood', cycles,
           'losses counted, recording goes on, clean stop', True, sent=sent,
           missing=missing, reported_lost=lost, reports=len(reported),
           stop_s=round(stopped_s, 1))


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_to_run_leaves_a_complete_bag(tmp_path, sig):
    out = tmp_path / 'run'
    env = dict(os.environ)
    p = subprocess.Popen([sys.executable, '-m', 'cop_balance_tools.cli', 'run', '--out',
                          str(out), '--duration', '120'], cwd=ROOT, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 120
    sim_log = out / 'logs' / 'cop_balance_sim.log'
    while time.monotonic() < deadline:
        if sim_log.exists() and 'starting' in sim_log.read_text():
            break
        time.sleep(0.1)
    time.sleep(2.0)   # let it run: about 2 s of sim time
    p.send_signal(sig)
    text, _ = p.communicate(timeout=120)
    assert p.returncode == 128 + sig, text
    assert 'Traceback' not in text
    info = bag_info(out / 'bag')
    counts = {t['topic']: t['count'] for t in info['topics']}
    n = counts['/joint_states']
    # 2 s of wall time at >= 0.05 x real time (a loaded 2-core machine): >= 100 samples.
    assert n >= 100
    # Every sample the sim sent is in the bag with its four wrenches and its clock tick.
    assert all(counts[f'/foot_forces/{c}'] == n for c in
               ('right_outer', 'right_inner', 'left_inner', 'left_outer'))
    assert abs(counts['/clock'] - n) <= 1
    report('recording and bags', f'{signal.Signals(sig).name} to cop-balance run', 1,
           'all nodes stopped, recorder last: complete bag', True, samples=n)


def test_producer_stopping_while_the_recorder_lags_loses_nothing(tmp_path):
    # The recorder is frozen (SIGSTOP) for the last 0.3 s of a 1 kHz stream, so about 300
    # messages are sent but not yet acknowledged when the producer gets SIGINT (as `run`
    # stops the nodes). The producer waits for the acknowledgements (runtime.wait_for_acks,
    # at most 3 s); the recorder resumes after 1 s and must then hold every message sent.
    bag, log = tmp_path / 'bag', tmp_path / 'rec.log'
    rec = recorder(bag, log)
    src_log = tmp_path / 'src.log'
    src = subprocess.Popen([sys.executable, str(ROOT / 'tests' / 'ack_source.py'), '1000'],
                           stdout=open(src_log, 'w'), stderr=subprocess.STDOUT,
                           stdin=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30

        def written():
            files = list(bag.glob('*.mcap'))
            return files and files[0].stat().st_size >= 20000
        while not written():
            assert time.monotonic() < deadline and src.poll() is None, src_log.read_text()
            time.sleep(0.05)       # the recorder writes: both sides have matched
        time.sleep(0.5)
        rec.send_signal(signal.SIGSTOP)
        time.sleep(0.3)
        t_int = time.monotonic()
        src.send_signal(signal.SIGINT)
        time.sleep(1.0)
        rec.send_signal(signal.SIGCONT)
        assert src.wait(10) == 0, src_log.read_text()
        waited = time.monotonic() - t_int
    finally:
        rec.send_signal(signal.SIGCONT)
        stop(src)
        code = stop(rec)
    assert code == 0, log.read_text()
    sent = int(src_log.read_text().split('sent ')[-1].split()[0])
    got = stamps_in(bag)
    # Every message from the first the recorder saw to the last one sent, none missing.
    assert [i for _, i in got] == list(range(got[0][1], sent))
    assert got[0][1] < 100 and sent >= 1000
    # The producer stayed until the recorder had resumed and acknowledged (1 s), not longer
    # than the 3 s bound.
    assert 0.9 <= waited <= 3.5
    report('recording and bags', 'producer stops while the recorder lags', 1,
           'producer waits for acknowledgements; nothing lost', True, sent=sent,
           recorded=len(got), producer_wait_s=round(waited, 2))


def own_segments(pid) -> set:
    """The Fast DDS shared-memory segments process ``pid`` owns: those whose lock file
    (segment + '_el') it holds open (a reader maps the writers' segments too)."""
    held = set()
    for fd in glob.glob(f'/proc/{pid}/fd/*'):
        with contextlib.suppress(OSError):       # closed meanwhile
            held.add(os.readlink(fd))
    return {f[:-3] for f in held if re.fullmatch(r'/dev/shm/fastrtps_[0-9a-z]{16}_el', f)}


def test_a_recorder_hanging_after_its_bag_is_closed_is_killed_with_its_stacks(
        ros, tmp_path, monkeypatch, capsys):
    # cop-balance run's way of stopping a node (SIGINT, SIGUSR1 for the stacks after the
    # timeout, SIGKILL) on a recorder whose teardown never ends: its bag is complete, so run
    # warns instead of failing; a recorder that hangs before its bag is closed still fails.
    from cop_balance_msgs_py import NODE_RECORDER
    from cop_balance_tools.runs import launcher
    from cop_balance_tools.commands.run import _check_stopped
    monkeypatch.setitem(launcher.MODULES, NODE_RECORDER, 'hang_after_close')
    env = launcher.ros_environment(dict(os.environ))
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT / 'tests'), env.get('PYTHONPATH', '')])
    bag = tmp_path / 'bag'
    p = launcher.Process(NODE_RECORDER, ['--ros-args', '-p', f'bag_path:={bag}', '-p',
                                         'use_sim_time:=false', '-p',
                                         f'topics:=[{TOPIC_COP_DESIRED}]'], tmp_path, env)
    src = Source()
    ros.add_node(src)
    try:
        assert spin_until(ros, lambda: src.pub.get_subscription_count() >= 1, 30), p.tail()
        src.burst(100, 0.5)
        src.burst(1000, 0.5)
        spin_until(ros, lambda: False, 0.3)
        # A kill leaves the recorder's segments in /dev/shm; stop() removes them after the
        # kill, and this process's, alive, stay.
        ours, its = own_segments('self'), own_segments(p.popen.pid)
        assert p.stop(timeout=5.0) == -9
        left = {f for f in its | ours if os.path.exists(f)}
    finally:
        if p.alive():
            p.popen.kill()
        ros.remove_node(src)
        src.destroy_node()
    assert its and ours and not its & ours, (its, ours)
    assert left == ours, (left, its, ours)
    log = p.log_path.read_text()
    assert f'closed {bag}:' in log and 'most recent call first' in log, log
    assert '_never_returns' in log          # the stack shows where it hangs
    assert re.search(r'killed \(SIGKILL\); fastdds shm clean: .* [1-9]\d* zombie segments '
                     'cleaned', log), log
    if shutil.which('gdb'):                 # and the native stacks of all its threads
        native = p.log_path.with_name(f'{NODE_RECORDER}.native_stacks.txt')
        assert str(native) in log and 'Thread 1 ' in native.read_text(), log
    # Complete: everything from the first message the recorder saw to the last one sent.
    got = stamps_in(bag)
    assert [i for _, i in got] == list(range(got[0][1], len(src.sent)))
    _check_stopped([p], {NODE_RECORDER: -9}, True, bag)
    assert 'closed' in capsys.readouterr().err
    # The same kill before the bag was closed (no "closed" in the log) is an error.
    p.log_path.write_text(log.replace(f'closed {bag}:', 'still writing'))
    with pytest.raises(RuntimeError, match='most recent call first'):
        _check_stopped([p], {NODE_RECORDER: -9}, True, bag)
