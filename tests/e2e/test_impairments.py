"""Real sensors and actuators through the nodes: the seeded noise repeats in the recorded bags,
and the realistic preset meets the paper's targets through the nodes (the pure parts:
tests/unit/test_impairment_models.py)."""

import math

import numpy as np
import pytest


COMMANDER = '''
import sys
import rclpy
from rclpy.node import Node
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from cop_balance_msgs_py import CORNER_NAMES
from cop_balance_msgs_py.qos import COMMAND_QOS, SENSOR_QOS
rclpy.init()
node = Node('zero_commander')
pub = node.create_publisher(Float64MultiArray, 'effort_controller/commands', COMMAND_QOS)
count = [0]
def answer(_):
    count[0] += 1
    pub.publish(Float64MultiArray(data=[0.0] * 4))
node.create_subscription(JointState, 'joint_states', answer, SENSOR_QOS)
for c in CORNER_NAMES:
    node.create_subscription(WrenchStamped, 'foot_forces/' + c, lambda _: None, SENSOR_QOS)
while rclpy.ok() and count[0] < int(sys.argv[1]):
    rclpy.spin_once(node, timeout_sec=0.1)
pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
'''


def _noisy_bag(tmp_path, name: str, seed: int):
    """The sim with load-cell noise in lockstep, answered with zero effort 500 times by a
    commander, recorded by the recorder node: the bag's sensor messages (raw CDR)."""
    import subprocess
    import sys
    from cop_balance_msgs_py import CORNER_NAMES
    from cop_balance_tools.bags.bag import read_messages
    from fault_tools import node_process, stop
    bag = tmp_path / name
    topics = ['/joint_states'] + [f'/foot_forces/{c}' for c in CORNER_NAMES]
    rec = node_process('cop_balance_tools.nodes.recorder_node', f'bag_path:={bag}',
                       f'topics:={topics!r}', 'use_sim_time:=false')
    cmd = subprocess.Popen([sys.executable, '-c', COMMANDER, '500'])
    sim = node_process('cop_balance_sim.sim_node', 'min_subscribers:=2',
                       'load_cell_noise_std:=0.2', f'noise_seed:={seed}',
                       'encoder_resolution:=0.0003835', 'velocity_source:=finite_difference')
    try:
        assert cmd.wait(timeout=120) == 0
    finally:
        stop(sim)
        stop(rec, timeout=60)
    out = {}
    for topic, _, _, data in read_messages(bag, topics):
        out.setdefault(topic, []).append(data)
    assert len(out['/joint_states']) >= 500
    return out


def test_same_seed_same_bag(tmp_path):
    # Lockstep with a fixed command is deterministic; the noise is seeded: the same seed
    # gives the same recorded sensor streams byte for byte, another seed other forces.
    a = _noisy_bag(tmp_path, 'a', 5)
    b = _noisy_bag(tmp_path, 'b', 5)
    c = _noisy_bag(tmp_path, 'c', 6)
    n = min(len(a['/joint_states']), len(b['/joint_states']), len(c['/joint_states']))
    for topic in a:
        assert a[topic][:n] == b[topic][:n], topic
    assert a['/foot_forces/right_outer'][:n] != c['/foot_forces/right_outer'][:n]


def test_realistic_preset_meets_the_paper_targets_through_the_nodes():
    # The documented command (docs/sensors.md); the targets of the preset
    # (config/realistic.yaml): settle to 2 mm within 1.0 s after each change, stationary error
    # <= 1.0 mm against the CoP the controller measured from the cells, no edge unloaded.
    import json
    from pathlib import Path
    import yaml
    from cop_balance_tools.reports.analysis import load_series
    from doc_pages import run_documented
    root = Path(__file__).resolve().parents[2]
    preset = yaml.safe_load((root / 'config' / 'realistic.yaml').read_text())
    sim = preset['cop_balance_sim']['ros__parameters']
    stdout = ''.join(run_documented('--out out/realistic --params-file').values())
    out = root / 'out' / 'realistic'
    m = json.loads((out / 'metrics.json').read_text())
    assert m['desired_changes'] == 3 and not m['fell'] and not m['edge_lifted']
    # Graded on the recorded cells' CoP (eq. 18, 20 ms mean), not the controller's estimate.
    assert m['cop_source'].startswith('load cells') and m['cop_smoothing_s'] == 0.02
    assert m['max_settling_time_s'] <= 1.0
    assert m['max_tail_mean_abs_error_mm'] <= 0.5
    # The sim's truth: the stationary error is what the cells' bias and scale imply (a
    # controller that sees only them cannot do better), within 0.5 mm; the true CoP settles
    # into +/-2 mm of P_d within 1.0 s too (the preset's cells imply 0.89 mm:
    # bench/cell_errors.py).
    t = m['true']
    assert t['max_tail_mean_abs_error_mm'] <= t['bias_implied_offset_mm'] + 0.5
    assert t['max_settling_time_s'] <= 1.0 and t['all_settled_within_1s']
    assert 'true CoP (sim)' in stdout and "the cells' bias and scale imply" in stdout
    # docs/sensors.md's figures of this run, within the run-to-run spread on 2 cores.
    import re
    from doc_pages import doc_text
    text = doc_text()
    claim = re.search(r"Through the nodes \(the command above, [\d-]+\): the cells' CoP settles "
                      r"to 2 mm in ([\d.]+) / ([\d.]+) / ([\d.]+) s, stationary error <= "
                      r"([\d.]+) mm, smallest edge load ([\d.]+) N; the true CoP's stationary "
                      r"error is ([\d.]+) mm against ([\d.]+) mm implied by the preset's "
                      r"cells, and it settles to 2 mm in ([\d.]+) / ([\d.]+) / ([\d.]+) s",
                      text)
    assert claim, 'docs: the realistic preset\'s figures are not where this test looks'
    settles = [g['settling_time_s'] for g in m['segments'] if g['is_change']]
    for said, got in zip(claim.groups()[:3], settles):
        assert float(said) == pytest.approx(got, abs=0.05)
    assert float(claim.group(4)) == pytest.approx(m['max_tail_mean_abs_error_mm'], abs=0.15)
    assert float(claim.group(5)) == pytest.approx(m['min_edge_force_N'], abs=0.5)
    assert float(claim.group(6)) == pytest.approx(t['max_tail_mean_abs_error_mm'], abs=0.15)
    assert float(claim.group(7)) == pytest.approx(t['bias_implied_offset_mm'], abs=0.1)
    true_settles = [g['settling_time_s'] for g in t['segments'] if g['is_change']]
    for said, got in zip(claim.groups()[7:], true_settles):
        assert float(said) == pytest.approx(got, abs=0.05)
    # The run was impaired as the file says: the recorded angles are whole encoder counts and
    # the standing cells are noisy.
    s = load_series(out / 'bag')
    rest = s['F'][(s['t_force'] > 0.1) & (s['t_force'] < 0.5)]
    assert np.std(np.diff(rest, axis=0)) > 0.5 * math.sqrt(2) * sim['load_cell_noise_std']
    from cop_balance_tools.bags.bag import read_decoded
    joints = read_decoded(out / 'bag', ['/joint_states'])['/joint_states']
    q = np.array([msg.position for _, msg in joints[:500]])
    counts = q / sim['encoder_resolution']
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
