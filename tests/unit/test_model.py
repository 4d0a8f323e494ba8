"""Reduced closed-chain model (eqs. 36-37, 42-45) against physical laws and hand values."""

import math

import numpy as np
import pytest

from cop_balance_controller.model import (bodies, closed_loop_poles, configuration,
                                          cop, design_gains, equilibrium_phi,
                                          generalized_gravity, linearize, mass_matrix)

from robots import MODEL, ROBOT, WEIGHT
G = 9.81


def test_section4_parameters():
    # x_f = l_B + L sin(theta_A0) (section 4); the total mass M + 2 m + 2 m_f; both as the
    # description gives them (its ankles' forward kinematics, its links' masses).
    assert MODEL.x_f == pytest.approx(MODEL.l_B + MODEL.L * math.sin(MODEL.theta_A0), abs=1e-12)
    assert MODEL.x_f == pytest.approx(ROBOT.x_f, abs=1e-12)
    assert MODEL.total_mass == pytest.approx(ROBOT.total_mass)
    np.testing.assert_allclose(configuration(MODEL, 0.0), MODEL.initial_theta(), atol=1e-12)


def test_static_cop_is_cog_projection():
    # Statics: with no external force the CoP is the vertical projection of the CoG.
    for phi in (-0.3, -0.1, 0.0, 0.12, 0.3):
        pos, _, mass, _ = bodies(MODEL, phi)
        x_cog = float(np.dot(mass, pos[:, 0]) / mass.sum())
        P, F_z = cop(MODEL, phi, 0.0, 0.0)
        assert P == pytest.approx(x_cog, abs=1e-12)
        assert F_z == pytest.approx(WEIGHT)


def test_static_cop_with_external_force():
    # Moment balance about the origin: P m g = sum m_i g x_i + z_B F_x (a force to the left at
    # the body's height z_B tips the robot left).
    F_x = 0.1 * MODEL.M * G
    pos, _, mass, _ = bodies(MODEL, 0.1)
    expected = (G * float(np.dot(mass, pos[:, 0])) + pos[0, 1] * F_x) / WEIGHT
    assert cop(MODEL, 0.1, 0.0, 0.0, (F_x, 0.0))[0] == pytest.approx(expected, abs=1e-12)


def test_generalized_gravity_is_potential_gradient():
    # G = dV/dphi with V = sum m_i g z_i (finite differences, h = 1e-6).
    def V(phi):
        pos, _, mass, _ = bodies(MODEL, phi)
        return G * float(np.dot(mass, pos[:, 1]))
    for phi in (-0.2, 0.05, 0.25):
        fd = (V(phi + 1e-6) - V(phi - 1e-6)) / 2e-6
        assert generalized_gravity(MODEL, phi) == pytest.approx(fd, abs=1e-6)
    assert generalized_gravity(MODEL, 0.0) == pytest.approx(0.0, abs=1e-9)  # symmetry


def test_mass_matrix_positive_and_symmetric_in_phi():
    assert mass_matrix(MODEL, 0.0) > 0.0
    assert mass_matrix(MODEL, 0.2) == pytest.approx(mass_matrix(MODEL, -0.2), rel=1e-9)


def test_equilibrium_phi_inverts_static_cop():
    for P_d in (-0.06, 0.0, 0.04):
        phi = equilibrium_phi(MODEL, P_d)
        assert cop(MODEL, phi, 0.0, 0.0)[0] == pytest.approx(P_d, abs=1e-12)


def test_external_force_biases_phi_against_it():
    # Fig. 4: a force to the left (+x) makes the body lean to the right (smaller phi).
    F = (0.1 * 2.5 * G, 0.0)
    assert equilibrium_phi(MODEL, 0.04, F) < equilibrium_phi(MODEL, 0.04)
    assert equilibrium_phi(MODEL, -0.04, F) < equilibrium_phi(MODEL, -0.04)


def test_pole_placement_gives_triple_pole():
    # Characteristic polynomial M s^3 + (K_d + c K_f) s^2 + (K_p + dG) s + a K_f = M (s + 8)^3.
    lin = linearize(MODEL, 0.0)
    kp, kd, kf = design_gains(lin, 8.0)
    poles = closed_loop_poles(lin, kp, kd, kf)
    np.testing.assert_allclose(np.sort(poles.real), [-8.0] * 3, atol=1e-3)
    coeffs = np.poly(poles) * lin['M']
    np.testing.assert_allclose(coeffs, lin['M'] * np.array([1, 24, 192, 512]), rtol=1e-6)
    # The config file ships these gains (rounded).
    assert (kp, kd, kf) == pytest.approx((81.89, 14.59, 787.5), rel=1e-3)


def test_cop_is_non_minimum_phase():
    # Accelerating the sway to the left pushes the CoP to the right (c < 0), the physical
    # reason the measured CoP first moves away from a new target.
    lin = linearize(MODEL, 0.0)
    assert lin['c'] < 0.0 < lin['a']
    assert lin['dG'] < 0.0  # the upright chain is an inverted pendulum
    assert math.sqrt(lin['a'] / -lin['c']) == pytest.approx(5.67, abs=0.05)


def test_care_scalar_hand_case():
    # x_dot = u, cost q x^2 + r u^2: the Riccati equation -P^2 / r + q = 0 gives P = sqrt(q r),
    # K = P / r = sqrt(q / r) = sqrt(4 / 1) = 2.
    from cop_balance_controller.model import solve_care
    P = solve_care(np.array([[0.0]]), np.array([1.0]), np.array([[4.0]]), np.array([[1.0]]))
    assert P[0, 0] == pytest.approx(2.0)


def test_care_double_integrator_hand_case():
    # x = [p, v], p_dot = v, v_dot = u, Q = I, R = 1. Solving the 3 scalar Riccati equations by
    # hand: P12 = 1, P22 = sqrt(3), P11 = sqrt(3); K = [1, sqrt(3)].
    from cop_balance_controller.model import solve_care
    P = solve_care(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([0.0, 1.0]), np.eye(2),
                   np.array([[1.0]]))
    np.testing.assert_allclose(P, [[math.sqrt(3), 1.0], [1.0, math.sqrt(3)]], atol=1e-10)


def test_lqr_gains_solve_riccati_and_stabilize():
    from cop_balance_controller.model import lqr_gains, open_loop_matrices, solve_care
    lin = linearize(MODEL, 0.0)
    q, r = [10.0, 1.0, 1e5], 1.0
    kp, kd, kf = lqr_gains(lin, q, r)
    A, B = open_loop_matrices(lin)
    P = solve_care(A, B, np.diag(q), np.array([[r]]))
    residual = A.T @ P + P @ A - np.outer(P @ B, B @ P) / r + np.diag(q)
    assert np.max(np.abs(residual)) < 1e-6 * np.max(np.abs(P))
    assert max(closed_loop_poles(lin, kp, kd, kf).real) < 0
    # The closed loop of the LQR gain equals A - B K in the control law's sign convention.
    K = np.array([kp, kd, -kf])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A - np.outer(B, K))),
                               np.sort_complex(closed_loop_poles(lin, kp, kd, kf)), atol=1e-8)


def test_controllability_determinant_eq45():
    # det = (1/M^3) d(PG + R)/dphi = a / M^3 = 0.237703 / 0.3656^3 = 4.864 (nonzero: controllable).
    from cop_balance_controller.model import controllability_determinant
    assert controllability_determinant(linearize(MODEL, 0.0)) == pytest.approx(4.864, rel=1e-3)


def test_upright_theorem_equals_routh_hurwitz():
    # Routh-Hurwitz for a3 s^3 + a2 s^2 + a1 s + a0 (a3 = I l > 0): stable iff a2, a1, a0 > 0 and
    # a2 a1 > a3 a0. With a0 = A L K_f, a1 = l (K_p - A L), a2 = l K_d - I K_f:
    #   a0 > 0 <=> K_f > 0;  a1 > 0 <=> (5);  a2 > 0 <=> (6) (with K_f > 0);
    #   a2 a1 > a3 a0 <=> (l K_d - I K_f)(K_p - A L) > I A L K_f <=> (l K_d - I K_f) K_p
    #   > l K_d A L, which is (7). So (5)-(7) hold exactly when all roots are in the left half.
    from cop_balance_controller.model import (upright_characteristic_polynomial,
                                              upright_conditions)
    rng = np.random.default_rng(2003)
    A, L, I, l = 2.5 * 9.81, 0.3, 0.3, 0.05
    agree = 0
    for kp, kd, kf in zip(rng.uniform(0, 30, 4000), rng.uniform(0, 10, 4000),
                          rng.uniform(-5, 5, 4000)):
        ok = all(upright_conditions(A, L, I, l, kp, kd, kf).values())
        roots = np.roots(upright_characteristic_polynomial(A, L, I, l, kp, kd, kf))
        stable = bool(np.all(roots.real < 0))
        assert ok == stable, (kp, kd, kf, roots)
        agree += stable
    assert agree > 100  # the sample contains stable as well as unstable gain sets


def test_stated_poles_of_the_designed_gains_are_the_ones_they_give():
    # docs/design.md states the gains the controller designs for the paper's robot (the
    # plant's rule, 6 significant digits) and their poles; computed here on the linearized
    # model at phi = 0. config/cop_balance.yaml sets no gains (the controller designs them).
    import re
    from pathlib import Path
    import yaml
    from cop_balance_controller.plants import PLANTS
    from cop_balance_sim.robots import default_robot
    root = Path(__file__).resolve().parents[2]
    shipped = yaml.safe_load((root / 'config' / 'cop_balance.yaml').read_text())
    assert not {'kp', 'kd', 'kf'} & set(shipped['cop_balance_controller']['ros__parameters'])
    _, (kp, kd, kf) = PLANTS['double_support'].default_gains(default_robot())
    text = ' '.join((root / 'docs' / 'design.md').read_text().split())
    assert f'K_p = {kp:g}, K_d = {kd:g}, K_f = {kf:g}' in text
    poles = sorted(closed_loop_poles(linearize(MODEL, 0.0), kp, kd, kf),
                   key=lambda z: (z.real, z.imag))
    found = re.search(r'poles (-\d+\.\d+) \+/- (\d+\.\d+)j and (-\d+\.\d+) 1/s', text)
    assert found, 'no pole statement'
    re_c, im_c, real = (float(x) for x in found.groups())
    assert poles[0].real == pytest.approx(re_c, abs=0.005)
    assert abs(poles[0].imag) == pytest.approx(im_c, abs=0.005)
    assert poles[2].real == pytest.approx(real, abs=0.005) and abs(poles[2].imag) < 1e-9


@pytest.mark.parametrize('args,plant', [(['--plant', 'upright', '--pole', '4'], 'upright'),
                                        ([], 'double_support')])
def test_gains_command_prints_the_gains_the_rule_designs(capsys, args, plant):
    # `cop-balance gains` asks the plant model for the design: the upright triple pole at -4
    # reproduces config/upright.yaml, and without options the double-support rule gives what
    # the controller designs for the shipped robot (plants.default_gains); --gains reports the
    # poles of given gains (those of docs/design.md for the rounded 81.89 / 14.59 / 787.5).
    from pathlib import Path
    import yaml
    from cop_balance_controller.plants import PLANTS
    from cop_balance_sim.robots import default_robot
    from cop_balance_tools.cli import main
    assert main(['gains', *args]) == 0
    out = capsys.readouterr().out
    node = 'cop_balance_controller'
    printed = yaml.safe_load('\n'.join(line for line in out.splitlines()
                                       if not line.startswith('#')))[node]['ros__parameters']
    gains = tuple(printed[k] for k in ('kp', 'kd', 'kf'))
    if plant == 'upright':
        root = Path(__file__).resolve().parents[2]
        shipped = yaml.safe_load((root / 'config' / 'upright.yaml').read_text())
        assert gains == tuple(shipped[node]['ros__parameters'][k] for k in ('kp', 'kd', 'kf'))
    else:
        assert gains == PLANTS[plant].default_gains(default_robot())[1]
    assert main(['gains', '--gains', '81.89', '14.59', '787.5']) == 0
    assert '-8.413+0.841j, -8.413-0.841j, -7.162+0.000j' in capsys.readouterr().out


def test_cop_step_response_matches_a_fine_simulation_of_the_linear_loop():
    # The eigen-decomposition form against forward Euler at 10 us of the same state matrix;
    # it ends at the new P_d (the integral) and first swings the wrong way (c < 0).
    from cop_balance_controller.model import closed_loop_matrix, cop_step_response
    lin = linearize(MODEL, 0.0)
    kp, kd, kf = 81.89, 14.59, 787.5
    t = np.linspace(0.0, 3.0, 301)
    y = cop_step_response(lin, kp, kd, kf, t)
    A = closed_loop_matrix(lin, kp, kd, kf)
    out = np.array([lin['a'], 0.0, 0.0]) + lin['c'] * A[1]
    x, h, ref = np.zeros(3), 1e-5, []
    for k in range(300001):
        if k % 1000 == 0:
            ref.append(out @ x)
        x = x + h * (A @ x + np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(y, ref, atol=2e-4)
    assert y[-1] == pytest.approx(1.0, abs=1e-3)
    assert y.min() == pytest.approx(-0.44, abs=0.01)     # docs/design.md: 44 % the wrong way first
