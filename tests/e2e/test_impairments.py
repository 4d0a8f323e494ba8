"""Real sensors and actuators in the sim (cop_balance_sim.impairments), the law's filters, and
the linear loop with delays and lag (margins) against the simulation."""

import math

import numpy as np
import pytest

from cop_balance_controller.cop_feedback import CopBalanceController
from cop_balance_controller.law import LowPass
from cop_balance_controller.model import (closed_loop_poles, linearize, loop_poles,
                                          LoopDynamics, margins, stability_limit)
from cop_balance_sim.backend import PybulletBackend, SimConfig
from cop_balance_sim.impairments import Actuators, ImpairmentConfig, Sensors

from robots import controller_params, MODEL

DT = 0.001
KP, KD, KF = 81.89, 14.59, 787.5       # config/cop_balance.yaml


def standing(config: ImpairmentConfig, n: int = 2000):
    """(true, measured) observations of the robot standing with zero effort."""
    b = PybulletBackend(SimConfig())
    s = Sensors(config, DT, 4)
    out = []
    try:
        for _ in range(n):
            o = b.step([0.0] * 4)
            out.append((o, s.measure(o)))
    finally:
        b.close()
    return out


def test_noise_and_bias_measured_from_a_standing_run():
    bias = (0.2, -0.1, 0.05, -0.3)
    runs = standing(ImpairmentConfig(load_cell_noise_std=0.05, load_cell_bias=bias,
                                     noise_seed=3))
    d = np.array([np.subtract(m.F, t.F) for t, m in runs])
    np.testing.assert_allclose(d.mean(axis=0), bias, atol=0.005)   # 4 sigma of 2000 samples
    np.testing.assert_allclose(d.std(axis=0), 0.05, rtol=0.05)


def test_scale_error_and_quantization():
    runs = standing(ImpairmentConfig(load_cell_scale_error=(0.02, 0.0, -0.01, 0.0)), 200)
    for t, m in runs:
        np.testing.assert_allclose(m.F, np.multiply(t.F, (1.02, 1.0, 0.99, 1.0)), rtol=1e-12)
    step_F, step_q = 0.05, 2 * math.pi / 4096
    for t, m in standing(ImpairmentConfig(load_cell_resolution=step_F,
                                          encoder_resolution=step_q), 200):
        assert np.allclose(np.round(np.divide(m.F, step_F)) * step_F, m.F, atol=1e-12)
        assert np.allclose(np.round(np.divide(m.q, step_q)) * step_q, m.q, atol=1e-12)
        assert np.max(np.abs(np.subtract(m.q, t.q))) <= step_q / 2 + 1e-12


def test_sensor_delay_in_whole_steps():
    runs = standing(ImpairmentConfig(sensor_delay=0.0052), 300)     # 5 steps
    true = [t.F for t, _ in runs]
    for k in range(5, 300):
        assert runs[k][1].F == true[k - 5]
        assert runs[k][1].t == runs[k][0].t          # stamped when read


def test_finite_difference_velocity_of_the_quantized_angles():
    step_q = 2 * math.pi / 16384
    runs = standing(ImpairmentConfig(encoder_resolution=step_q,
                                     velocity_source='finite_difference'), 300)
    for (_, a), (_, b) in zip(runs, runs[1:]):
        np.testing.assert_allclose(b.q_dot, np.subtract(b.q, a.q) / DT, atol=1e-9)


def test_load_cell_bandwidth_is_a_first_order_lag():
    # A force step through the cell: 1 - exp(-2 pi f t) after t (63 % at the time constant).
    f = 20.0
    s = Sensors(ImpairmentConfig(load_cell_bandwidth_hz=f), DT, 4)
    s.forces((0.0,) * 4)
    tau = 1 / (2 * math.pi * f)
    n = int(round(tau / DT))
    for _ in range(n):
        y = s.forces((10.0,) * 4)
    assert y[0] == pytest.approx(10.0 * (1 - math.exp(-2 * math.pi * f * n * DT)), rel=1e-9)


def test_command_delay_and_actuator_lag():
    a = Actuators(ImpairmentConfig(command_delay=0.003), DT, 1)
    applied = [a.torque((float(k),))[0] for k in range(10)]
    assert applied == [0.0, 0.0, 0.0] + [float(k) for k in range(7)]
    T = 0.02
    a = Actuators(ImpairmentConfig(actuator_time_constant=T), DT, 1)
    y = [a.torque((1.0,))[0] for _ in range(20)]
    assert y[-1] == pytest.approx(1 - math.exp(-20 * DT / T), rel=1e-12)   # 63 % at T


def test_same_seed_same_noise():
    cfg = ImpairmentConfig(load_cell_noise_std=0.1, noise_seed=7)
    seq = [[Sensors(cfg, DT, 4).forces((10.0,) * 4) for _ in range(1)] for _ in range(2)]
    s1, s2 = Sensors(cfg, DT, 4), Sensors(cfg, DT, 4)
    s3 = Sensors(ImpairmentConfig(load_cell_noise_std=0.1, noise_seed=8), DT, 4)
    a = [s1.forces((10.0,) * 4) for _ in range(100)]
    assert a == [s2.forces((10.0,) * 4) for _ in range(100)]
    assert a != [s3.forces((10.0,) * 4) for _ in range(100)]
    assert seq[0] == seq[1]


def test_bad_impairments_are_refused():
    with pytest.raises(ValueError, match='velocity_source'):
        ImpairmentConfig(velocity_source='magic')
    with pytest.raises(ValueError, match='sensor_delay'):
        ImpairmentConfig(sensor_delay=-0.001)
    with pytest.raises(ValueError, match='one per load cell'):
        Sensors(ImpairmentConfig(load_cell_bias=(0.1, 0.2)), DT, 4)


def test_low_pass_filter_starts_and_restarts_without_a_jump():
    f = LowPass(10.0)
    assert f((3.0,), DT) == (3.0,)                  # starts at its first input
    y = f((4.0,), DT)[0]
    assert y == pytest.approx(3.0 + (1 - math.exp(-2 * math.pi * 10 * DT)), rel=1e-12)
    f.reset()
    assert f((-1.0,), DT) == (-1.0,)
    assert LowPass(0.0)((5.0, 6.0), DT) == (5.0, 6.0)


def test_law_filters_restart_with_the_law():
    # A (re)start resets the filters: the first filtered sample is the sample itself.
    from robots import ROBOT
    c = CopBalanceController(controller_params(cop_filter_hz=20.0, velocity_filter_hz=10.0))
    q = ROBOT.initial_q
    c.restart_from(q, [0.0] * 4, [0.0] * 4)
    c.step(DT, q, [0.0] * 4, [10.0, 12.0, 12.0, 10.0], 0.0)
    assert c.force_filter.y == (10.0, 12.0, 12.0, 10.0)
    c.step(DT, q, [0.0] * 4, [20.0, 12.0, 12.0, 10.0], 0.0)
    assert 10.0 < c.force_filter.y[0] < 20.0
    c.restart_from(q, [0.0] * 4, [0.0] * 4)
    assert c.force_filter.y is None and c.rate_filter.y is None


def test_loop_without_delays_is_the_paper_loop():
    lin = linearize(MODEL, 0.0)
    a = sorted(loop_poles(lin, KP, KD, KF, LoopDynamics()), key=lambda z: (z.real, z.imag))
    b = sorted(closed_loop_poles(lin, KP, KD, KF), key=lambda z: (z.real, z.imag))
    np.testing.assert_allclose(a, b, atol=1e-9)


def test_delay_margin_is_the_pade_stability_limit():
    # Two ways to the same limit: PM / w_c of the exact-delay frequency response, and the
    # bisection on the Pade closed-loop poles.
    lin = linearize(MODEL, 0.0)
    dyn = LoopDynamics(dt=DT, cop_filter_hz=30.0)
    m = margins(lin, KP, KD, KF, dyn)
    extra = stability_limit(lin, KP, KD, KF, dyn, 'sensor_delay')
    assert m['delay_margin_s'] == pytest.approx(extra, rel=0.02)
    assert 0.0 < m['phase_margin_deg'] < 180.0


def _sim_unstable(**imp) -> bool:
    """6 s of the core on pybullet with these impairments and a P_d step of 20 mm: does the
    loop go unstable (a fall, or an error still above 5 mm at the end)?"""
    cfg = ImpairmentConfig(**imp)
    b = PybulletBackend(SimConfig())
    s, a = Sensors(cfg, DT, 4), Actuators(cfg, DT, 4)
    c = CopBalanceController(controller_params())
    o, err = s.measure(b.observe()), []
    try:
        for k in range(6000):
            r = c.step(DT, o.q, o.q_dot, o.F, 0.02 if k >= 500 else 0.0)
            true = b.step(a.torque(r.tau))
            if sum(true.F) < 5.0:
                return True
            o = s.measure(true)
            err.append(abs(r.P_cop - 0.02) if math.isfinite(r.P_cop) else 1.0)
    finally:
        b.close()
    return max(err[-1000:]) > 0.005


@pytest.mark.parametrize('field', ['sensor_delay', 'actuator_time_constant'])
def test_linear_stability_limit_holds_in_the_simulation_within_20_percent(field):
    lin = linearize(MODEL, 0.0)
    limit = stability_limit(lin, KP, KD, KF, LoopDynamics(dt=DT), field)
    assert not _sim_unstable(**{field: 0.8 * limit})
    assert _sim_unstable(**{field: 1.2 * limit})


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
