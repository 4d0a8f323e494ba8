"""pybullet backend in DIRECT mode: physical sanity checks and the joint-angle mapping."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from cop_balance_controller import cop_feedback
from cop_balance_controller.model import equilibrium_phi, linearize
from cop_balance_msgs_py import JOINT_NAMES, JOINT_SIGN
from cop_balance_sim.backend import PybulletBackend, SimConfig, URDF_PATH

from helpers import closed_loop, theta_of
from robots import controller_params, MODEL, ROBOT, WEIGHT


@pytest.fixture
def backend():
    b = PybulletBackend(SimConfig())
    yield b
    b.close()


def test_urdf_matches_model_and_contract():
    root = ET.parse(URDF_PATH).getroot()
    mass = {link.get('name'): float(link.find('inertial/mass').get('value'))
            for link in root.findall('link')}
    assert mass == {'pelvis': MODEL.M, 'right_leg': MODEL.m, 'left_leg': MODEL.m,
                    'right_foot': MODEL.m_f, 'left_foot': MODEL.m_f}
    leg_iyy = float(root.find("link[@name='right_leg']/inertial/inertia").get('iyy'))
    assert leg_iyy == pytest.approx(MODEL.I_leg, rel=1e-4)
    assert tuple(ROBOT.joint_names) == tuple(JOINT_NAMES)
    assert ROBOT.joint_sign == JOINT_SIGN


def test_static_weight_and_corner_forces(backend):
    # Standing still with zero effort in the symmetric posture (an equilibrium, G(0) = 0):
    # the four normal forces carry the weight, half on each foot by symmetry.
    for _ in range(1000):
        obs = backend.step([0.0] * 4)
    F = np.array(obs.F)
    assert F.sum() == pytest.approx(WEIGHT, rel=0.002)
    assert F[0] + F[1] == pytest.approx(WEIGHT / 2, rel=0.01)
    assert F[2] + F[3] == pytest.approx(WEIGHT / 2, rel=0.01)
    P, _ = cop_feedback.cop_from_corners(*F, MODEL.x_f, MODEL.l_f)
    assert abs(P) < 5e-4
    assert backend.total_mass == pytest.approx(ROBOT.total_mass)


def test_slope_reduces_normal_force_by_cos():
    # Balanced on a 0.05 rad lateral slope the load cells (normal to the sole) carry
    # m g cos(0.05) = 48.989 N, and the CoP still tracks P_d.
    log, b = closed_loop(lambda t: 0.02, 2.0, slope=0.05)
    with pytest.raises(ValueError):
        b.set_ground_slope(math.nan)
    b.close()
    late = log['t'] > 1.5
    assert np.mean(log['F_all'][late]) == pytest.approx(WEIGHT * math.cos(0.05), rel=0.002)
    assert np.max(np.abs(log['P'][late] - 0.02)) < 0.002


def test_joint_mapping_satisfies_loop_closure(backend):
    # theta = sign * q + offset must satisfy eq. (29) on the real (contact-closed) chain.
    th = theta_of(backend.observe().q)
    assert -th[0] + th[1] + th[2] - th[3] == pytest.approx(math.pi, abs=1e-3)
    np.testing.assert_allclose(th, MODEL.initial_theta(), atol=1e-3)


def test_virtual_work_in_simulation(backend):
    # From rest at phi = 0 (G = 0) a generalized force tau_phi = 0.1 N m, applied as
    # tau = J tau_phi / |J|^2 (J^T tau = tau_phi), accelerates phi at tau_phi / M(0):
    # 0.1 / 0.3656 = 0.2735 rad/s^2, i.e. 0.5 * 0.2735 * 0.05^2 = 3.42e-4 rad in 50 ms.
    # A null-space torque (J^T tau = 0) of the same size must not move phi.
    M0 = linearize(MODEL, 0.0)['M']
    expected = 0.5 * 0.1 / M0 * 0.05 ** 2

    def sway_after(tau_theta):
        backend.reset()
        phi0 = 0.5 * (theta_of(backend.observe().q)[0] - theta_of(backend.observe().q)[3])
        for _ in range(50):
            th = theta_of(backend.observe().q)
            obs = backend.step([t * s for t, s in zip(tau_theta(th), JOINT_SIGN)])
        th = theta_of(obs.q)
        return 0.5 * (th[0] - th[3]) - phi0

    def along(th):
        J = np.array(cop_feedback.jacobian(th, MODEL.L, MODEL.l_B))
        return J * 0.1 / J.dot(J)

    def null(th):
        J = np.array(cop_feedback.jacobian(th, MODEL.L, MODEL.l_B))
        v = np.array([0.0, 1.0, 1.0, 0.0])
        v -= J * J.dot(v) / J.dot(J)
        return v * 0.1 / np.linalg.norm(v) * np.linalg.norm(along(th))
    drift = sway_after(lambda th: np.zeros(4))  # contact settling with zero effort
    moved = sway_after(along) - drift
    assert moved == pytest.approx(expected, rel=0.1)
    assert abs(sway_after(null) - drift) < 0.05 * expected


def test_closed_loop_no_slip_frontal_plane_and_model_equilibrium():
    # One step of P_d to +0.04 m: the CoP settles, the feet neither slip nor leave the plane,
    # and the stationary phi matches the reduced model's equilibrium (0.16909 rad) within 2 %.
    log, b = closed_loop(lambda t: 0.0 if t < 0.2 else 0.04, 2.5)
    b.close()
    feet = log['feet']
    assert np.max(np.abs(feet - feet[0])) < 1e-3            # no slip [m]
    assert np.max(np.abs(log['base'][:, 1])) < 1e-3         # no sagittal drift [m]
    orn = log['orn']
    assert np.max(np.abs(orn[:, [0, 2]])) < 1e-3            # no roll about x or yaw
    late = log['t'] > 2.0
    assert np.max(np.abs(log['P'][late] - 0.04)) < 0.002
    phi_eq = equilibrium_phi(MODEL, 0.04)
    assert np.mean(log['phi'][late]) == pytest.approx(phi_eq, rel=0.02)
    th = log['theta']
    np.testing.assert_allclose(-th[:, 0] + th[:, 1] + th[:, 2] - th[:, 3], math.pi, atol=2e-3)


def test_external_force_equilibrium_matches_model():
    # F_x = 0.1 M g = 2.4525 N: phi settles where the model's static CoP equals P_d (within 2 %),
    # biased against the force (Fig. 4).
    F = (0.1 * 2.5 * 9.81, 0.0)
    log, b = closed_loop(lambda t: 0.04, 2.0, F_ext=F)
    b.close()
    late = log['t'] > 1.5
    phi = np.mean(log['phi'][late])
    assert phi == pytest.approx(equilibrium_phi(MODEL, 0.04, F), rel=0.02)
    assert phi < equilibrium_phi(MODEL, 0.04)
    assert np.max(np.abs(log['P'][late] - 0.04)) < 0.002


def test_step_rejects_bad_efforts(backend):
    with pytest.raises(ValueError):
        backend.step([0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        backend.step([0.0, math.nan, 0.0, 0.0])


def _rise_time(t, P, t0, P0, P1):
    """First time after t0 at which the CoP has covered 90 % of the step from P0 to P1."""
    after = (t >= t0) & ((P - P0) / (P1 - P0) >= 0.9)
    return float(t[after][0] - t0)


def test_higher_kf_shortens_rise_time_as_linear_model_predicts():
    # Live change of K_f (as the node applies a parameter change: set_params between steps):
    # a step P_d 0 -> 0.04 m at 0.5 s with the shipped gains, back to 0 at 3.5 s with K_f 1.5x
    # higher.
    # The linear model (eqs. 42-43, law 26) predicts each rise time; the sim must match within
    # 30 % and the higher K_f must be faster.
    from cop_balance_controller.model import closed_loop_matrix

    lin = linearize(MODEL, 0.0)
    kp, kd, kf = 81.89, 14.59, 787.5

    def predicted(kf_):
        A = closed_loop_matrix(lin, kp, kd, kf_)
        dt, x, t = 1e-4, np.zeros(3), 0.0
        while True:
            x = x + dt * (A @ x + np.array([0.0, 0.0, 1.0]))
            t += dt
            if lin['a'] * x[0] + lin['c'] * (A[1] @ x) >= 0.9:
                return t

    b = PybulletBackend(SimConfig())
    params = dict(kp=kp, kd=kd)
    ctrl = cop_feedback.CopBalanceController(controller_params(kf=kf, **params))
    obs = b.observe()
    t_log, P_log = [], []
    for k in range(6500):
        t = obs.t
        if k == 3500:
            ctrl.set_params(controller_params(kf=1.5 * kf, **params))
        r = ctrl.step(0.001, obs.q, obs.q_dot, obs.F, 0.04 if 0.5 <= k * 0.001 < 3.5 else 0.0)
        t_log.append(t)
        P_log.append(r.P_cop)
        obs = b.step(r.tau)
    b.close()
    t_log, P_log = np.array(t_log), np.array(P_log)
    rise_1 = _rise_time(t_log, P_log, 0.5, 0.0, 0.04)
    rise_2 = _rise_time(t_log, P_log, 3.5, 0.04, 0.0)
    assert rise_2 < rise_1
    assert rise_1 == pytest.approx(predicted(kf), rel=0.3)
    assert rise_2 == pytest.approx(predicted(1.5 * kf), rel=0.3)


def test_equilibrium_torque_matches_model():
    # At a static CoP of +0.04 m the generalized force the controller settles on equals the
    # model's G(phi) (eq. 36 at rest) within 2 %.
    b = PybulletBackend(SimConfig())
    ctrl = cop_feedback.CopBalanceController(controller_params())
    obs = b.observe()
    tau, phi = [], []
    for k in range(2500):
        r = ctrl.step(0.001, obs.q, obs.q_dot, obs.F, 0.04)
        if k >= 2000:
            tau.append(r.generalized_force)
            phi.append(r.coordinate)
        obs = b.step(r.tau)
    b.close()
    from cop_balance_controller.model import generalized_gravity
    assert np.mean(tau) == pytest.approx(generalized_gravity(MODEL, float(np.mean(phi))),
                                         rel=0.02)


def test_gui_overlay_draws_cop_forces_and_external_force_as_debug_lines():
    # The lines of --gui: an arrow per cell (6 mm/N up from the cell), the CoP at eq. (18) of
    # the published forces, the external force from the body CoG; drawn at 30 Hz of sim time,
    # each frame replacing the last one's lines (pybullet's replaceItemUniqueId returns the id
    # it replaced; a DIRECT client has no window and returns -1, so a recording stand-in
    # takes its place here).
    from cop_balance_sim.overlay import GuiOverlay, overlay_lines
    x = ROBOT.cell_world_x
    F = (10.0, 14.0, 12.0, 13.05)
    lines = overlay_lines(x, F, (0.0, 0.0, 0.3), (2.0, 0.0))
    assert [line[1][2] for line in lines[:4]] == pytest.approx([0.006 * f for f in F])
    assert [line[0][0] for line in lines[:4]] == list(x)
    P = sum(f * xi for f, xi in zip(F, x)) / sum(F)
    assert lines[4][0][0] == pytest.approx(P) and lines[4][1][0] == pytest.approx(P)
    assert lines[5][0] == (0.0, 0.0, 0.3) and lines[5][1] == pytest.approx((0.012, 0.0, 0.3))
    assert len(overlay_lines(x, (0.0,) * 4, (0, 0, 0.3), (0.0, 0.0))) == 4

    class Client:
        def __init__(self):
            self.items, self.next = {}, 0

        def addUserDebugLine(self, a, b, color, lineWidth, replaceItemUniqueId,
                             physicsClientId):
            uid = replaceItemUniqueId
            if uid < 0:
                uid, self.next = self.next, self.next + 1
            self.items[uid] = (a, b)
            return uid

        def removeUserDebugItem(self, uid, physicsClientId):
            del self.items[uid]
    p = Client()
    overlay = GuiOverlay(p, 0)
    overlay.draw(0.0, lines)
    overlay.draw(0.01, lines[:4])              # within 1/30 s: not redrawn
    assert len(p.items) == 6
    overlay.draw(0.034, lines[:4])             # no load, no push: the CoP and arrow go
    assert sorted(p.items) == [0, 1, 2, 3] and p.next == 6
