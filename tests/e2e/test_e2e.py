"""End-to-end: `cop-balance run` starts the four real node processes over Fast DDS; the bag is
checked with an independent reader (mcap + mcap_ros2), the metrics against the targets.

Targets (the paper scenario): after every change of P_d, |P_CoP - P_d| <= 2 mm within 1.0 s
and stays there; mean error over the last 0.5 s of each segment <= 0.5 mm; phi plateaus mirror
within 5 %; no fall; total vertical force = the description's weight +/- 1 % at rest.
"""

import json
from pathlib import Path
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml

from doc_pages import run_documented
from helpers import assert_targets, cop_from_recorded_wrenches, read_independently
from robots import WEIGHT

from cop_balance_msgs_py import (CORNER_NAMES, TOPIC_CLOCK, TOPIC_COMMANDS, TOPIC_COP_MEASURED,
                                 TOPIC_FOOT_FORCES, TOPIC_JOINT_STATES, TOPIC_TRUE_COP)

M_G = 2.5 * 9.81  # body weight M g [N]
ROOT = Path(__file__).resolve().parents[2]
#: The documented executable (.venv/bin/cop-balance, next to the interpreter running the tests).
COP_BALANCE = str(Path(sys.executable).parent / 'cop-balance')


def run(tmp_path_factory, name, params=None, duration=10.0):
    out = tmp_path_factory.mktemp(name)
    cmd = [COP_BALANCE, 'run', '--out', str(out), '--duration', str(duration)]
    for k, p in enumerate([params] if isinstance(params, dict) else params or []):
        if isinstance(p, dict):
            pf = out / f'params{k}.yaml'
            pf.write_text(yaml.safe_dump(p))
            p = pf
        cmd += ['--params-file', str(p)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    metrics = json.loads((out / 'metrics.json').read_text())
    return out, metrics, proc.stdout


def run_result(outputs, out):
    """A documented block's run (run_documented): its directory, metrics, printed output."""
    return ROOT / out, json.loads((ROOT / out / 'metrics.json').read_text()), \
        ''.join(outputs.values())


@pytest.fixture(scope='module')
def paper_fx():
    # The README's block: F_x = 0.1 M g (config/fx_0.1Mg.yaml), its report, a gain design.
    return run_result(run_documented('--out out/fx --params-file config/fx_0.1Mg.yaml'),
                      'out/fx')


def test_paper_scenario_meets_targets(paper):
    out, m, stdout = paper
    assert_targets(m)
    assert m['desired_changes'] == 3           # left, right, left-and-hold
    assert m['phi_asymmetry'] <= 0.05
    assert m['phi_left_plateau'] > 0 > m['phi_right_plateau']
    assert abs(m['total_force_at_rest_N'] - WEIGHT) <= 0.01 * WEIGHT
    assert (out / 'cop.png').stat().st_size > 10000
    assert 'max settling time' in stdout
    assert (out / 'robot.gif').stat().st_size > 10000


def test_bag_is_complete_and_cop_reproducible(paper):
    out, m, _ = paper
    bag = out / 'bag'
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    msgs, compressions = read_independently(bag)
    assert compressions == {'zstd'}
    # 10 s at 1 kHz in lockstep: samples at t = 0, 1 ms, ..., 10 s -> 10001 of each stream,
    # and one command per sample.
    n = 10001
    assert len(msgs[TOPIC_JOINT_STATES]) == n
    assert len(msgs[TOPIC_CLOCK]) == n
    for c in CORNER_NAMES:
        assert len(msgs[TOPIC_FOOT_FORCES[c]]) == n
    assert len(msgs[TOPIC_COMMANDS]) == n
    assert len(msgs[TOPIC_COP_MEASURED]) == n
    assert len(msgs[TOPIC_TRUE_COP]) == n
    assert meta['message_count'] == sum(len(v) for v in msgs.values())

    assert cop_from_recorded_wrenches(msgs) == (pytest.approx(0.0, abs=1e-12), n)
    # An unimpaired sim: its truth is eq. (18) of the very forces it published, sample by
    # sample (same stamps), and the metrics' true columns equal the cells'.
    assert cop_from_recorded_wrenches(msgs, topic=TOPIC_TRUE_COP) == (
        pytest.approx(0.0, abs=1e-12), n)
    assert m['true']['max_settling_time_s'] == m['max_settling_time_s']

    # Every sensor message of one sample carries the same stamp as the joint states.

    def stamp(msg):
        return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    js_stamps = [stamp(j) for j in msgs[TOPIC_JOINT_STATES]]
    assert js_stamps == sorted(js_stamps)
    for c in CORNER_NAMES:
        assert sorted(stamp(w) for w in msgs[TOPIC_FOOT_FORCES[c]]) == js_stamps
    assert all(np.isfinite(cmd.data).all() for cmd in msgs[TOPIC_COMMANDS])


def test_bag_metadata_is_what_rosbag2_writes(paper):
    # As rosbag2 on Jazzy writes it (rosbag2_storage_mcap, rosbag2_cpp): the distro in
    # ros_distro, the type hash in every MCAP channel's metadata (topic_type_hash, equal to the
    # metadata.yaml's type_description_hash), and one offered QoS profile per publisher.
    from mcap.reader import make_reader
    out, _, _ = paper
    bag = out / 'bag'
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['ros_distro'] == 'jazzy'
    topics = {t['topic_metadata']['name']: t['topic_metadata']
              for t in meta['topics_with_message_count']}
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        summary = make_reader(f).get_summary()
    channels = {c.topic: c.metadata for c in summary.channels.values()}
    assert set(channels) == set(topics)
    for topic, md in channels.items():
        assert md['topic_type_hash'].startswith('RIHS01_')
        assert md['topic_type_hash'] == topics[topic]['type_description_hash']
    embedded = [m for m in make_reader(open(next(bag.glob('*.mcap')), 'rb')).iter_metadata()]
    assert 'ros_distro: jazzy' in embedded[0].metadata['serialized_metadata']

    def offered(topic):
        return topics[topic]['offered_qos_profiles']     # version 9: a list of profiles
    # One publisher each (the sim; the trajectory); /diagnostics: those up when the recorder
    # took its first message there - the recorder itself, the controller if it was up (`run`
    # starts it once the graph shows the recorder), the sim if it was (it starts last).
    assert len(offered(TOPIC_JOINT_STATES)) == 1
    # What discovery tells of a publisher (rosbag2 records the same): its reliability and
    # durability; history and depth are not announced (unknown, 0).
    assert offered(TOPIC_JOINT_STATES)[0]['reliability'] == 'reliable'
    assert offered(TOPIC_JOINT_STATES)[0]['durability'] == 'volatile'
    assert len(offered('/cop/desired')) == 1
    assert 1 <= len(offered('/diagnostics')) <= 3


def test_external_force_biases_phi_against_it(paper, paper_fx):
    # Fig. 4: with F_x = 0.1 M g to the left, the CoP tracks the same, phi shifts to the right.
    _, m0, _ = paper
    _, m1, _ = paper_fx
    preset = yaml.safe_load((ROOT / 'config' / 'fx_0.1Mg.yaml').read_text())
    assert preset['cop_balance_sim']['ros__parameters']['external_force_x'] == \
        pytest.approx(0.1 * M_G)
    assert_targets(m1)
    assert (ROOT / 'out' / 'fx_report' / 'metrics.json').is_file()
    assert m1['phi_left_plateau'] < m0['phi_left_plateau'] - 0.02
    assert m1['phi_right_plateau'] < m0['phi_right_plateau'] - 0.02


def test_another_schedule_meets_targets(tmp_path_factory):
    # Other steps of P_d than the paper's (the disturbances: test_compare.py's runs).
    _, m, _ = run(tmp_path_factory, 'schedule', {'cop_balance_trajectory': {'ros__parameters': {
        'schedule_times': [0.0, 0.5, 2.0, 3.5], 'schedule_positions': [0.0, -0.06, 0.03, 0.0]}}},
        duration=5.0)
    assert_targets(m)


def test_bad_params_file_is_a_clear_error(tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'cop_balance_tools.cli', 'run', '--out',
                           str(tmp_path), '--params-file', str(tmp_path / 'missing.yaml')],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert 'missing.yaml' in proc.stderr and 'Traceback' not in proc.stderr


def test_realtime_run_starts_at_once_and_meets_targets(paper):
    # The sim in real time (config/realtime.yaml): it streams once controller and recorder have
    # matched it, holds the posture until the first command, and the controller commands from
    # the first samples on (a sim discovered late would stream into nothing while the robot,
    # unpowered, collapsed). docs/realtime.md's command, as written.
    out, m, stdout = run_result(
        run_documented('--out out/realtime --params-file config/realtime.yaml'), 'out/realtime')
    log = (out / 'logs' / 'cop_balance_sim.log').read_text()
    assert 'holding the initial posture until the first command' in log
    assert 'first command: hold released' in log
    # The preset's real-time scheduling: what each loop got (as root here), or its warning.
    import os
    for node in ('cop_balance_sim', 'cop_balance_controller'):
        text = (out / 'logs' / f'{node}.log').read_text()
        if os.geteuid() == 0:
            assert 'SCHED_FIFO priority 50' in text and 'memory locked' in text, node
            # The threads that hand the loop its messages too (realtime.py), named.
            assert re.search(r'SCHED_FIFO priority 50 for the middleware reception threads '
                             r'too: dds\.(shm|udp)\.\d+', text), node
            if os.cpu_count() >= 2:
                assert 'CPU affinity: core 1' in text, node
        else:
            assert 'Could not get SCHED_FIFO priority 50' in text, node
    msgs, _ = read_independently(out / 'bag')
    stamp = [c.header.stamp.sec + c.header.stamp.nanosec * 1e-9
             for c in msgs['/cop_balance_controller/state']]
    assert stamp[0] < 0.05, stamp[0]           # the controller's first sample [s of sim time]
    assert 'deadline misses' in stdout
    rt = m['realtime']
    assert rt['commanded_steps'] >= 9000
    # Keeping 1 kHz deadlines needs a machine on which the loop through the nodes runs at
    # least as fast as real time when nothing waits for the clock: the paper run's lockstep
    # rate (make demo, same nodes and recording) says whether this one does. Where it does
    # not, the deadlines cannot be kept by any scheduling, and the targets are NOT checked.
    # The rule is the machine's, measured before this run and apart from it: not this run's
    # outcome (a skip on a bad outcome would hide a real failure on any slow machine).
    factor = paper[1]['loop']['real_time_factor']
    joint_states = len(msgs[TOPIC_JOINT_STATES])
    figures = (f'lockstep {factor:.2f} x real time; misses {rt["miss_rate"] * 100:.1f} %, '
               f'latency p99 {rt.get("latency_p99_ms")} ms; fell: {m["fell"]}; '
               f'{joint_states} joint states; controller {m.get("controller_samples")}')
    if factor < 1.0:
        import warnings
        message = (f'real-time targets NOT checked: this machine runs the lockstep loop slower '
                   f'than 1 kHz ({figures})')
        warnings.warn(message)
        pytest.skip(message)
    assert joint_states >= 10000 - 1, figures
    assert rt['miss_rate'] < 0.5, figures
    assert_targets(m, figures)
