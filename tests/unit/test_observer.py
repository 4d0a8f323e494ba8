"""The sway observer (cop_feedback.SwayObserver) and its place in the linear loop check
(model.observer_law_parts): the algebra against direct evaluation, the separation principle,
and what it is for - a smooth rate from quantized angles - on a simulated linear plant."""

import math

import numpy as np
import pytest

from cop_balance_controller import model as mdl
from cop_balance_controller.cop_feedback import CopBalanceController, observer_model, SwayObserver
from cop_balance_controller.plants import Hardware, PLANTS
from cop_balance_msgs_py import JOINT_OFFSET, JOINT_SIGN

from robots import controller_params, MODEL, ROBOT

PLANT = PLANTS['double_support']
KP, KD, KF = 65.44, 11.576, 527.6      # config/realistic.yaml


def lin0():
    return PLANT.loop_model(PLANT.reduced_model(ROBOT), 0.0)


def test_transfer_numerator_is_c_adj_b():
    """_transfer's det(sI - A + b c^T) identity against c^T (sI - A)^-1 b evaluated at points."""
    rng = np.random.default_rng(3)
    A, b, c = rng.normal(size=(4, 4)), rng.normal(size=4), rng.normal(size=4)
    num, den = mdl._transfer(A, b, c), np.poly(A)
    for s in (0.3 + 1j, -2.0, 5j, 11.0 - 4j):
        direct = c @ np.linalg.solve(s * np.eye(4) - A, b)
        assert np.polyval(num, s) / np.polyval(den, s) == pytest.approx(direct, rel=1e-9)


def test_observer_error_poles_are_the_triple_pole():
    M, dG = observer_model(MODEL)
    obs = SwayObserver(M, dG, 15.0)
    A = np.array([[-obs.l1, 1.0, 0.0], [-dG / M - obs.l2, 0.0, 1.0 / M], [-obs.l3, 0.0, 0.0]])
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A).real), [-15.0] * 3, atol=0.05)


def test_separation_principle_without_delays():
    """The model exact, no delays: the loop's poles are the law's (closed_loop_poles) and the
    observer's triple pole."""
    lin = lin0()
    with_obs = mdl.loop_poles(lin, KP, KD, KF, mdl.LoopDynamics(observer_pole=20.0))
    expected = np.concatenate([mdl.closed_loop_poles(lin, KP, KD, KF), [-20.0] * 3])
    assert np.sort_complex(with_obs) == pytest.approx(np.sort_complex(expected), abs=0.02)


def test_loop_check_with_the_observer_predicts_the_simulated_delay_limit():
    """The linear check with the observer (and the preset's CoP filter, command delay and lag)
    puts the sensor-delay limit at about 25 ms. The simulated robot (headless loop, sensors ideal
    but for the delay; measured once: decaying at 18 ms, growing at 25 ms, falling at 30 ms)
    agrees within 20 %: it balances at 0.6 of the limit and does not at 1.2 of it."""
    from cop_balance_tools.runs.headless import run_metrics
    values = {'kp': KP, 'kd': KD, 'kf': KF, 'cop_filter_hz': 6.0, 'observer_pole': 15.0,
              'sensor_delay': 0.0, 'command_delay': 0.002, 'actuator_time_constant': 0.005,
              'nominal_rate_hz': 1000.0}
    limit = PLANT.limits(controller_params(**values), Hardware.of(values),
                         ROBOT)['sensor_delay']
    assert 0.015 < limit < 0.04

    def run(delay):
        ctrl = {k: values[k] for k in ('kp', 'kd', 'kf', 'cop_filter_hz', 'observer_pole')}
        return run_metrics([], 6.0, {
            'cop_balance_sim': {'sensor_delay': round(delay, 3), 'command_delay': 0.002,
                                'actuator_time_constant': 0.005},
            'cop_balance_controller': {**ctrl, 'velocity_filter_hz': 0.0,
                                       'ankle_mode': 'free'}})
    below, above = run(0.6 * limit), run(1.2 * limit)
    assert not below['fell'] and below['max_tail_mean_abs_error_mm'] < 0.5, below
    assert above['fell'] or above['max_tail_mean_abs_error_mm'] > 2.0, above


def simulate(obs_pole, steps=3000, dt=0.001, bits=14):
    """The linear reduced model under a law (26)-like torque, its phi measured as the half
    difference of two angles quantized to ``bits`` a turn; returns the rms rate error of the
    observer and of the finite difference of the counts through a 6 Hz low-pass."""
    M, dG = observer_model(MODEL)
    q = 2 * math.pi / 2 ** bits
    obs = SwayObserver(M, dG, obs_pole)
    phi, rate, lp, prev = 0.02, 0.0, 0.0, None
    a_lp = 1 - math.exp(-2 * math.pi * 6.0 * dt)
    err_obs, err_fd = [], []
    u = 0.0
    for k in range(steps):
        theta_RA, theta_LA = 0.05 + phi, 0.05 - phi
        meas = 0.5 * (round(theta_RA / q) * q - round(theta_LA / q) * q)
        est_phi, est_rate = obs.update(dt, meas, u)
        fd = 0.0 if prev is None else (meas - prev) / dt
        prev = meas
        lp += a_lp * (fd - lp)
        if k > 500:
            err_obs.append(est_rate - rate)
            err_fd.append(lp - rate)
        u = -KP * phi - KD * rate + 0.3 * math.sin(2 * math.pi * 1.0 * k * dt)
        acc = (u - dG * phi) / M
        phi += dt * rate
        rate += dt * acc
    return float(np.sqrt(np.mean(np.square(err_obs)))), float(np.sqrt(np.mean(np.square(err_fd))))


def test_observer_rate_is_smoother_than_the_filtered_finite_difference():
    obs, fd = simulate(15.0)
    # Measured here: about 2e-3 rad/s against 1.3e-2 rad/s (the 6 Hz filter's lag and the
    # counts' noise); the bound leaves a factor 2.
    assert obs < 0.5 * fd
    assert obs < 0.01


def test_observer_excludes_the_velocity_filter():
    with pytest.raises(ValueError, match='exclude each other'):
        controller_params(observer_pole=15.0, velocity_filter_hz=6.0)


def test_bumpless_restart_with_the_observer():
    """At rest under a measured torque the observer starts at rest and the law answers that
    torque: no jump at the (re)start."""
    p = controller_params(observer_pole=15.0, kp=KP, kd=KD, kf=KF, ankle_mode='free')
    law = CopBalanceController.for_model(p, MODEL)
    theta = mdl.configuration(MODEL, 0.05)
    q = [(t - o) / s for t, s, o in zip(theta, JOINT_SIGN, JOINT_OFFSET)]
    tau_q = [0.0, 1.2, -1.1, 0.0]
    law.restart_from(q, [0.0] * 4, tau_q)
    F = [12.0, 12.0, 12.0, 12.0]
    r = law.step(0.001, q, [0.0] * 4, F, 0.0)
    J = law.theta(q)
    from cop_balance_controller.cop_feedback import jacobian
    Jv = jacobian(J, p.L, p.l_B)
    tau_phi_measured = sum(Jv[i] * JOINT_SIGN[i] * tau_q[i] for i in range(4))
    assert r.coordinate_rate == pytest.approx(0.0, abs=1e-9)
    assert r.generalized_force == pytest.approx(tau_phi_measured, abs=1e-3)
