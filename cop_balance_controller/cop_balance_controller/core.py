"""CoP feedback balance controller of Ito et al. (IFAC 2003), section 3 - the functional core.

No ROS here: plain floats in, plain floats out, one call per control step (``step(dt, ...)``).
Scalar ``math`` is used on the hot path because the arrays are four long and numpy's per-call
overhead (about 1 us) would dominate; numpy is used only for the reference (pinv) version.

Symbols follow the paper: ``P_cop`` (eq. 18), ``F_all`` (eq. 19), ``phi`` (eq. 25), ``tau_phi``
(eq. 26), ``J`` (eqs. 30-33, with the lengths corrected as derived in the design notes:
J1 = 2 l_B sin(theta_LH), J2 = L sin(theta_LH + theta_RH), J3 = 2 l_B sin(theta_RH)),
joint torques by eq. (35) with the ankle torques limited so that no foot rolls.
Angles in rad, lengths in m, forces in N, torques in N m, time in s.
"""

from dataclasses import dataclass
import math
from typing import NamedTuple, Sequence, Tuple

import numpy as np

ANKLE_MODES = ('distribute', 'free')

# Status codes of a step (also used by the node for its log and diagnostics).
OK = 'ok'
LOW_LOAD = 'low_load'            # F_all below min_total_force: CoP undefined, no integration
INVALID_INPUT = 'invalid_input'  # a non-finite or out-of-range input: safe command only


@dataclass(frozen=True)
class ControllerParams:
    """Gains, limits and geometry of the controller (copied from ROS parameters).

    joint_sign / joint_offset map the joint positions q of /joint_states (URDF convention, order
    right_ankle, right_hip, left_hip, left_ankle) to the paper's theta = sign * q + offset.
    """

    joint_sign: Tuple[float, float, float, float]    # from the contract (JOINT_SIGN)
    joint_offset: Tuple[float, float, float, float]  # from the contract (JOINT_OFFSET)
    kp: float = 81.89          # K_p [N m/rad]
    kd: float = 14.59          # K_d [N m s/rad]
    kf: float = 787.5          # K_f [N m/(m s)]
    phi_desired: float = 0.0   # phi_d [rad]
    ankle_mode: str = 'distribute'
    ankle_margin: float = 0.8  # fraction of the foot half-width the foot CoP may use
    hip_effort_limit: float = 20.0    # |tau| of a hip [N m]
    ankle_effort_limit: float = 5.0   # |tau| of an ankle [N m]
    integral_limit: float = 0.05      # |int (P_d - P_CoP) dt| [m s]
    min_total_force: float = 5.0      # F_all below this: CoP undefined [N]
    cop_margin: float = 0.005         # P_d is clamped this far inside the support polygon [m]
    max_corner_force: float = 1000.0  # a corner force beyond this is a sensor fault [N]
    max_joint_speed: float = 100.0    # a joint speed beyond this is a sensor fault [rad/s]
    max_joint_angle: float = 6.2832   # |q| beyond this is a sensor fault [rad]
    x_f: float = 0.0969929            # ankle distance from the origin [m]
    l_f: float = 0.03                 # ankle to the side edge of the foot [m]
    L: float = 0.34                   # leg length [m]
    l_B: float = 0.08                 # half hip distance [m]

    def __post_init__(self) -> None:
        problems = []
        for name in ('kp', 'kd', 'kf', 'ankle_margin', 'hip_effort_limit', 'ankle_effort_limit',
                     'integral_limit', 'min_total_force', 'cop_margin', 'x_f', 'l_f', 'L', 'l_B',
                     'phi_desired', 'max_corner_force', 'max_joint_speed', 'max_joint_angle'):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                problems.append(f'{name} must be a finite number, got {value!r}')
            elif name != 'phi_desired' and value < 0.0:
                problems.append(f'{name} must be >= 0, got {value!r}')
        if self.ankle_mode not in ANKLE_MODES:
            problems.append(f'ankle_mode must be one of {ANKLE_MODES}, got {self.ankle_mode!r}')
        if not 0.0 <= self.ankle_margin <= 1.0:
            problems.append(f'ankle_margin must be in [0, 1], got {self.ankle_margin!r}')
        if len(self.joint_sign) != 4 or len(self.joint_offset) != 4:
            problems.append('joint_sign and joint_offset need 4 entries')
        if problems:
            raise ValueError('; '.join(problems))

    def cop_limit(self) -> float:
        """Largest |P_d| [m] the joint torques can produce, less cop_margin.

        The total CoP is the load-weighted mean of the two feet's CoPs, and a foot's CoP sits
        where its ankle torque puts it: with ``distribute`` the ankle limit keeps it within
        ankle_margin * l_f of the ankle (inside the foot's edge at l_f), with ``free`` ankles at
        the ankle. So the reachable CoP is +/-(x_f + ankle_margin l_f), resp. +/- x_f; a target
        beyond it could only wind the integral up to its cap."""
        reach = self.ankle_margin * self.l_f if self.ankle_mode == 'distribute' else 0.0
        return max(self.x_f + reach - self.cop_margin, 0.0)


def cop_from_corners(F_RO: float, F_RI: float, F_LI: float, F_LO: float, x_f: float,
                     l_f: float) -> Tuple[float, float]:
    """P_CoP [m] of eq. (18) and F_all [N] of eq. (19) from the four vertical edge forces."""
    F_all = F_RO + F_RI + F_LI + F_LO
    P_cop = ((F_LO - F_RO) * (x_f + l_f) + (F_LI - F_RI) * (x_f - l_f)) / F_all
    return P_cop, F_all


def sway(theta: Sequence[float], theta_dot: Sequence[float]) -> Tuple[float, float]:
    """phi = (theta_RA - theta_LA)/2 (eq. 25) and its rate [rad, rad/s]."""
    return 0.5 * (theta[0] - theta[3]), 0.5 * (theta_dot[0] - theta_dot[3])


def jacobian(theta: Sequence[float], L: float, l_B: float) -> Tuple[float, float, float, float]:
    """J(theta) = d theta / d phi of eq. (30) on the closed chain, corrected lengths (see module
    docstring). Dimensionless."""
    J1 = 2.0 * l_B * math.sin(theta[2])
    J2 = L * math.sin(theta[2] + theta[1])
    J3 = 2.0 * l_B * math.sin(theta[1])
    k = 2.0 / (J1 + J3)
    return k * J1, k * (J1 - J2), k * (J2 - J3), -k * J3


def distribute(tau_phi: float, J: Sequence[float], ankle_mode: str, ankle_limit_R: float,
               ankle_limit_L: float) -> Tuple[Tuple[float, float, float, float], bool]:
    """Joint torques tau = [tau_RA, tau_RH, tau_LH, tau_LA] with J^T tau = tau_phi (eqs. 34-35).

    'distribute': the minimum-norm solution (J^T)^* tau_phi = J tau_phi / |J|^2; an ankle torque
    beyond its limit is clipped and the hips take the rest in their minimum-norm split. This is
    eq. (35) with the null-space vector p chosen so the limit holds. 'free': ankles at zero, hips
    only (the robot of section 5). Returns the torques and whether an ankle limit was active.
    """
    J_RA, J_RH, J_LH, J_LA = J
    hips_sq = J_RH * J_RH + J_LH * J_LH
    if ankle_mode == 'free':
        t_RA = t_LA = 0.0
        limited = False
    else:
        scale = tau_phi / (hips_sq + J_RA * J_RA + J_LA * J_LA)
        t_RA, t_LA = J_RA * scale, J_LA * scale
        limited = False
        if t_RA > ankle_limit_R or t_RA < -ankle_limit_R:
            t_RA = math.copysign(ankle_limit_R, t_RA)
            limited = True
        if t_LA > ankle_limit_L or t_LA < -ankle_limit_L:
            t_LA = math.copysign(ankle_limit_L, t_LA)
            limited = True
    rest = (tau_phi - J_RA * t_RA - J_LA * t_LA) / hips_sq
    return (t_RA, J_RH * rest, J_LH * rest, t_LA), limited


def distribute_pinv(tau_phi: float, J: Sequence[float], ankle_mode: str, ankle_limit_R: float,
                    ankle_limit_L: float) -> Tuple[np.ndarray, bool]:
    """Reference implementation of :func:`distribute` with ``np.linalg.pinv`` (eq. 35 verbatim):
    tau = (J^T)^* tau_phi + (I - (J^T)^* J^T) p, p chosen to clip the ankles. For tests and the
    benchmark only."""
    Jt = np.asarray(J, dtype=float).reshape(1, 4)
    if ankle_mode == 'free':
        Jh = Jt[:, 1:3]
        tau = np.zeros(4)
        tau[1:3] = (np.linalg.pinv(Jh) * tau_phi).ravel()
        return tau, False
    pinv = np.linalg.pinv(Jt)
    tau = (pinv * tau_phi).ravel()
    lim = np.array([ankle_limit_R, ankle_limit_L])
    ankles = tau[[0, 3]]
    clipped = np.clip(ankles, -lim, lim)
    if np.array_equal(clipped, ankles):
        return tau, False
    # Null-space correction: choose p so the ankles hit the clipped values, hips minimum norm.
    N = np.eye(4) - pinv @ Jt
    target = tau.copy()
    target[[0, 3]] = clipped
    rest = tau_phi - Jt[0, 0] * clipped[0] - Jt[0, 3] * clipped[1]
    target[1:3] = (np.linalg.pinv(Jt[:, 1:3]) * rest).ravel()
    p = np.linalg.lstsq(N, target - tau, rcond=None)[0]
    return tau + N @ p, True


class StepResult(NamedTuple):
    """Outputs of one control step."""

    tau: Tuple[float, float, float, float]  # joint efforts in /joint_states convention [N m]
    P_cop: float        # measured CoP, eq. (18) [m] (nan when undefined)
    P_d: float          # desired CoP after clamping to the support polygon [m]
    F_all: float        # total vertical force, eq. (19) [N]
    phi: float          # sway, eq. (25) [rad]
    phi_dot: float      # [rad/s]
    tau_phi: float      # generalized force actually produced, eq. (34) [N m]
    integral: float     # int (P_d - P_CoP) dt [m s]
    status: str         # OK, LOW_LOAD or INVALID_INPUT
    saturated: bool     # an effort or ankle limit was active
    clipped: bool = False  # an effort limit cut the torques (the integral was held)


_new_tuple = tuple.__new__


class CopBalanceController:
    """Stateful controller: holds the CoP-error integral of eq. (26).

    ``step`` never returns a non-finite torque: invalid input (non-finite, negative or
    implausibly large values, dt <= 0) yields zero effort and leaves the integral untouched; a
    low total load yields damping only and no integration. After a low-load episode the integral
    is re-initialized from the state (:meth:`restart_from`) by the caller, so the torque does
    not jump when the load returns.
    """

    def __init__(self, params: ControllerParams) -> None:
        self.integral = 0.0
        self.set_params(params)

    def reset(self, integral: float = 0.0) -> None:
        """Reset the integral state [m s]."""
        self.integral = float(integral)

    def cop(self, F: Sequence[float]) -> float:
        """P_CoP of eq. (18) for F = (F_RO, F_RI, F_LI, F_LO), or 0 below min_total_force."""
        p = self.params
        F_all = F[0] + F[1] + F[2] + F[3]
        if not F_all > p.min_total_force:
            return 0.0
        return ((F[3] - F[0]) * (p.x_f + p.l_f) + (F[2] - F[1]) * (p.x_f - p.l_f)) / F_all

    def restart_from(self, q: Sequence[float], q_dot: Sequence[float],
                     tau_measured: Sequence[float]) -> float:
        """Bumpless (re)start: choose the integral so that law (26) reproduces the generalized
        force the joints apply now, tau_phi = J(theta)^T tau (eq. 34), i.e.
        K_f I = tau_phi + K_d phi_dot - K_p (phi_d - phi), capped at integral_limit.

        q, q_dot, tau_measured in /joint_states convention [rad, rad/s, N m]. Non-finite input
        or K_f = 0 leaves the integral at 0. Returns the new integral [m s].
        """
        p = self.params
        s, o = p.joint_sign, p.joint_offset
        try:
            theta = [s[i] * q[i] + o[i] for i in range(4)]
            phi = 0.5 * (theta[0] - theta[3])
            phi_dot = 0.5 * (s[0] * q_dot[0] - s[3] * q_dot[3])
            J = jacobian(theta, p.L, p.l_B)
            tau_phi = sum(J[i] * s[i] * tau_measured[i] for i in range(4))
            value = (tau_phi + p.kd * phi_dot - p.kp * (p.phi_desired - phi)) / p.kf
        except (TypeError, ValueError, IndexError, ZeroDivisionError):
            value = math.nan
        if not math.isfinite(value):
            value = 0.0
        lim = p.integral_limit
        self.integral = lim if value > lim else (-lim if value < -lim else value)
        return self.integral

    def set_params(self, params: ControllerParams) -> None:
        """Swap parameters between steps, bumplessly: when K_f changes the integral is rescaled
        so that its torque K_f * integral (which holds G(phi) at rest) stays the same."""
        old = getattr(self, 'params', None)
        if old is not None and params.kf != old.kf and params.kf > 0.0:
            scaled = self.integral * old.kf / params.kf
            lim = params.integral_limit
            self.integral = lim if scaled > lim else (-lim if scaled < -lim else scaled)
        self.params = params
        self._cop_limit = params.cop_limit()
        self._effort_limits = (params.ankle_effort_limit, params.hip_effort_limit)
        # The constants of step() in one tuple: one unpack instead of ~20 attribute reads.
        p = params
        self._k = (p.max_corner_force, p.max_joint_speed, p.max_joint_angle, *p.joint_sign,
                   *p.joint_offset, p.L, p.l_B, p.min_total_force, p.x_f + p.l_f,
                   p.x_f - p.l_f, p.integral_limit, p.kp, p.kd, p.kf, p.phi_desired,
                   p.ankle_margin * p.l_f, p.ankle_mode)

    def step(self, dt: float, q: Sequence[float], q_dot: Sequence[float],
             F: Sequence[float], P_d: float) -> StepResult:
        """One control step.

        dt [s]; q, q_dot: joint positions [rad] and velocities [rad/s] in /joint_states convention,
        order right_ankle, right_hip, left_hip, left_ankle; F: vertical forces [N] at the corners
        RO, RI, LI, LO; P_d: desired CoP [m].
        """
        (f, v, a, s0, s1, s2, s3, o0, o1, o2, o3, L, l_B, F_min, x_out, x_in, i_lim, kp, kd, kf,
         phi_d, m, ankle_mode) = self._k
        try:
            q0, q1, q2, q3 = q
            w0, w1, w2, w3 = q_dot
            F_RO, F_RI, F_LI, F_LO = F
            # One sum is non-finite iff any term is NaN/inf (or so huge that it overflows,
            # which is a bad input too): a cheaper test than 14 isfinite calls.
            total = dt + P_d + q0 + q1 + q2 + q3 + w0 + w1 + w2 + w3 + F_RO + F_RI + F_LI + F_LO
            valid = math.isfinite(total) and dt > 0.0 \
                and 0.0 <= F_RO <= f and 0.0 <= F_RI <= f and 0.0 <= F_LI <= f \
                and 0.0 <= F_LO <= f and -v <= w0 <= v and -v <= w1 <= v and -v <= w2 <= v \
                and -v <= w3 <= v and -a <= q0 <= a and -a <= q1 <= a and -a <= q2 <= a \
                and -a <= q3 <= a
        except (TypeError, ValueError):  # wrong lengths or not numbers
            valid = False
        if not valid:
            return StepResult((0.0, 0.0, 0.0, 0.0), math.nan, P_d, math.nan, math.nan, math.nan,
                              0.0, self.integral, INVALID_INPUT, False)
        theta = (s0 * q0 + o0, s1 * q1 + o1, s2 * q2 + o2, s3 * q3 + o3)
        phi = 0.5 * (theta[0] - theta[3])              # eq. (25)
        phi_dot = 0.5 * (s0 * w0 - s3 * w3)
        limit = self._cop_limit
        P_d = limit if P_d > limit else (-limit if P_d < -limit else P_d)
        F_all = F_RO + F_RI + F_LI + F_LO             # eq. (19)
        J = jacobian(theta, L, l_B)
        if F_all < F_min:
            # CoP undefined (robot lifted): damping only, the integral frozen.
            tau_phi = -kd * phi_dot
            tau_t, _ = self._clip(distribute(tau_phi, J, 'free', 0.0, 0.0)[0])
            return self._finish(tau_t, math.nan, P_d, F_all, phi, phi_dot, LOW_LOAD, False, J)
        P_cop = ((F_LO - F_RO) * x_out + (F_LI - F_RI) * x_in) / F_all   # eq. (18)
        error = P_d - P_cop
        candidate = self.integral + error * dt
        candidate = i_lim if candidate > i_lim else (-i_lim if candidate < -i_lim else candidate)
        tau_phi = -kd * phi_dot + kp * (phi_d - phi) + kf * candidate  # eq. (26)
        tau_t, limited = distribute(tau_phi, J, ankle_mode, m * (F_RO + F_RI), m * (F_LI + F_LO))
        tau_t, clipped = self._clip(tau_t)
        saturated = limited or clipped
        if clipped and (error * kf) * tau_phi > 0.0:
            # Conditional integration (anti-windup): keep the integral while the efforts saturate
            # and the error would drive them further.
            candidate = self.integral
        self.integral = candidate
        return self._finish(tau_t, P_cop, P_d, F_all, phi, phi_dot, OK, saturated, J, clipped)

    def _clip(self, tau_t):
        """Efforts clipped to the limits, and whether any was cut (conditional expressions:
        a third of the time of min/max calls, the step's largest share)."""
        a, h = self._effort_limits
        t0, t1, t2, t3 = tau_t
        clipped = not (-a <= t0 <= a and -h <= t1 <= h and -h <= t2 <= h and -a <= t3 <= a)
        if clipped:
            t0 = a if t0 > a else (-a if t0 < -a else t0)
            t1 = h if t1 > h else (-h if t1 < -h else t1)
            t2 = h if t2 > h else (-h if t2 < -h else t2)
            t3 = a if t3 > a else (-a if t3 < -a else t3)
        return (t0, t1, t2, t3), clipped

    def _finish(self, tau_t, P_cop, P_d, F_all, phi, phi_dot, status, saturated, J,
                clipped=False):
        s0, s1, s2, s3 = self.params.joint_sign
        t0, t1, t2, t3 = tau_t
        tau_phi = J[0] * t0 + J[1] * t1 + J[2] * t2 + J[3] * t3    # eq. (34)
        # tuple.__new__ builds the NamedTuple without its Python-level __new__ (0.15 us of ~5).
        return _new_tuple(StepResult, ((s0 * t0, s1 * t1, s2 * t2, s3 * t3), P_cop, P_d, F_all,
                                       phi, phi_dot, tau_phi, self.integral, status, saturated,
                                       clipped))
