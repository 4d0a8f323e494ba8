"""Reduced model of the closed chain of section 3 (Ito et al. 2003), numpy only.

The five-link frontal-plane model of Fig. 1(b): a body (pelvis) of mass M whose CoG is the middle
of the hip line (length 2 l_B), two legs of mass m and length L with their CoG at l from the ankle,
two feet of mass m_f standing flat with their ankles 2 x_f apart at zero height. The feet closing
the chain through the ground leave one degree of freedom, the sway phi = (theta_RA - theta_LA)/2
(eq. 25). Planar coordinates are (x, z): x lateral towards the left foot, z up, origin at the
midpoint of the ankles. Link angles ``alpha`` are measured counter-clockwise in that plane.

This module gives the closed-chain configuration theta(phi) (loop closure, eq. 29), the 1-DoF
dynamics M(phi) phi_dd + C + G = tau_phi (eq. 36), the CoP of the ground reaction forces as a
function of the motion (eq. 37 with tau_phi eliminated), their linearization (eqs. 42-43) and a
pole-placement design of K_p, K_d, K_f for the control law (26).
"""

from dataclasses import dataclass
import math
from typing import Dict, Sequence, Tuple

import numpy as np

from cop_balance_msgs_py.contract import G

FloatArray = np.ndarray


@dataclass(frozen=True)
class BipedModel:
    """Parameters of section 4 (SI units) plus the inertias the paper leaves open; from a robot
    description with :meth:`from_description`."""

    M: float                # body mass [kg]
    m: float                # each leg's mass [kg]
    m_f: float              # each foot's mass [kg]
    L: float                # leg length, ankle to hip [m]
    l: float                # ankle to the leg's CoG [m]
    l_B: float              # half the distance between the hip joints [m]
    l_f: float              # ankle to the side edge of the foot [m]
    I_B: float              # body, about its CoG [kg m^2]
    I_leg: float            # leg, about its CoG [kg m^2]
    foot_com_height: float  # height of each foot's CoG above the sole [m]
    theta_A0: float         # initial ankle angles theta_RA = theta_LA [rad]
    g: float = G            # gravitational acceleration [m/s^2]

    @classmethod
    def from_description(cls, robot) -> 'BipedModel':
        """The model of a robot description (cop_balance_msgs_py.description.BipedDescription:
        any object with these attribute names)."""
        return cls(M=robot.M, m=robot.m, m_f=robot.m_f, L=robot.L, l=robot.l, l_B=robot.l_B,
                   l_f=robot.l_f, I_B=robot.I_B, I_leg=robot.I_leg,
                   foot_com_height=robot.foot_com_height, theta_A0=robot.theta_A0)

    @property
    def x_f(self) -> float:
        """Distance of each ankle from the origin [m] (initial posture: l_B + L sin theta_A0)."""
        return self.l_B + self.L * math.sin(self.theta_A0)

    @property
    def total_mass(self) -> float:
        """Total robot mass [kg]."""
        return self.M + 2.0 * self.m + 2.0 * self.m_f

    def initial_theta(self) -> FloatArray:
        """Initial paper angles [theta_RA, theta_RH, theta_LH, theta_LA] of section 4 [rad]."""
        a = self.theta_A0
        return np.array([a, math.pi / 2 + a, math.pi / 2 + a, a])


def configuration(model: BipedModel, phi: float) -> FloatArray:
    """Paper joint angles theta(phi) on the closed chain [rad], eqs. (25) and (29).

    theta_RA = s + phi and theta_LA = s - phi; the mean ankle angle s is found by Newton's method
    so that the two hips are 2 l_B apart.
    """
    L, x_f, l_B = model.L, model.x_f, model.l_B
    s = model.theta_A0
    for _ in range(50):
        a_r, a_l = s + phi, s - phi
        dx = 2.0 * x_f - L * math.sin(a_l) - L * math.sin(a_r)
        dz = L * math.cos(a_l) - L * math.cos(a_r)
        f = dx * dx + dz * dz - 4.0 * l_B * l_B
        ddx = -L * math.cos(a_l) - L * math.cos(a_r)
        ddz = -L * math.sin(a_l) + L * math.sin(a_r)
        df = 2.0 * (dx * ddx + dz * ddz)
        step = f / df
        s -= step
        if abs(step) < 1e-15:
            break
    a_r, a_l = s + phi, s - phi
    h_r = np.array([-x_f + L * math.sin(a_r), L * math.cos(a_r)])
    h_l = np.array([x_f - L * math.sin(a_l), L * math.cos(a_l)])
    alpha_b = math.atan2(h_l[1] - h_r[1], h_l[0] - h_r[0])
    theta_rh = math.pi / 2 + a_r + alpha_b
    theta_lh = math.pi / 2 + a_l - alpha_b
    return np.array([a_r, theta_rh, theta_lh, a_l])


def bodies(model: BipedModel, phi: float) -> Tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """CoG positions (n, 2) [m], link angles (n,) [rad], masses (n,) [kg], inertias (n,).

    Order: body, right leg, left leg, right foot, left foot.
    """
    th = configuration(model, phi)
    a_r, a_l = th[0], th[3]
    L, l, x_f = model.L, model.l, model.x_f
    h_r = np.array([-x_f + L * math.sin(a_r), L * math.cos(a_r)])
    h_l = np.array([x_f - L * math.sin(a_l), L * math.cos(a_l)])
    pos = np.array([
        0.5 * (h_r + h_l),
        [-x_f + l * math.sin(a_r), l * math.cos(a_r)],
        [x_f - l * math.sin(a_l), l * math.cos(a_l)],
        [-x_f, model.foot_com_height],
        [x_f, model.foot_com_height],
    ])
    alpha = np.array([
        math.atan2(h_l[1] - h_r[1], h_l[0] - h_r[0]),
        math.pi / 2 - a_r,
        math.pi / 2 + a_l,
        0.0,
        0.0,
    ])
    mass = np.array([model.M, model.m, model.m, model.m_f, model.m_f])
    inertia = np.array([model.I_B, model.I_leg, model.I_leg, 0.0, 0.0])
    return pos, alpha, mass, inertia


def _d_dphi(model: BipedModel, phi: float, h: float = 1e-5):
    """First and second phi-derivatives of the body positions and angles (central differences
    of the exact closed-chain configuration)."""
    p0, a0, _, _ = bodies(model, phi)
    pp, ap, _, _ = bodies(model, phi + h)
    pm, am, _, _ = bodies(model, phi - h)
    dp = (pp - pm) / (2 * h)
    da = (ap - am) / (2 * h)
    ddp = (pp - 2 * p0 + pm) / (h * h)
    dda = (ap - 2 * a0 + am) / (h * h)
    return dp, da, ddp, dda


def gravity_vector(model: BipedModel, ground_slope: float = 0.0) -> FloatArray:
    """Gravity in the ground frame [m/s^2] for a lateral slope [rad] rising to the left."""
    return np.array([-model.g * math.sin(ground_slope), -model.g * math.cos(ground_slope)])


def mass_matrix(model: BipedModel, phi: float) -> float:
    """M(phi) of eq. (36): sum_i m_i |dp_i/dphi|^2 + I_i (dalpha_i/dphi)^2 [kg m^2]."""
    _, _, mass, inertia = bodies(model, phi)
    dp, da, _, _ = _d_dphi(model, phi)
    return float(np.sum(mass * np.sum(dp * dp, axis=1)) + np.sum(inertia * da * da))


def generalized_gravity(model: BipedModel, phi: float, F_ext=(0.0, 0.0),
                        ground_slope: float = 0.0) -> float:
    """G(phi) of eq. (36) [N m]: minus the generalized force of gravity and of the external force
    F_ext = (F_x, F_z) [N] acting on the body CoG."""
    _, _, mass, _ = bodies(model, phi)
    dp, _, _, _ = _d_dphi(model, phi)
    g_vec = gravity_vector(model, ground_slope)
    return float(-np.sum(mass * (dp @ g_vec)) - np.dot(np.asarray(F_ext, float), dp[0]))


def cop(model: BipedModel, phi: float, phi_dot: float, phi_ddot: float, F_ext=(0.0, 0.0),
        ground_slope: float = 0.0) -> Tuple[float, float]:
    """CoP of the ground reaction [m] and total normal force [N] from the motion.

    Angular momentum balance about the origin (ground forces act at z = 0, so only their normal
    parts have a moment): P F_z = sum_i [m_i (x_i z_dd_i - z_i x_dd_i) + I_i alpha_dd_i
    - m_i (x_i g_z - z_i g_x)] - (x_B F_ez - z_B F_ex), with F_z = sum_i m_i (z_dd_i - g_z) - F_ez.
    """
    pos, _, mass, inertia = bodies(model, phi)
    dp, da, ddp, dda = _d_dphi(model, phi)
    acc = ddp * phi_dot ** 2 + dp * phi_ddot
    alpha_dd = dda * phi_dot ** 2 + da * phi_ddot
    g_vec = gravity_vector(model, ground_slope)
    F_ex, F_ez = float(F_ext[0]), float(F_ext[1])
    x, z = pos[:, 0], pos[:, 1]
    moment = (np.sum(mass * (x * acc[:, 1] - z * acc[:, 0])) + np.sum(inertia * alpha_dd)
              - np.sum(mass * (x * g_vec[1] - z * g_vec[0]))
              - (pos[0, 0] * F_ez - pos[0, 1] * F_ex))
    F_z = float(np.sum(mass * (acc[:, 1] - g_vec[1])) - F_ez)
    return float(moment / F_z), F_z


def equilibrium_phi(model: BipedModel, P_d: float, F_ext=(0.0, 0.0),
                    ground_slope: float = 0.0) -> float:
    """The sway phi at which the static CoP equals P_d [rad] (stationary state of section 3.3)."""
    phi = 0.0
    for _ in range(60):
        f = cop(model, phi, 0.0, 0.0, F_ext, ground_slope)[0] - P_d
        h = 1e-6
        df = (cop(model, phi + h, 0.0, 0.0, F_ext, ground_slope)[0]
              - cop(model, phi - h, 0.0, 0.0, F_ext, ground_slope)[0]) / (2 * h)
        step = f / df
        phi -= step
        if abs(step) < 1e-13:
            break
    return phi


def linearize(model: BipedModel, phi: float, F_ext=(0.0, 0.0),
              ground_slope: float = 0.0) -> Dict[str, float]:
    """Linear model at a static operating point phi (eqs. 42-43 in CoP form).

    Returns M (kg m^2), G (N m), dG = dG/dphi (N m/rad), a = dP/dphi (m/rad, static CoP slope,
    the derivative of P G + R of eq. 45) and c = dP/dphi_dd (m s^2/rad):
    M dphi_dd + dG dphi = dtau_phi,  dP = a dphi + c dphi_dd.
    """
    h = 1e-6
    G_p = generalized_gravity(model, phi + h, F_ext, ground_slope)
    G_m = generalized_gravity(model, phi - h, F_ext, ground_slope)
    P_p = cop(model, phi + h, 0.0, 0.0, F_ext, ground_slope)[0]
    P_m = cop(model, phi - h, 0.0, 0.0, F_ext, ground_slope)[0]
    P_acc = cop(model, phi, 0.0, 1.0, F_ext, ground_slope)[0]
    P_0 = cop(model, phi, 0.0, 0.0, F_ext, ground_slope)[0]
    return {
        'M': mass_matrix(model, phi),
        'G': generalized_gravity(model, phi, F_ext, ground_slope),
        'dG': (G_p - G_m) / (2 * h),
        'a': (P_p - P_m) / (2 * h),
        'c': P_acc - P_0,  # exactly linear in phi_dd at phi_dot = 0
    }


def closed_loop_matrix(lin: Dict[str, float], kp: float, kd: float, kf: float) -> FloatArray:
    """State matrix of the linearized loop, state [dphi, dphi_dot, integral of (P_d - P)].

    tau_phi = -K_d phi_dot + K_p (phi_d - phi) + K_f z (eq. 26), z_dot = P_d - P_CoP.
    """
    M, dG, a, c = lin['M'], lin['dG'], lin['a'], lin['c']
    row_acc = np.array([-(dG + kp), -kd, kf]) / M
    row_z = -np.array([a, 0.0, 0.0]) - c * row_acc
    return np.array([[0.0, 1.0, 0.0], row_acc, row_z])


def closed_loop_poles(lin: Dict[str, float], kp: float, kd: float, kf: float) -> FloatArray:
    """Poles [1/s] of the linearized closed loop; the characteristic polynomial is
    M s^3 + (K_d + c K_f) s^2 + (K_p + dG) s + a K_f."""
    return np.linalg.eigvals(closed_loop_matrix(lin, kp, kd, kf))


def cop_step_response(lin: Dict[str, float], kp: float, kd: float, kf: float,
                      t: FloatArray) -> FloatArray:
    """The linearized loop's CoP after a unit step of P_d at t = 0, at the times t [s]
    (dimensionless: 1 is the new P_d). From the state matrix of :func:`closed_loop_matrix`,
    x(t) = V diag((exp(lambda t) - 1) / lambda) V^-1 B with B the step's input to the integral,
    P = a phi + c phi_dd."""
    A = closed_loop_matrix(lin, kp, kd, kf)
    lam, V = np.linalg.eig(A)
    w = np.linalg.solve(V, np.array([0.0, 0.0, 1.0]))
    out = np.array([lin['a'], 0.0, 0.0]) + lin['c'] * A[1]
    t = np.asarray(t, float)
    modes = np.expm1(np.outer(t, lam)) / lam            # (n, 3)
    return np.real(modes @ (w * (out @ V)))


def design_gains(lin: Dict[str, float], pole: float) -> Tuple[float, float, float]:
    """K_p [N m/rad], K_d [N m s/rad], K_f [N m/(m s)] placing a triple pole at s = -pole.

    Matching M s^3 + (K_d + c K_f) s^2 + (K_p + dG) s + a K_f = M (s + p)^3.
    """
    M, dG, a, c = lin['M'], lin['dG'], lin['a'], lin['c']
    p = float(pole)
    kf = M * p ** 3 / a
    kp = 3.0 * M * p ** 2 - dG
    kd = 3.0 * M * p - c * kf
    return kp, kd, kf


def controllability_determinant(lin: Dict[str, float]) -> float:
    """Determinant of the controllability matrix of the linearized loop, eq. (45):
    (1/M^3) d(P G + R)/dphi, where d(P G + R)/dphi is the slope of the static CoP, ``a``."""
    return lin['a'] / lin['M'] ** 3


def open_loop_matrices(lin: Dict[str, float]) -> Tuple[FloatArray, FloatArray]:
    """(A, B) of the linearized plant with state [dphi, dphi_dot, z], z = int (P_d - P) dt and
    input dtau_phi (eqs. 42-43): M phi_dd = -dG phi + tau, z_dot = -(a phi + c phi_dd)."""
    M, dG, a, c = lin['M'], lin['dG'], lin['a'], lin['c']
    A = np.array([[0.0, 1.0, 0.0],
                  [-dG / M, 0.0, 0.0],
                  [-a + c * dG / M, 0.0, 0.0]])
    B = np.array([0.0, 1.0 / M, -c / M])
    return A, B


def solve_care(A: FloatArray, B: FloatArray, Q: FloatArray, R: FloatArray) -> FloatArray:
    """Stabilizing solution P of A^T P + P A - P B R^-1 B^T P + Q = 0 (numpy only), from the
    stable invariant subspace of the Hamiltonian matrix."""
    A = np.atleast_2d(A)
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    Q = np.atleast_2d(Q)
    R = np.atleast_2d(R)
    n = A.shape[0]
    Rinv = np.linalg.inv(R)
    H = np.block([[A, -B @ Rinv @ B.T], [-Q, -A.T]])
    w, V = np.linalg.eig(H)
    stable = V[:, w.real < 0]
    if stable.shape[1] != n:
        raise ValueError('no stabilizing Riccati solution (plant not stabilizable?)')
    X1, X2 = stable[:n], stable[n:]
    P = np.real(X2 @ np.linalg.inv(X1))
    return 0.5 * (P + P.T)


def lqr_gains(lin: Dict[str, float], q: Sequence[float], r: float
              ) -> Tuple[float, float, float]:
    """K_p, K_d, K_f of eq. (26) by LQR on the linearized model (the paper's Riccati
    suggestion, section 3.4): minimize int x^T diag(q) x + r u^2 dt, u = -K x, so
    K_p = K[0], K_d = K[1], K_f = -K[2]."""
    A, B = open_loop_matrices(lin)
    P = solve_care(A, B, np.diag(np.asarray(q, float)), np.array([[float(r)]]))
    K = (B.reshape(1, -1) @ P) / float(r)
    k = K.ravel()
    return float(k[0]), float(k[1]), float(-k[2])


def upright_conditions(A: float, L: float, I: float, l: float, kp: float, kd: float,
                       kf: float) -> Dict[str, bool]:
    """Conditions (5)-(7) of the theorem of section 2 for the upright model (1) with law (4):
    (5) K_p > A L > 0, (6) (l / I) K_d > K_f > 0, (7) (K_d l - K_f I) K_p > K_d l A L."""
    return {
        '5': kp > A * L > 0.0,
        '6': (l / I) * kd > kf > 0.0,
        '7': (kd * l - kf * I) * kp > kd * l * A * L,
    }


def upright_characteristic_polynomial(A: float, L: float, I: float, l: float, kp: float,
                                      kd: float, kf: float) -> FloatArray:
    """Coefficients (highest first) of I l s^3 + (l K_d - I K_f) s^2 + l (K_p - A L) s + A L K_f,
    the linearization of (9) and (12) about the equilibrium (13)."""
    return np.array([I * l, l * kd - I * kf, l * (kp - A * L), A * L * kf])


# -- the loop with real sensors and actuators ----------------------------------------------------

@dataclass(frozen=True)
class LoopDynamics:
    """What lies between the law and the plant on a real robot (SI units, 0: none): the sensor
    and command transport delays, the actuator's first-order lag, the law's own low-pass
    filters, and the sample period (a zero-order hold: about dt/2 of delay)."""

    sensor_delay: float = 0.0            # [s]
    command_delay: float = 0.0           # [s]
    actuator_time_constant: float = 0.0  # [s]
    cop_filter_hz: float = 0.0           # [Hz]
    velocity_filter_hz: float = 0.0      # [Hz]
    #: Triple pole of the law's sway observer [1/s] (cop_feedback.SwayObserver; 0: none).
    observer_pole: float = 0.0
    dt: float = 0.0                      # [s]
    #: The law's integral leaks at this rate [1/s] (0: a pure integral; a damping control's
    #: 1 / T, cop_balance_controller.baselines).
    integral_leak: float = 0.0

    @property
    def delay(self) -> float:
        """Total transport delay of the loop [s], the hold's dt/2 included."""
        return self.sensor_delay + self.command_delay + 0.5 * self.dt


def _lowpass(hz: float):
    """(numerator, denominator) of 1 / (s / (2 pi hz) + 1), or 1."""
    if hz <= 0.0:
        return np.array([1.0]), np.array([1.0])
    w = 2.0 * math.pi * hz
    return np.array([w]), np.array([1.0, w])


def _pade(T: float, order: int = 4):
    """(numerator, denominator) of the Pade approximation of exp(-s T)."""
    if T <= 0.0:
        return np.array([1.0]), np.array([1.0])
    c = [math.factorial(2 * order - k) * math.factorial(order)
         / (math.factorial(2 * order) * math.factorial(k) * math.factorial(order - k))
         for k in range(order + 1)]
    den = np.array([c[k] * T ** k for k in range(order, -1, -1)])
    num = np.array([c[k] * (-T) ** k for k in range(order, -1, -1)])
    return num, den


def _transfer(A: FloatArray, b: FloatArray, c: FloatArray) -> FloatArray:
    """Numerator of c^T (sI - A)^-1 b over det(sI - A) (highest power first), by
    det(sI - A + b c^T) = det(sI - A) (1 + c^T (sI - A)^-1 b)."""
    return np.polysub(np.poly(A - np.outer(b, c)), np.poly(A))[1:]


def observer_law_parts(lin: Dict[str, float], kp: float, kd: float, kf: float,
                       dyn: LoopDynamics):
    """C(s) = (num, den) of law (26) on the sway observer's estimate
    (cop_feedback.SwayObserver, its gains from the model at phi = 0: ``lin['M0']``,
    ``lin['dG0']``, else the operating point's ``lin``): u = -C(s) phi
    with the observer fed the measured phi and the law's own u, and the integral of -P where
    P = (a + c s^2) phi (through the CoP filter)."""
    M, dG, a, c = lin['M'], lin['dG'], lin['a'], lin['c']
    w = dyn.observer_pole
    M0, dG0 = lin.get('M0', M), lin.get('dG0', dG)
    L = np.array([3.0 * w, 3.0 * w ** 2 - dG0 / M0, M0 * w ** 3])
    A = np.array([[0.0, 1.0, 0.0], [-dG0 / M0, 0.0, 1.0 / M0], [0.0, 0.0, 0.0]])
    B = np.array([0.0, 1.0 / M0, 0.0])
    K = np.array([-kp, -kd, 0.0])
    # State (phi_hat, phi_dot_hat, d_hat, z): observer with u = K x_hat + K_f z, z' = -leak z - P
    # (a law without a CoP term has no z).
    n = 4 if kf != 0.0 else 3
    Ac = np.zeros((n, n))
    Ac[:3, :3] = A - np.outer(L, [1.0, 0.0, 0.0]) + np.outer(B, K)
    out = np.array([-kp, -kd, 0.0, kf][:n])
    n_P = np.zeros(1)
    if n == 4:
        Ac[:3, 3] = B * kf
        Ac[3, 3] = -dyn.integral_leak
        n_P = _transfer(Ac, np.array([0.0, 0.0, 0.0, -1.0]), out)  # measured P -> u
    n_y = _transfer(Ac, np.concatenate([L, np.zeros(n - 3)]), out)  # measured phi -> u
    nc, dc = _lowpass(dyn.cop_filter_hz)
    den = np.polymul(np.poly(Ac), dc)
    num = -np.polyadd(np.polymul(n_y, dc), np.polymul(np.polymul(n_P, [c, 0.0, a]), nc))
    return num, den


def loop_parts(lin: Dict[str, float], kp: float, kd: float, kf: float, dyn: LoopDynamics):
    """The loop gain L(s) = C(s) A(s) P(s) (delay apart) as polynomials (highest power first):
    C(s) = K_d s F_v(s) + K_p + K_f (a + c s^2) F_c(s) / (s + leak), the law (26) on the measured
    sway and CoP (with an observer: :func:`observer_law_parts`); A(s) = 1 / (T_a s + 1);
    P(s) = 1 / (M s^2 + dG). Returns (num, den)."""
    M, dG, a, c = lin['M'], lin['dG'], lin['a'], lin['c']
    a_den = np.array([dyn.actuator_time_constant, 1.0]) if dyn.actuator_time_constant > 0 \
        else np.array([1.0])
    if dyn.observer_pole > 0.0:
        c_num, c_den = observer_law_parts(lin, kp, kd, kf, dyn)
        return c_num, np.polymul(np.polymul(c_den, a_den), [M, 0.0, dG])
    nv, dv = _lowpass(dyn.velocity_filter_hz)
    nc, dc = _lowpass(dyn.cop_filter_hz)
    # The integrator (1 / (s + leak)); a law without a CoP term (K_f = 0) has none.
    integ = np.array([1.0, dyn.integral_leak]) if kf != 0.0 else np.array([1.0])
    # C = [K_d s nv dc (s + leak) + K_p dv dc (s + leak) + K_f (c s^2 + a) nc dv]
    #     / ((s + leak) dv dc)
    c_num = np.polyadd(np.polyadd(
        np.polymul(np.polymul([kd, 0.0], integ), np.polymul(nv, dc)),
        np.polymul(np.polymul([kp], integ), np.polymul(dv, dc))),
        np.polymul(kf * np.array([c, 0.0, a]), np.polymul(nc, dv)))
    c_den = np.polymul(integ, np.polymul(dv, dc))
    num = c_num
    den = np.polymul(np.polymul(c_den, a_den), [M, 0.0, dG])
    return num, den


def loop_poles(lin, kp, kd, kf, dyn: LoopDynamics, pade_order: int = 4) -> FloatArray:
    """Closed-loop poles [1/s] with the delays as Pade approximations: roots of
    den(s) D_pade(s) + num(s) N_pade(s). Without delays and filters these are
    :func:`closed_loop_poles`."""
    num, den = loop_parts(lin, kp, kd, kf, dyn)
    pn, pd = _pade(dyn.delay, pade_order)
    return np.roots(np.polyadd(np.polymul(den, pd), np.polymul(num, pn)))


def loop_response(lin, kp, kd, kf, dyn: LoopDynamics, w: FloatArray) -> FloatArray:
    """L(j w) with the exact delay exp(-j w T)."""
    num, den = loop_parts(lin, kp, kd, kf, dyn)
    s = 1j * np.asarray(w, float)
    return np.polyval(num, s) / np.polyval(den, s) * np.exp(-s * dyn.delay)


def margins(lin, kp, kd, kf, dyn: LoopDynamics) -> Dict[str, float]:
    """Phase margin [deg] at the gain crossover w_c [rad/s] (|L| = 1, the highest one), delay
    margin PM / w_c [s] (the extra delay the loop takes), and the gain margins at the phase
    crossovers (L = -1 real): ``gain_margin`` the factor the loop gain may grow by (the
    crossover above w_c), ``gain_reduction_margin`` the factor it may shrink by (below: the
    plant is open-loop unstable). nan where there is none."""
    w = np.logspace(-2, 4.5, 40000)
    L = loop_response(lin, kp, kd, kf, dyn, w)
    mag = np.abs(L)
    phase = np.unwrap(np.angle(L))
    # The phase of -1: the odd multiple of pi nearest to the phase at the crossover.
    above = np.nonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))[0]
    out = {'crossover_rad_s': math.nan, 'phase_margin_deg': math.nan,
           'delay_margin_s': math.nan, 'gain_margin': math.nan,
           'gain_reduction_margin': math.nan}
    if not len(above):
        return out
    k = above[-1]
    wc = float(w[k])
    ph = float(phase[k])
    minus_one = math.pi * (2 * math.floor((ph + math.pi) / (2 * math.pi)) - 1)
    pm = ph - minus_one
    out.update(crossover_rad_s=wc, phase_margin_deg=math.degrees(pm),
               delay_margin_s=pm / wc if pm > 0 else 0.0)
    cross = np.nonzero(np.diff(np.sign(phase - minus_one)) != 0)[0]
    up = [i for i in cross if w[i] > wc]
    down = [i for i in cross if w[i] < wc]
    if up:
        out['gain_margin'] = float(1.0 / mag[up[0]])
    if down:
        out['gain_reduction_margin'] = float(mag[down[-1]])
    return out


def stability_limit(lin, kp, kd, kf, dyn: LoopDynamics, field: str, hi: float = 1.0,
                    tol: float = 1e-5) -> float:
    """The smallest value of ``field`` (a LoopDynamics field, e.g. 'sensor_delay' or
    'actuator_time_constant') at which the closed loop (:func:`loop_poles`) is unstable,
    by bisection in [its present value, hi]; nan if stable up to hi."""
    from dataclasses import replace

    def unstable(v):
        return float(np.max(loop_poles(lin, kp, kd, kf, replace(dyn, **{field: v})).real)) >= 0

    lo = getattr(dyn, field)
    if unstable(lo):
        return lo
    if not unstable(hi):
        return math.nan
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    return hi
