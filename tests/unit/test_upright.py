"""The upright posture control of section 2: backend physics, the core law (4)/(17), the
theorem's characteristic polynomial, convergence under external forces, and the conditions
table (predicted vs simulated)."""

import math

import numpy as np
import pytest

from cop_balance_controller.cop_feedback import INVALID_INPUT, LOW_LOAD, OK
from cop_balance_controller.model import upright_characteristic_polynomial, upright_conditions
from cop_balance_controller.upright import (cop_heel_toe, load_amplitude, theta_f, upright_gains,
                                            UprightController)
from cop_balance_sim.upright_backend import UprightBackend, UprightConfig

from robots import UPRIGHT, upright_params

# The shipped upright robot, from its description.
M, m, g, L, I, l = UPRIGHT.M, UPRIGHT.m, 9.81, UPRIGHT.L, UPRIGHT.I, UPRIGHT.l
KP, KD, KF = 35.5635, 6.62492, 0.134828   # config/upright.yaml


def test_backend_weight_and_heel_toe_moment_eqs_10_11():
    b = UprightBackend(UprightConfig())
    try:
        o = b.observe()
        # At rest F_H + F_T = (M + m) g, split evenly (theta = 0).
        assert b.total_mass == pytest.approx(M + m)
        assert sum(o.F) == pytest.approx((M + m) * g, rel=0.005)
        assert o.F[0] == pytest.approx(o.F[1], rel=0.01)
        # Eqs. (10)-(11): F_H - F_T = tau / l for the static foot (ankle at zero height, so
        # horizontal forces at the ankle have no moment): 0.5 N m -> 8.333 N, -0.8 -> -13.33 N.
        for tau in (0.5, -0.8):
            o = b.step([tau])
            assert o.F[0] - o.F[1] == pytest.approx(tau / l, rel=0.01)
        with pytest.raises(ValueError):
            b.step([1.0, 2.0])
        with pytest.raises(ValueError):
            b.set_ground_slope(0.05)
    finally:
        b.close()


def test_law_4_and_17_hand_example():
    c = UprightController(upright_params(kp=KP, kd=KD, kf=KF))
    # theta = 0.01, theta_dot = 0.1, F_H = 30, F_T = 20, P_d = 0, dt = 1 ms, tau_f = 0:
    # tau_f = (30 - 20) * 0.001 = 0.01 N s;
    # tau = -6.62492 * 0.1 + 35.5635 * (0 - 0.01) + 0.134828 * 0.01 = -1.01677872 N m (eq. 4);
    # P_CoP = 0.06 (20 - 30) / 50 = -0.012 m (eq. 14).
    r = c.step(0.001, [0.01], [0.1], [30.0, 20.0], 0.0)
    assert r.status == OK
    assert r.tau[0] == pytest.approx(-1.01677872, rel=1e-9)
    assert r.P_cop == pytest.approx(-0.012)
    assert c.integral == pytest.approx(0.01)
    # Eq. (17): with P_d = 0.01 m the target is F_H - F_T = -P_d F_all / l = -8.333 N, so the
    # integrand is 10 + 8.333 = 18.333 N: tau_f grows by 0.018333 N s.
    c.reset(0.0)
    c.step(0.001, [0.01], [0.1], [30.0, 20.0], 0.01)
    assert c.integral == pytest.approx(0.001 * (10.0 + 0.01 * 50.0 / l))
    assert cop_heel_toe(30.0, 20.0, l) == pytest.approx((-0.012, 50.0))


def test_upright_core_safety():
    c = UprightController(upright_params(kp=KP, kd=KD, kf=KF, ankle_effort_limit=1.0))
    c.reset(0.5)
    for q, q_dot, F in (([math.nan], [0.0], [20.0, 20.0]), ([0.0], [math.inf], [20.0, 20.0]),
                        ([0.0], [0.0], [-1.01, 20.0]), ([0.0], [0.0], [1e9, 20.0]),
                        ([0.0, 0.0], [0.0], [20.0, 20.0])):
        r = c.step(0.001, q, q_dot, F, 0.0)
        assert r.status == INVALID_INPUT and r.tau == (0.0,) and c.integral == 0.5
    # A tared cell's offset and noise below 0 (down to min_corner_force, -1 N) is a reading.
    assert c.step(0.001, [0.0], [0.0], [-0.5, 40.0], 0.0).status == OK
    c.reset(0.5)
    # Low load (4 N < 5 N): damping only, -K_d theta_dot = -6.62492 * 0.1; integral frozen.
    r = c.step(0.001, [0.0], [0.1], [2.0, 2.0], 0.0)
    assert r.status == LOW_LOAD and r.tau[0] == pytest.approx(-0.662492) and c.integral == 0.5
    # Saturated (limit 1 N m) and the error pushing further: the integral is held.
    r = c.step(0.001, [-0.2], [0.0], [30.0, 20.0], 0.0)
    assert r.tau == (1.0,) and r.clipped and c.integral == 0.5
    # Bumpless restart: the next step reproduces the measured torque (+ one step of K_f e dt).
    c2 = UprightController(upright_params(kp=KP, kd=KD, kf=KF))
    c2.restart_from([0.02], [0.05], [0.7])
    r = c2.step(1e-12, [0.02], [0.05], [25.0, 25.0], 0.0)
    assert r.tau[0] == pytest.approx(0.7, abs=1e-9)


def test_characteristic_polynomial_from_the_linearized_loop():
    # Linearize (9) and (12) about (13) with x = (d theta, d theta_dot, d tau_f):
    #   I dtheta_dd = A L dtheta - K_d dtheta_dot - K_p dtheta + K_f dtau_f   (sin' = cos 0 = 1)
    #   l dtau_f_dot = -K_d dtheta_dot - K_p dtheta + K_f dtau_f
    # so x_dot = Acl x with Acl = [[0, 1, 0], [(A L - K_p)/I, -K_d/I, K_f/I],
    # [-K_p/l, -K_d/l, K_f/l]]. det(sI - Acl) times I l expands to
    #   I l s^3 + (l K_d - I K_f) s^2 + l (K_p - A L) s + A L K_f
    # (the K_d K_f s terms cancel, and K_f K_p - K_f (K_p - A L) = A L K_f). Checked here
    # against np.poly of Acl, and Acl itself against finite differences of the nonlinear
    # right-hand side of (9), (12) at the equilibrium, for random gains (fixed seed).
    rng = np.random.default_rng(20030)
    for _ in range(20):
        kp, kd, kf = rng.uniform(5, 60), rng.uniform(0.5, 10), rng.uniform(0.01, 1.0)
        F_x, F_y = rng.uniform(-0.1, 0.1) * M * g, rng.uniform(-0.2, 0.2) * M * g
        A = load_amplitude(M, g, F_x, F_y)
        th_f = theta_f(M, g, F_x, F_y)
        theta_d = 0.0
        tau_f_eq = kp / kf * (th_f - theta_d)              # eq. (13)

        def f(x):
            th, th_dot, tf = x
            tau = -kd * th_dot + kp * (theta_d - th) + kf * tf           # eq. (4)
            return np.array([th_dot,
                             (M * g * L * math.sin(th) + F_x * L * math.cos(th)
                              - F_y * L * math.sin(th) + tau) / I,      # eq. (1)
                             tau / l])                                   # eq. (12)
        x0 = np.array([th_f, 0.0, tau_f_eq])
        assert np.allclose(f(x0), 0.0, atol=1e-9)
        h = 1e-6
        J = np.column_stack([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in np.eye(3)])
        Acl = np.array([[0, 1, 0], [(A * L - kp) / I, -kd / I, kf / I],
                        [-kp / l, -kd / l, kf / l]])
        np.testing.assert_allclose(J, Acl, rtol=1e-6, atol=1e-6)
        coeffs = upright_characteristic_polynomial(A, L, I, l, kp, kd, kf)
        np.testing.assert_allclose(np.poly(Acl) * I * l, coeffs, rtol=1e-9, atol=1e-9)


def test_design_gains_place_a_triple_pole_and_satisfy_the_theorem():
    kp, kd, kf = upright_gains(I, L, l, M * g, 4.0)
    assert (kp, kd, kf) == pytest.approx((KP, KD, KF), rel=1e-5)
    roots = np.roots(upright_characteristic_polynomial(M * g, L, I, l, kp, kd, kf))
    np.testing.assert_allclose(np.sort(roots.real), [-4.0] * 3, atol=1e-3)
    assert all(upright_conditions(M * g, L, I, l, kp, kd, kf).values())
    # eq. (3) by hand: F_x = 0.1 M g, F_y = 0: tan(theta_f) = -0.1 -> -0.0996687 rad.
    assert theta_f(M, g, 0.1 * M * g, 0.0) == pytest.approx(-0.0996687, abs=1e-7)


@pytest.mark.parametrize('fx,fy', [(0.1, 0.0), (-0.1, 0.2), (0.1, -0.2), (0.0, 0.2),
                                   (-0.1, -0.2)])
def test_converges_to_theta_f_with_equal_heel_and_toe(fx, fy):
    # Targets of the issue: F_H = F_T within 0.5 % of the load, theta = theta_f (eq. 3)
    # within 1e-3 rad, for |F_x| <= 0.1 M g and |F_y| <= 0.2 M g. Gains inside (5)-(7) for the
    # largest A = M g sqrt(1.2^2 + 0.1^2) too: checked first.
    F_x, F_y = fx * M * g, fy * M * g
    A = load_amplitude(M, g, F_x, F_y)
    assert all(upright_conditions(A, L, I, l, KP, KD, KF).values())
    b = UprightBackend(UprightConfig())
    try:
        b.set_external_force(F_x, F_y)
        c = UprightController(upright_params(kp=KP, kd=KD, kf=KF, integral_limit=50.0))
        o = b.observe()
        c.restart_from(o.q, o.q_dot, o.effort)
        for _ in range(8000):
            o = b.step(c.step(0.001, o.q, o.q_dot, o.F, 0.0).tau)
    finally:
        b.close()
    F_H, F_T = o.F
    assert abs(F_H - F_T) <= 0.005 * (F_H + F_T)
    assert o.q[0] == pytest.approx(theta_f(M, g, F_x, F_y), abs=1e-3)
    # The load is what the ground carries: (M + m) g - F_y.
    assert F_H + F_T == pytest.approx((M + m) * g - F_y, rel=0.01)
