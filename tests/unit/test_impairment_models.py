"""Real sensors and actuators in the sim (cop_balance_sim.impairments), the law's filters, and
the linear loop with delays and lag (margins) against the simulation: the backend and the pure
parts, no ROS graph (the same impairments through the nodes: tests/e2e/test_impairments.py)."""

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
KP, KD, KF = 81.89, 14.59, 787.5       # the paper's gains (the declared defaults)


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
