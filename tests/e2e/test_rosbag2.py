"""The genuine rosbag2 of ROS 2 Jazzy (0.26: ``ros2 bag``; tests/genuine.py builds it from
../shared/rosbag2 where it is not installed, or skips loudly) against the project's bags, and
the project's tools against rosbag2's bags:

* every kind of bag the project writes and ships passes ``ros2 bag info`` and ``ros2 bag
  reindex`` (then ``ros2 bag info`` of the reindexed bag agrees) and plays with ``ros2 bag
  play``, its payloads as Fast DDS sends them (padded to 4 bytes);
* ``ros2 bag play`` of a run's sensor streams drives the unchanged controller node
  (docs/bags.md's full-ros block; the doc test runs it too);
* bags that ``ros2 bag record`` writes of a ``cop-balance run`` (MCAP, MCAP with zstd, sqlite3)
  are read by report, plot, replay-check, animate and info, with the metrics of the project's
  own bag of the same run."""

import json
import re
import shutil
import subprocess

import pytest

from genuine import environment, ROOT, run_ros2, setup_line, which, workspace_setup

COP_BALANCE = str(ROOT / '.venv' / 'bin' / 'cop-balance')


@pytest.fixture(scope='module')
def rb2():
    from cop_balance_tools.runs.launcher import ros_environment
    return ros_environment(environment('rosbag2'))


def _run(*args, timeout=600):
    return subprocess.run([COP_BALANCE, *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=timeout)


@pytest.fixture(scope='module')
def project_bags(tmp_path_factory, paper):
    """One bag of each kind the project writes, and the shipped ones: make demo's (the paper
    fixture), a namespaced run's, a real-time run's, a compare run's, bags/."""
    out = tmp_path_factory.mktemp('project_bags')
    bags = {'demo': paper[0] / 'bag'}
    for name, args in (('namespaced', ['--namespace', 'r7']),
                       ('realtime', ['--params-file', str(ROOT / 'config' / 'realtime.yaml')])):
        r = _run('run', '--duration', '2', '--quiet', '--out', str(out / name), *args)
        assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
        bags[name] = out / name / 'bag'
    r = _run('compare', '-o', str(out / 'compare'), '--laws', 'zmp_stabilizer', '--scenarios',
             'nominal', '--duration', '2')
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    bags['compare'] = out / 'compare' / 'zmp_stabilizer' / 'nominal' / 'bag'
    for shipped in sorted((ROOT / 'bags').glob('paper_*')):
        bags[shipped.name] = shipped
    return bags


def _info(env, bag) -> dict:
    """``ros2 bag info``: {topic: count} and the message total."""
    p = run_ros2(env, 'bag', 'info', str(bag))
    assert p.returncode == 0, p.stdout + p.stderr
    counts = {m.group(1): int(m.group(2)) for m in re.finditer(
        r'Topic: (\S+) \| Type: \S+ \| Count: (\d+)', p.stdout)}
    total = int(re.search(r'Messages:\s+(\d+)', p.stdout).group(1))
    return {'topics': counts, 'messages': total, 'text': p.stdout}


def test_every_bag_the_project_writes_passes_info_reindex_and_play(rb2, project_bags,
                                                                   tmp_path):
    from cop_balance_tools.bags.bag import bag_info, read_messages
    for name, bag in project_bags.items():
        ours = {t['topic']: t['count'] for t in bag_info(bag)['topics']}
        info = _info(rb2, bag)
        assert info['topics'] == ours, (name, info['text'])
        assert 'ROS Distro:        jazzy' in info['text'] and 'Storage id:        mcap' in \
            info['text'], (name, info['text'])
        # Reindex a copy without its metadata.yaml: the same topics and counts.
        copy = tmp_path / name
        copy.mkdir()
        for f in bag.glob('*.mcap'):
            shutil.copy(f, copy / f.name)
        p = run_ros2(rb2, 'bag', 'reindex', str(copy), '-s', 'mcap')
        assert p.returncode == 0 and 'Reindexing complete' in p.stdout + p.stderr, \
            (name, p.stdout + p.stderr)
        assert _info(rb2, copy)['topics'] == ours, name
        # Payloads as Fast DDS sends them to another process: padded to 4 bytes.
        short = [topic for topic, _, _, data in read_messages(bag) if len(data) % 4]
        assert not short, (name, sorted(set(short)))
        # Played by the genuine player (fast: --rate 10), without an error or warning (its
        # read-ahead queue of 1000 messages starves at 15 topics of 1 kHz: "Message queue
        # starved", docs/bags.md).
        p = run_ros2(rb2, 'bag', 'play', str(bag), '--rate', '10', '--read-ahead-queue-size',
                     '20000', timeout=300)
        said = p.stdout + p.stderr
        assert p.returncode == 0, (name, said[-3000:])
        assert not re.search(r'\[(ERROR|WARN)\]', said), (name, said[-3000:])


def test_ros2_bag_play_drives_the_unchanged_controller(rb2, paper, tmp_path):
    """docs/bags.md's full-ros block, run here with its outcome checked: ``ros2 bag play`` of
    the paper run's sensor streams (and P_d) into an unchanged controller node, ``ros2 bag
    record`` of what goes round. Every replayed sample is answered - computed, or skipped as
    stale and counted where the controller fell behind (it acts on the newest sample, by
    design) - and the replayed run passes ``cop-balance replay-check``: every command the
    controller sent is the law's for the sample it computed, to 1e-9 N m. Against the
    original bag, tau_phi within 0.1 N m (a skip merges two integration steps)."""
    from doc_pages import all_blocks
    block, = [lines for info, lines in all_blocks() if info == 'sh full-ros'
              and any(line.startswith('ros2 bag play out/demo/bag --topics') for line in lines)]
    recorded = tmp_path / 'replayed'
    lines = [line.replace('out/replayed', str(recorded)) for line in block
             if not line.startswith('rm -rf')]
    # As the doc test runs a full-ROS block: the workspace sourced, each background job's
    # process group interrupted at the end.
    script = ['set -em', f'cd {ROOT}', workspace_setup(), setup_line('rosbag2') or 'true',
              'pids=()']
    for line in lines:
        script += [line, 'pids+=($!)'] if line.endswith('&') else [line]
    script.append('for p in "${pids[@]}"; do kill -INT -- "-$p" || true; wait "$p" || true; '
                  'done')
    p = subprocess.run(['bash', '-c', '\n'.join(script)], env=rb2, capture_output=True,
                       text=True, timeout=600)
    out = p.stdout + p.stderr
    assert p.returncode == 0, out[-4000:]
    # The controller's closing line: what it computed, skipped, dropped.
    counts = re.search(r'(\d+) samples; .*dropped incomplete (\d+), skipped stale (\d+)', out)
    assert counts, out[-4000:]
    computed, dropped, skipped = (int(x) for x in counts.groups())
    from replay_helpers import complete_samples_after
    complete = complete_samples_after(paper[0] / 'bag', 0.0)
    # The player does not wait for its subscribers (rosbag2 0.26's play has no such option;
    # --delay is a fixed wait): a sample published before each of its five topics had matched
    # never reaches the controller whole. Every other one is answered or counted.
    assert 0 <= complete - (computed + skipped + dropped) <= 5, (computed, skipped, dropped,
                                                                 complete)
    assert computed >= 0.9 * complete, (computed, complete)
    check = _run('replay-check', str(recorded), '--quiet', '--params-file',
                 str(paper[0] / 'logs' / 'robot_description.yaml'))
    assert check.returncode == 0, check.stdout + check.stderr
    # Against the original bag.
    from cop_balance_tools.bags.bag import read_decoded

    def states(bag):
        return {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec: m for _, m in
                read_decoded(bag, ['/cop_balance_controller/state'])[
                    '/cop_balance_controller/state']}
    original, fresh = states(paper[0] / 'bag'), states(recorded)
    assert set(fresh) <= set(original) and len(fresh) == computed
    # tau_phi of each computed sample against the recorded one: a skipped sample merges two
    # integration steps (and a controller that skipped the first samples restarted from a
    # later one), which the integral keeps.
    worst = max(abs(original[s].effort[0] - fresh[s].effort[0]) for s in fresh)
    assert worst <= 0.1, worst
    print(f'ros2 bag play -> controller: {computed} computed, {skipped} skipped as stale of '
          f'{complete}; tau_phi within {worst:.4f} N m of the recorded')


#: docs/bags.md's topic list for `ros2 bag record` of a run (the contract's topics).
def _documented_record_line() -> str:
    from doc_pages import all_blocks
    line, = [line for info, lines in all_blocks() if info == 'sh full-ros' for line in lines
             if line.startswith('ros2 bag record -s mcap -o out/rosbag2_run')]
    return line


@pytest.mark.timeout(900)
@pytest.mark.parametrize('kind', ['mcap', 'mcap_zstd', 'sqlite3'])
def test_bags_rosbag2_records_of_a_run_are_first_class(rb2, tmp_path, kind):
    """``ros2 bag record`` of a ``cop-balance run`` with docs/bags.md's topic list - MCAP as
    documented, MCAP with zstd file compression, sqlite3 - beside the project's recorder in
    the same run: info, report, plot, replay-check and animate read it, and its metrics are
    the project bag's within what each recorder got (rosbag2's message definitions are the
    .msg texts with comments and short names; the readers go by type name)."""
    import signal
    args = _documented_record_line().rstrip(' &').replace(
        'out/rosbag2_run', str(tmp_path / kind)).split()[1:]
    if kind == 'sqlite3':
        args[args.index('mcap')] = 'sqlite3'
    extra = ['--compression-mode', 'file', '--compression-format', 'zstd'] \
        if kind == 'mcap_zstd' else []
    recorder = subprocess.Popen([which('ros2', rb2), *args, *extra], env=rb2, cwd=ROOT,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        for said in recorder.stdout:          # up once it says it records
            if 'Recording...' in said:
                break
        r = _run('run', '--duration', '4', '--quiet', '--out', str(tmp_path / 'run'))
        assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    finally:
        recorder.send_signal(signal.SIGINT)
        log = recorder.communicate(timeout=120)[0]
    own = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    bag = tmp_path / kind
    assert recorder.returncode == 0, log[-2000:]
    files = sorted(p.name for p in bag.iterdir())
    assert 'metadata.yaml' in files and any(f.startswith(f'{kind}_0.') for f in files), files
    for cmd in (['info', str(bag)], ['plot', str(bag), '-o', str(tmp_path / f'{kind}.png')],
                ['animate', str(bag), '-o', str(tmp_path / f'{kind}.gif')]):
        p = _run(*cmd)
        assert p.returncode == 0, (kind, cmd[0], p.stdout[-2000:] + p.stderr[-2000:])
    # replay-check reads it; the recorder's late start (it lacks the first samples the
    # controller computed) is named, and then alone may make the fresh commands differ.
    p = _run('replay-check', str(bag), '--quiet')
    late = 'a recording that started after the streams' in p.stdout
    assert p.returncode == 0 or (p.returncode == 1 and late), (kind, p.stdout + p.stderr)
    assert re.search(r'replayed \d+ samples into a fresh controller', p.stdout), p.stdout
    p = _run('report', str(bag), '-o', str(tmp_path / f'{kind}_report'))
    assert p.returncode == 0, (kind, p.stdout[-2000:] + p.stderr[-2000:])
    m = json.loads((tmp_path / f'{kind}_report' / 'metrics.json').read_text())
    # What the recorder got of the run: it subscribes a stream once it has discovered the
    # sim's publisher (not behind the start gate), so it lacks the first samples (the
    # issue's measurement: about 120 ms).
    assert own['samples'] - m['samples'] <= 400, (kind, m['samples'], own['samples'])
    for key, tolerance in (('max_settling_time_s', 0.002),
                           ('max_tail_mean_abs_error_mm', 0.001),
                           ('total_force_at_rest_N', 0.01), ('min_edge_force_N', 0.01)):
        assert abs(m[key] - own[key]) <= tolerance, (kind, key, m[key], own[key])
    assert m['fell'] == own['fell'] and m['desired_changes'] == own['desired_changes']


def test_run_records_with_rosbag2_from_the_first_sample(rb2, tmp_path):
    """``cop-balance run --recorder rosbag2``: ``ros2 bag record`` behind the run's start gate
    (it subscribes the streams before the sim exists; the sim waits for its readers) holds
    every sample from the first one - at the loop's priority: with its 10-message readers, at
    the run's background nice it lost 1-7 messages per stream (bench/recorders.py)."""
    r = subprocess.run([COP_BALANCE, 'run', '--recorder', 'rosbag2', '--duration', '2',
                        '--quiet', '--out', str(tmp_path / 'run')], capture_output=True,
                       text=True, cwd=ROOT, env=rb2, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    from cop_balance_msgs_py.cdr import header_stamp_ns
    from cop_balance_tools.bags.bag import read_messages
    bag = tmp_path / 'run' / 'bag'
    assert (bag / 'metadata.yaml').exists() and list(bag.glob('bag_0.mcap'))
    stamps = {}
    for topic, _, _, data in read_messages(bag, ['/joint_states', '/foot_forces/left_outer',
                                                 '/cop_balance_controller/state']):
        stamps.setdefault(topic, set()).add(header_stamp_ns(data))
    for topic, seen in stamps.items():       # 2 s at 1 kHz from t = 0, nothing lost
        assert len(seen) == 2001 and min(seen) == 0, (topic, len(seen), min(seen))
    m = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    assert m['samples'] == 2001 and not m['fell']
    # From the first sample on: replay-check reproduces every command exactly.
    check = _run('replay-check', str(bag), '--quiet')
    assert check.returncode == 0 and 'OK' in check.stdout, check.stdout + check.stderr
