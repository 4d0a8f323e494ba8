"""The baseline laws (cop_balance_controller.baselines): their pieces against the model they are
built from, their safety, their linearized loop (through the nodes: test_compare.py)."""

import math
from pathlib import Path

import numpy as np
import pytest

from cop_balance_controller.baselines import (JointTrajectoryLaw, NominalPostures, Quintic,
                                              servo_j2, ZmpStabilizerLaw)
from cop_balance_controller.cop_feedback import cop_from_corners, jacobian
from cop_balance_controller.law import INVALID_INPUT, LOW_LOAD, OK
from cop_balance_controller.model import (configuration, cop, generalized_gravity, linearize,
                                          mass_matrix)
from cop_balance_controller.plants import Hardware, PLANTS

from robots import controller_params, MODEL, ROBOT

ROOT = Path(__file__).resolve().parents[2]
DT = 0.001
POSTURES = NominalPostures(MODEL)


def q_of(phi: float):
    """/joint_states positions of the closed-chain posture phi."""
    th = configuration(MODEL, phi)
    return [(t - o) / s for t, s, o in zip(th, ROBOT.joint_sign, ROBOT.joint_offset)]


def corner_forces(P: float, F_all: float = ROBOT.weight):
    """Four corner forces with this CoP (eq. 18), the load split evenly inside each foot."""
    x_o, x_i = ROBOT.x_f + ROBOT.l_f, ROBOT.x_f - ROBOT.l_f
    # F_L - F_R = F_all P / x_mean with both edges of a foot equal.
    x_m = 0.5 * (x_o + x_i)
    F_L = 0.5 * F_all * (1 + P / x_m)
    F = [0.5 * (F_all - F_L)] * 2 + [0.5 * F_L] * 2
    assert cop_from_corners(*F, ROBOT.x_f, ROBOT.l_f)[0] == pytest.approx(P)
    return F


def test_nominal_postures_are_the_model_statics():
    # The tables against model.py evaluated directly between the grid points.
    for P in (-0.06, -0.02, 0.0, 0.031, 0.07):
        phi = POSTURES.phi_of_cop(P)
        assert cop(MODEL, phi, 0.0, 0.0)[0] == pytest.approx(P, abs=2e-6)
        theta, G, M = POSTURES.at(phi)
        np.testing.assert_allclose(theta, configuration(MODEL, phi), atol=2e-6)
        assert G == pytest.approx(generalized_gravity(MODEL, phi), abs=2e-4)
        assert M == pytest.approx(mass_matrix(MODEL, phi), rel=1e-4)
    # dP/dphi_dd of the table is linearize()'s c.
    assert float(np.interp(0.0, POSTURES.phi, POSTURES.c)) == pytest.approx(
        linearize(MODEL, 0.0)['c'], rel=1e-6)


def test_quintic_meets_its_boundary_conditions_and_its_derivatives():
    plan = Quintic(0.1, 0.4, -2.0, -0.2, 0.7)
    assert plan(0.0) == pytest.approx((0.1, 0.4, -2.0))
    assert plan(0.7) == pytest.approx((-0.2, 0.0, 0.0), abs=1e-12)
    assert plan(5.0) == (-0.2, 0.0, 0.0)
    h = 1e-6
    for t in (0.1, 0.35, 0.6):
        p_m, v_m, _ = plan(t - h)
        p_p, v_p, _ = plan(t + h)
        _, v, a = plan(t)
        assert v == pytest.approx((p_p - p_m) / (2 * h), rel=1e-6)
        assert a == pytest.approx((v_p - v_m) / (2 * h), rel=1e-5)


def _law(cls, **kw):
    law = cls(controller_params(law='joint_trajectory', **kw), MODEL)
    q = q_of(0.0)
    law.restart_from(q, [0.0] * 4, [0.0] * 4)
    return law


def test_at_the_planned_posture_the_torques_hold_the_nominal_gravity():
    # Planned, reached and at rest: the PD terms vanish and the generalized force of the
    # torques (virtual work, eq. 34) is the nominal G(phi) - the feed-forward alone.
    law = _law(JointTrajectoryLaw)
    P_d = 0.03
    phi = POSTURES.phi_of_cop(P_d)
    F = corner_forces(P_d)
    for _ in range(int(0.7 / DT)):           # the move (0.6 s) and beyond: the plan is done
        law.step(DT, q_of(0.0), [0.0] * 4, F, P_d)
    r = law.step(DT, q_of(phi), [0.0] * 4, F, P_d)
    assert r.status == OK
    assert law.reference()[0] == pytest.approx(phi)
    assert r.generalized_force == pytest.approx(generalized_gravity(MODEL, phi), rel=1e-3)


def test_joint_pd_stiffness_on_the_closed_chain_is_joint_kp_times_J_squared():
    # Away from the reference along the chain by dphi: d tau_phi / d phi = -K (plus the
    # feed-forward, which depends on the reference only), K = joint_kp |J|^2 (loop_gains).
    law = _law(JointTrajectoryLaw)
    F = corner_forces(0.0)
    law.step(DT, q_of(0.0), [0.0] * 4, F, 0.0)
    dphi = 1e-4
    r_p = law.step(DT, q_of(dphi), [0.0] * 4, F, 0.0).generalized_force
    r_m = law.step(DT, q_of(-dphi), [0.0] * 4, F, 0.0).generalized_force
    K = controller_params().joint_kp * servo_j2(MODEL, 0.0, 'distribute')
    assert (r_p - r_m) / (2 * dphi) == pytest.approx(-K, rel=1e-3)


def test_a_move_the_nominal_cop_cannot_follow_is_slowed_down():
    # A 0.05 s move of 80 mm would put the nominal CoP (static + c phi_dd) far outside the
    # polygon: the plan is lengthened until it stays inside cop_limit.
    law = _law(JointTrajectoryLaw, move_time=0.05)
    F = corner_forces(0.0)
    law.step(DT, q_of(0.0), [0.0] * 4, F, 0.04)
    T = law.plan.T
    assert T > 0.05
    ts = np.linspace(0.0, T, 200)
    ph, _, acc = np.array([law.plan(t) for t in ts]).T
    # (sampled finer than the law checks it: 1 mm of slack between its samples)
    assert np.max(np.abs(POSTURES.planned_cop(ph, acc))) <= controller_params().cop_limit() \
        + 0.001


def test_damping_control_integrates_the_moment_error_with_its_leak():
    # Held at a fixed posture and CoP error e: delta_dot = F_all e / D - delta / T, so
    # delta(t) = T F_all e / D (1 - exp(-t / T)) (the law's forward Euler to 1e-3).
    p = controller_params(law='zmp_stabilizer')
    law = _law(ZmpStabilizerLaw)
    e = 0.002
    F = corner_forces(-e)                    # P_d = 0 planned: P_ref = 0, P_CoP = -e
    t = 1.0
    for _ in range(int(t / DT)):
        law.step(DT, q_of(0.0), [0.0] * 4, F, 0.0)
    expected = p.zmp_time_constant * ROBOT.weight * e / p.zmp_damping \
        * (1 - math.exp(-t / p.zmp_time_constant))
    assert law.integral == pytest.approx(expected, rel=2e-3)
    # The plain trajectory law has no correction.
    jt = _law(JointTrajectoryLaw)
    for _ in range(100):
        jt.step(DT, q_of(0.0), [0.0] * 4, F, 0.0)
    assert jt.integral == 0.0


def test_stabilizer_loop_gains_are_its_linearized_dynamics():
    # The state-space of the linearized stabilizer (phi, phi_dot, delta) built directly
    # from its equations has the poles plants.stability reports through law (26)'s loop
    # with K_f = (K + dG) W / D and leak 1 / T.
    p = controller_params(law='zmp_stabilizer')
    lin = linearize(MODEL, 0.0)
    M, dG, a, c = lin['M'], lin['dG'], lin['a'], lin['c']
    K = p.joint_kp * servo_j2(MODEL, 0.0, 'distribute')
    D = p.joint_kd * servo_j2(MODEL, 0.0, 'distribute')
    W, Dz, T = ROBOT.weight, p.zmp_damping, p.zmp_time_constant
    # M phi_dd = (K + dG)(delta) - (K + dG) phi + dG phi ... : tau_phi = G(delta) + K (delta
    # - phi) - D phi_dot linearized, plant M phi_dd + dG phi = tau_phi.
    acc = np.array([-(K + dG), -D, K + dG]) / M
    # delta_dot = W (0 - P) / Dz - delta / T, P = a phi + c phi_dd.
    d_row = -(W / Dz) * (np.array([a, 0.0, 0.0]) + c * acc) - np.array([0.0, 0.0, 1.0 / T])
    A = np.array([[0.0, 1.0, 0.0], acc, d_row])
    direct = sorted(np.linalg.eigvals(A), key=lambda z: (z.real, z.imag))
    no_hardware = Hardware(sensor_delay=0.0, command_delay=0.0, actuator_time_constant=0.0,
                           nominal_rate_hz=0.0)
    reported = sorted(PLANTS['double_support'].stability(p, no_hardware, ROBOT, 0.0).poles,
                      key=lambda z: (z.real, z.imag))
    np.testing.assert_allclose(direct, reported, rtol=1e-6)


@pytest.mark.parametrize('cls', [JointTrajectoryLaw, ZmpStabilizerLaw])
def test_baselines_have_the_safety_of_law_26(cls):
    law = _law(cls)
    F = corner_forces(0.0)
    law.step(DT, q_of(0.0), [0.0] * 4, F, 0.0)
    kept = law.integral
    for bad in ([math.nan, 12, 12, 12], [-5.0, 12, 12, 12], [2000.0, 12, 12, 12]):
        r = law.step(DT, q_of(0.0), [0.0] * 4, bad, 0.0)
        assert r.status == INVALID_INPUT and r.tau == (0.0,) * 4 and law.integral == kept
    # Lifted (4 N < min_total_force): damping only, -joint_kd |J|^2 phi_dot as tau_phi.
    phi_dot = 0.1
    qd = [v * phi_dot for v in jacobian(configuration(MODEL, 0.0), MODEL.L, MODEL.l_B)]
    qd = [v / s for v, s in zip(qd, ROBOT.joint_sign)]
    r = law.step(DT, q_of(0.0), qd, [1.0] * 4, 0.0)
    assert r.status == LOW_LOAD
    assert r.generalized_force == pytest.approx(
        -controller_params().joint_kd * servo_j2(MODEL, 0.0, 'distribute') * phi_dot, rel=1e-6)
    # Far from the reference: efforts clipped to the limits, ankles to the foot-CoP margin.
    r = law.step(DT, q_of(0.4), [0.0] * 4, F, 0.0)
    assert r.saturated
    margin = controller_params().ankle_margin * ROBOT.l_f * 0.5 * ROBOT.weight
    assert abs(r.tau[0]) <= margin + 1e-12 and abs(r.tau[3]) <= margin + 1e-12
    assert all(abs(t) <= lim + 1e-12 for t, lim in zip(r.tau, ROBOT.effort_limits))


def test_upright_model_refuses_the_baselines():
    with pytest.raises(ValueError, match='not available for the upright model'):
        PLANTS['upright'].law({'law': 'joint_trajectory'})


def test_body_mass_scale_makes_the_simulated_body_heavier():
    # The model-mismatch scenario: the sim's pelvis 20 % heavier than the description says;
    # standing, the cells carry the heavier robot's weight.
    from cop_balance_sim.backend import PybulletBackend, SimConfig
    b = PybulletBackend(SimConfig(body_mass_scale=1.2))
    try:
        assert b.total_mass == pytest.approx(ROBOT.total_mass + 0.2 * ROBOT.M)
        assert sum(b.observe().F) == pytest.approx((ROBOT.total_mass + 0.2 * ROBOT.M) * 9.81,
                                                   rel=1e-3)
    finally:
        b.close()
