"""Unit tests of the numpy core: eqs. (18), (19), (25), (26), (30)-(35)."""

import math

import numpy as np
import pytest

from cop_balance_controller import cop_feedback
from cop_balance_controller.cop_feedback import (ControllerParams, CopBalanceController,
                                                 INVALID_INPUT, LOW_LOAD, OK)
from cop_balance_controller.model import configuration
from cop_balance_msgs_py import JOINT_OFFSET, JOINT_SIGN

from robots import controller_params, MODEL, ROBOT


def params(**kw) -> ControllerParams:
    return controller_params(**kw)


def q_from_theta(theta):
    """Inverse of the contract mapping theta = sign * q + offset."""
    return [(t - o) / s for t, s, o in zip(theta, JOINT_SIGN, JOINT_OFFSET)]


def test_cop_eq18_hand_example():
    # x_f = 0.1, l_f = 0.03; corners at -0.13, -0.07, +0.07, +0.13 m.
    # P = (-10*0.13 - 20*0.07 + 30*0.07 + 40*0.13) / 100 = 4.6 / 100 = 0.046 m; F_all = 100 N.
    P, F_all = cop_feedback.cop_from_corners(10.0, 20.0, 30.0, 40.0, 0.1, 0.03)
    assert F_all == pytest.approx(100.0)
    assert P == pytest.approx(0.046, abs=1e-12)


def test_cop_eq18_limits():
    # Equal loads: CoP at the origin; all load on the left outer edge: CoP at x_f + l_f.
    assert cop_feedback.cop_from_corners(5, 5, 5, 5, 0.097, 0.03)[0] == \
        pytest.approx(0.0, abs=1e-15)
    assert cop_feedback.cop_from_corners(0, 0, 0, 7, 0.097, 0.03)[0] == pytest.approx(0.127)
    assert cop_feedback.cop_from_corners(7, 0, 0, 0, 0.097, 0.03)[0] == pytest.approx(-0.127)


def test_sway_eq25():
    # phi = (theta_RA - theta_LA) / 2 = (0.15 - 0.05) / 2 = 0.05.
    phi, phi_dot = cop_feedback.sway((0.15, 1.7, 1.5, 0.05), (0.4, 0.0, 0.0, -0.2))
    assert phi == pytest.approx(0.05)
    assert phi_dot == pytest.approx(0.3)


def test_jacobian_matches_notes_table_at_initial_posture():
    # Design notes section 3: numeric d(theta)/d(phi) at theta_RA = 0.05 is
    # [1, 1.21241, -1.21241, -1].
    J = cop_feedback.jacobian(MODEL.initial_theta(), MODEL.L, MODEL.l_B)
    assert J == pytest.approx([1.0, 1.21241, -1.21241, -1.0], abs=1e-5)


def test_jacobian_against_finite_differences_of_closed_chain():
    # Central differences (h = 1e-6) of the exact loop-closure configuration.
    rng = np.random.default_rng(1234)
    h = 1e-6
    for phi in rng.uniform(-0.35, 0.35, size=25):
        J_fd = (configuration(MODEL, phi + h) - configuration(MODEL, phi - h)) / (2 * h)
        J = cop_feedback.jacobian(configuration(MODEL, phi), MODEL.L, MODEL.l_B)
        np.testing.assert_allclose(J, J_fd, atol=2e-6)


def test_loop_closure_eq29_on_chain():
    rng = np.random.default_rng(7)
    for phi in rng.uniform(-0.35, 0.35, size=10):
        th = configuration(MODEL, phi)
        assert -th[0] + th[1] + th[2] - th[3] == pytest.approx(math.pi, abs=1e-12)
        assert 0.5 * (th[0] - th[3]) == pytest.approx(phi, abs=1e-12)


@pytest.mark.parametrize('mode', ['distribute', 'free'])
def test_virtual_work_eq34(mode):
    # J^T tau must reproduce tau_phi whenever no limit is active.
    rng = np.random.default_rng(42)
    for phi, tau_phi in zip(rng.uniform(-0.3, 0.3, 20), rng.uniform(-3.0, 3.0, 20)):
        J = cop_feedback.jacobian(configuration(MODEL, phi), MODEL.L, MODEL.l_B)
        tau, limited = cop_feedback.distribute(tau_phi, J, mode, 1e3, 1e3)
        assert not limited
        assert float(np.dot(J, tau)) == pytest.approx(tau_phi, abs=1e-12)
        if mode == 'free':
            assert tau[0] == 0.0 and tau[3] == 0.0


def test_distribute_is_minimum_norm_pinv():
    # Without active limits the result is (J^T)^* tau_phi of eq. (35) with p = 0.
    rng = np.random.default_rng(3)
    for phi, tau_phi in zip(rng.uniform(-0.3, 0.3, 10), rng.uniform(-3.0, 3.0, 10)):
        J = cop_feedback.jacobian(configuration(MODEL, phi), MODEL.L, MODEL.l_B)
        for mode in ('distribute', 'free'):
            tau, _ = cop_feedback.distribute(tau_phi, J, mode, 1e3, 1e3)
            ref, _ = cop_feedback.distribute_pinv(tau_phi, J, mode, 1e3, 1e3)
            np.testing.assert_allclose(tau, ref, atol=1e-12)


def test_ankle_limit_uses_null_space():
    # Ankle limit 0.01 N m, far below the minimum-norm ankle share of tau_phi = 2 N m
    # (2 * 1 / |J|^2 ~ 0.4 N m): the ankles are clipped, J^T tau still equals tau_phi.
    J = cop_feedback.jacobian(configuration(MODEL, 0.1), MODEL.L, MODEL.l_B)
    tau, limited = cop_feedback.distribute(2.0, J, 'distribute', 0.01, 0.02)
    assert limited
    assert abs(tau[0]) == pytest.approx(0.01) and abs(tau[3]) == pytest.approx(0.02)
    assert float(np.dot(J, tau)) == pytest.approx(2.0, abs=1e-12)
    ref, limited_ref = cop_feedback.distribute_pinv(2.0, J, 'distribute', 0.01, 0.02)
    assert limited_ref
    np.testing.assert_allclose(tau, ref, atol=1e-9)


def test_controller_ankle_torque_respects_foot_load():
    # Foot loads: right 10 + 10 = 20 N, left 2 + 2 = 4 N; limits margin * l_f * load =
    # 0.8 * 0.03 * 20 = 0.48 N m and 0.8 * 0.03 * 4 = 0.096 N m.
    c = CopBalanceController(params(kf=5000.0))
    q = q_from_theta(configuration(MODEL, 0.0))
    r = c.step(0.001, q, [0.0] * 4, [10.0, 10.0, 2.0, 2.0], 0.1)
    tau_theta = [t * s for t, s in zip(r.tau, JOINT_SIGN)]
    assert abs(tau_theta[0]) <= 0.48 + 1e-12
    assert abs(tau_theta[3]) <= 0.096 + 1e-12


def test_controller_step_hand_computed():
    # Symmetric posture (phi = 0, J = [1, 1.21241, -1.21241, -1]), loads 10/10/10/10 N (P = 0),
    # P_d = 0.01 m, dt = 0.001 s: integral = 0.01 * 0.001 = 1e-5 m s and
    # tau_phi = K_f * 1e-5 = 1000 * 1e-5 = 0.01 N m (K_p term zero at phi = phi_d = 0).
    c = CopBalanceController(params(kp=50.0, kd=5.0, kf=1000.0))
    q = q_from_theta(MODEL.initial_theta())
    r = c.step(0.001, q, [0.0] * 4, [10.0] * 4, 0.01)
    assert r.status == OK
    assert r.P_cop == pytest.approx(0.0, abs=1e-15)
    assert r.integral == pytest.approx(1e-5)
    assert r.generalized_force == pytest.approx(0.01, rel=1e-9)
    J = cop_feedback.jacobian(MODEL.initial_theta(), MODEL.L, MODEL.l_B)
    # Minimum-norm: tau_theta = J * tau_phi / |J|^2 ; efforts in URDF signs.
    expected = [j * 0.01 / float(np.dot(J, J)) * s for j, s in zip(J, JOINT_SIGN)]
    np.testing.assert_allclose(r.tau, expected, rtol=1e-9)


def test_invalid_input_gives_zero_effort_and_keeps_integral():
    c = CopBalanceController(params())
    q = q_from_theta(MODEL.initial_theta())
    c.step(0.001, q, [0.0] * 4, [10.0, 10.0, 12.0, 12.0], 0.0)
    kept = c.integral
    for bad in ([math.nan, 10, 10, 10], [math.inf, 10, 10, 10], [-1.01, 10, 10, 10]):
        r = c.step(0.001, q, [0.0] * 4, bad, 0.0)
        assert r.status == INVALID_INPUT and r.tau == (0.0, 0.0, 0.0, 0.0)
        assert c.integral == kept
    r = c.step(0.001, [math.nan] + q[1:], [0.0] * 4, [10.0] * 4, 0.0)
    assert r.status == INVALID_INPUT
    r = c.step(0.0, q, [0.0] * 4, [10.0] * 4, 0.0)
    assert r.status == INVALID_INPUT


def test_a_tared_cell_reading_slightly_below_zero_is_a_reading():
    # An unloaded, tared load cell reads its residual offset plus noise: about half of its
    # samples are negative. Down to min_corner_force (default -1 N) that is a reading, below it
    # a sensor fault; with min_corner_force 0 any negative value is a fault.
    q = q_from_theta(MODEL.initial_theta())
    c = CopBalanceController(params())
    r = c.step(0.001, q, [0.0] * 4, [-0.3, 12.0, 12.0, 12.0], 0.0)
    assert r.status == OK
    assert r.P_cop == pytest.approx(cop_feedback.cop_from_corners(
        -0.3, 12.0, 12.0, 12.0, MODEL.x_f, MODEL.l_f)[0])
    assert c.step(0.001, q, [0.0] * 4, [-1.5, 12.0, 12.0, 12.0], 0.0).status == INVALID_INPUT
    strict = CopBalanceController(params(min_corner_force=0.0))
    assert strict.step(0.001, q, [0.0] * 4, [-0.3, 12, 12, 12], 0.0).status == INVALID_INPUT
    with pytest.raises(ValueError, match='min_corner_force'):
        params(min_corner_force=0.5)


def test_implausible_values_are_invalid_input():
    # Bounds of ControllerParams: corner force <= 1000 N (about 20x the robot's 49 N weight),
    # |q_dot| <= 100 rad/s, |q| <= 2 pi. Just inside passes, just outside is a sensor fault.
    c = CopBalanceController(params())
    q = q_from_theta(MODEL.initial_theta())
    assert c.step(0.001, q, [0.0] * 4, [999.0, 10, 10, 10], 0.0).status == OK
    for F in ([1001.0, 10, 10, 10], [1e30, 10, 10, 10]):
        assert c.step(0.001, q, [0.0] * 4, F, 0.0).status == INVALID_INPUT
    assert c.step(0.001, q, [0.0, 0.0, 101.0, 0.0], [10.0] * 4, 0.0).status == INVALID_INPUT
    assert c.step(0.001, [7.0] + q[1:], [0.0] * 4, [10.0] * 4, 0.0).status == INVALID_INPUT
    assert c.step(0.001, q, [0.0] * 4, [10.0] * 3, 0.0).status == INVALID_INPUT
    assert c.step(0.001, q, [0.0] * 4, [10.0] * 4, math.nan).status == INVALID_INPUT


def test_restart_from_measured_effort_is_bumpless():
    # A controller that applied tau_1 and then restarts fresh from (q, q_dot, tau_1): its first
    # command must equal tau_1 up to one integration step K_f * error * dt and the ankle split.
    # Derivation: restart_from sets K_f I = J^T tau + K_d phi_dot - K_p (phi_d - phi), so law (26)
    # gives back J^T tau; with ankles off ('free') the hip split of eq. (35) is unique.
    rng = np.random.default_rng(7)
    theta = np.asarray(MODEL.initial_theta())
    q = q_from_theta(theta + rng.normal(0.0, 0.01, 4) * [1, 0, 0, 1])
    q_dot = list(rng.normal(0.0, 0.05, 4))
    F = [12.0, 11.0, 13.0, 14.0]
    first = CopBalanceController(params(ankle_mode='free'))
    first.reset(0.004)
    applied = first.step(0.001, q, q_dot, F, 0.01)
    fresh = CopBalanceController(params(ankle_mode='free'))
    fresh.restart_from(q, q_dot, applied.tau)
    again = fresh.step(1e-12, q, q_dot, F, 0.01)   # dt ~ 0: no integration
    np.testing.assert_allclose(again.tau, applied.tau, atol=1e-9)
    assert fresh.integral == pytest.approx(0.004 + 0.001 * (0.01 - applied.P_cop), abs=1e-9)
    # Bad measured effort (empty, NaN): integral 0, no exception.
    assert fresh.restart_from(q, q_dot, []) == 0.0
    assert fresh.restart_from(q, q_dot, [math.nan] * 4) == 0.0


def test_low_load_damps_only_and_freezes_integral():
    # F_all = 4 N < 5 N: no integration; tau_phi = -K_d phi_dot = -10 * 0.2 = -2 N m.
    c = CopBalanceController(params(kd=10.0))
    c.reset(0.003)
    q = q_from_theta(MODEL.initial_theta())
    q_dot = [0.4 / JOINT_SIGN[0], 0.0, 0.0, 0.0]  # theta_RA_dot = 0.4 -> phi_dot = 0.2
    r = c.step(0.001, q, q_dot, [1.0] * 4, 0.05)
    assert r.status == LOW_LOAD
    assert c.integral == 0.003
    assert math.isnan(r.P_cop)
    assert r.generalized_force == pytest.approx(-2.0, rel=1e-9)
    assert all(math.isfinite(t) for t in r.tau)


def test_integral_is_capped():
    c = CopBalanceController(params(integral_limit=0.001, hip_effort_limit=1e3,
                                    ankle_effort_limit=1e3))
    q = q_from_theta(MODEL.initial_theta())
    for _ in range(1000):  # error 0.05 m for 1 s would integrate to 0.05 m s
        r = c.step(0.001, q, [0.0] * 4, [10.0] * 4, 0.05)
    assert r.integral == pytest.approx(0.001)


def test_effort_saturation_stops_integration():
    # With a 0.01 N m effort limit the efforts saturate at once; conditional integration holds
    # the integral where saturation began instead of winding up to the cap.
    c = CopBalanceController(params(hip_effort_limit=0.01, ankle_effort_limit=0.01,
                                    integral_limit=1.0))
    q = q_from_theta(MODEL.initial_theta())
    for _ in range(500):
        r = c.step(0.001, q, [0.0] * 4, [10.0] * 4, 0.05)
    assert r.saturated
    assert c.integral < 1e-3  # without anti-windup: 0.05 * 0.5 = 0.025 m s
    assert max(abs(t) for t in r.tau) <= 0.01 + 1e-15


def test_desired_cop_clamped_to_reachable_cop():
    # distribute: a foot's CoP stays within ankle_margin l_f = 0.8 * 0.03 m of its ankle, so the
    # reachable CoP is +/-(x_f + 0.024) = +/-0.12099 m, less the 5 mm margin (the polygon's
    # edge, x_f + l_f = 0.12699 m, is beyond what the ankle limits allow);
    # free ankles: +/-x_f less the margin.
    q = q_from_theta(MODEL.initial_theta())
    r = CopBalanceController(params()).step(0.001, q, [0.0] * 4, [10.0] * 4, 0.5)
    assert r.P_d == pytest.approx(ROBOT.x_f + 0.8 * ROBOT.l_f - 0.005)
    wide = CopBalanceController(params(ankle_margin=1.0))
    assert wide.step(0.001, q, [0.0] * 4, [10.0] * 4, 0.5).P_d == \
        pytest.approx(ROBOT.x_f + ROBOT.l_f - 0.005)
    free = CopBalanceController(params(ankle_mode='free'))
    r = free.step(0.001, q, [0.0] * 4, [10.0] * 4, -0.5)
    assert r.P_d == pytest.approx(-(ROBOT.x_f - 0.005))


def test_params_validation():
    with pytest.raises(ValueError, match='ankle_mode'):
        params(ankle_mode='both')
    with pytest.raises(ValueError, match='kp'):
        params(kp=math.nan)
    with pytest.raises(ValueError, match='kd'):
        params(kd=-1.0)


def test_core_imports_no_ros():
    import ast
    import inspect
    import cop_balance_controller.law as law
    for module in (cop_feedback, law, __import__('cop_balance_controller.model', fromlist=['x'])):
        tree = ast.parse(inspect.getsource(module))
        names = {a.name.split('.')[0] for n in ast.walk(tree) if isinstance(n, ast.Import)
                 for a in n.names}
        names |= {n.module.split('.')[0] for n in ast.walk(tree)
                  if isinstance(n, ast.ImportFrom) and n.module
                  and n.module != 'cop_balance_msgs_py.contract'}
        # The package's own modules count when they are in this list too (law); of the
        # contract, only its constants module (g; ROS-free: test_packaging's NO_ROS).
        assert names <= {'dataclasses', 'math', 'typing', 'numpy', 'cop_balance_controller'}, \
            names


def test_gain_change_is_bumpless():
    # Changing K_f from 1000 to 2000 halves the integral: K_f * integral (2 N m) is unchanged,
    # so the generalized force does not jump.
    c = CopBalanceController(params(kp=0.0, kd=0.0, kf=1000.0))
    c.reset(0.002)
    c.set_params(params(kp=0.0, kd=0.0, kf=2000.0))
    assert c.integral == pytest.approx(0.001)
    q = q_from_theta(MODEL.initial_theta())
    r = c.step(0.001, q, [0.0] * 4, [10.0] * 4, 0.0)
    assert r.generalized_force == pytest.approx(2.0, rel=1e-9)


def test_eq_18_is_the_descriptions_cell_cop_and_an_unloaded_robot_has_no_cop():
    # One eq. (18): the core's cop_from_corners equals contract.cell_cop at the corner
    # positions -(x_f + l_f), -(x_f - l_f), x_f - l_f, x_f + l_f (what the reports and the
    # sim's true CoP use). With no load at all the CoP is undefined: NaN, and the law's cop()
    # - which holds the present CoP until a desired one comes - gives 0 instead of dividing
    # by zero (a lifted robot before its first P_d raised ZeroDivisionError).
    import math
    from cop_balance_msgs_py.description import cell_cop
    from robots import controller_params, ROBOT
    F = (10.0, 20.0, 30.0, 40.0)
    P, F_all = cop_feedback.cop_from_corners(*F, ROBOT.x_f, ROBOT.l_f)
    assert P == pytest.approx(cell_cop(F, ROBOT.cell_world_x), abs=1e-15) and F_all == 100.0
    assert math.isnan(cop_feedback.cop_from_corners(0, 0, 0, 0, ROBOT.x_f, ROBOT.l_f)[0])
    law = cop_feedback.CopBalanceController(controller_params())
    assert law.cop([0.0, 0.0, 0.0, 0.0]) == 0.0
