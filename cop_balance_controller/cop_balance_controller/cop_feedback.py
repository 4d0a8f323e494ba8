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
from typing import Sequence, Tuple

import numpy as np

from cop_balance_controller.law import (check_numbers, clamp, IntegralLaw, INVALID_INPUT,
                                        LOW_LOAD, OK, StepResult)

__all__ = ['ANKLE_MODES', 'ControllerParams', 'CopBalanceController', 'cop_from_corners',
           'corner_positions',
           'distribute', 'distribute_pinv', 'INVALID_INPUT', 'jacobian', 'LOW_LOAD', 'OK',
           'StepResult', 'sway', 'SwayObserver']

ANKLE_MODES = ('distribute', 'free')


@dataclass(frozen=True)
class ControllerParams:
    """Gains, limits and geometry of the controller, named as the node's parameters.

    No defaults here: the parameters' declarations (``controller_params``, ``plants``) hold
    them, and ``plants.DoubleSupport.law_params`` builds this from a node's values
    (``paramspec.build``). joint_sign / joint_offset map the joint positions q of
    /joint_states (URDF convention, order right ankle, right hip, left hip, left ankle) to the
    paper's theta = sign * q + offset; they, the geometry and the effort limits come from the
    robot description (cop_balance_msgs_py.description).
    """

    joint_sign: Tuple[float, float, float, float]    # theta = sign * q + offset
    joint_offset: Tuple[float, float, float, float]  # [rad]
    x_f: float                 # ankle distance from the origin [m] (the robot description)
    l_f: float                 # ankle to the side edge of the foot [m]
    L: float                   # leg length [m]
    l_B: float                 # half hip distance [m]
    hip_effort_limit: float    # |tau| of a hip [N m] (at most the description's limit)
    ankle_effort_limit: float  # |tau| of an ankle [N m]
    kp: float                  # K_p [N m/rad]
    kd: float                  # K_d [N m s/rad]
    kf: float                  # K_f [N m/(m s)]
    phi_desired: float         # phi_d [rad]
    ankle_mode: str            # distribute | free
    ankle_margin: float        # fraction of the foot half-width the foot CoP may use
    integral_limit: float      # |int (P_d - P_CoP) dt| [m s]
    min_total_force: float     # F_all below this: CoP undefined [N]
    cop_margin: float          # P_d is clamped this far inside the support polygon [m]
    max_corner_force: float    # a corner force beyond this is a sensor fault [N]
    #: A corner force below this is a sensor fault [N]; between it and 0 it is a tared cell's
    #: offset and noise about zero, used as read.
    min_corner_force: float
    max_joint_speed: float     # a joint speed beyond this is a sensor fault [rad/s]
    max_joint_angle: float     # |q| beyond this is a sensor fault [rad]
    cop_filter_hz: float       # low-pass of the corner forces [Hz], 0: none
    velocity_filter_hz: float  # low-pass of phi_dot [Hz], 0: none
    #: Triple pole [1/s] of the sway observer (SwayObserver) whose phi and phi_dot the law
    #: uses instead of the encoders' (0: none, the encoders through velocity_filter_hz).
    observer_pole: float
    law: str                   # which law (plants.DoubleSupport.LAWS)
    # The baseline laws (cop_balance_controller.baselines).
    joint_kp: float            # joint PD stiffness [N m/rad]
    joint_kd: float            # joint PD damping [N m s/rad]
    move_time: float           # minimum-jerk move between static postures [s]
    zmp_damping: float         # D of the damping control [N m s/rad]
    zmp_time_constant: float   # T of the damping control [s]
    max_correction: float      # |delta| of the damping control [rad]

    def __post_init__(self) -> None:
        problems = check_numbers(
            self, ('kp', 'kd', 'kf', 'ankle_margin', 'hip_effort_limit', 'ankle_effort_limit',
                   'integral_limit', 'min_total_force', 'cop_margin', 'x_f', 'l_f', 'L', 'l_B',
                   'phi_desired', 'max_corner_force', 'max_joint_speed', 'max_joint_angle',
                   'cop_filter_hz', 'velocity_filter_hz', 'observer_pole', 'min_corner_force',
                   'joint_kp',
                   'joint_kd', 'move_time', 'zmp_damping', 'zmp_time_constant',
                   'max_correction'),
            signed=('phi_desired', 'min_corner_force'))
        for name in ('move_time', 'zmp_damping', 'zmp_time_constant'):
            if not problems and getattr(self, name) <= 0.0:
                problems.append(f'{name} must be > 0, got {getattr(self, name)!r}')
        if not problems and self.observer_pole > 0.0 and self.velocity_filter_hz > 0.0:
            problems.append('observer_pole and velocity_filter_hz exclude each other (the '
                            'observer gives phi_dot): set one of them to 0')
        if not problems and self.min_corner_force > 0.0:
            problems.append(f'min_corner_force must be <= 0, got {self.min_corner_force!r}')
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


def corner_positions(x_f: float, l_f: float) -> Tuple[float, float, float, float]:
    """The four edges' lateral positions of eq. (18) [m]: RO, RI, LI, LO."""
    return -(x_f + l_f), -(x_f - l_f), x_f - l_f, x_f + l_f


def cop_from_corners(F_RO: float, F_RI: float, F_LI: float, F_LO: float, x_f: float,
                     l_f: float) -> Tuple[float, float]:
    """P_CoP [m] of eq. (18) and F_all [N] of eq. (19) from the four vertical edge forces, NaN
    where F_all <= 0: contract.cell_cop at corner_positions (the reports' and the sim's true
    CoP), in the paper's form of eq. (18) - the same number to the last bits but one, and a
    seeded noisy run's borderline settling time moved by 0.6 s with the other summation
    order (tests/unit/test_estimation.py)."""
    F_all = F_RO + F_RI + F_LI + F_LO
    if not F_all > 0.0:
        return math.nan, F_all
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


def observer_model(model) -> Tuple[float, float]:
    """(M, dG) of the reduced model linearized at phi = 0 (model.linearize): what
    SwayObserver needs."""
    from cop_balance_controller.model import linearize
    lin = linearize(model, 0.0)
    return lin['M'], lin['dG']


class SwayObserver:
    """Observer of the sway on the reduced model (eq. 42 linearized at phi = 0):
    M phi_dd + dG phi = tau_phi + d, with d an unknown, slowly varying generalized force [N m]
    (an external force, the model's nonlinearity and errors). State (phi, phi_dot, d); input the
    tau_phi the law commanded; measurement phi from the encoders (eq. 25). Its error dynamics
    have a triple pole at -``pole`` [1/s]: with L = (l1, l2, l3) the characteristic polynomial
    of A - L C is s^3 + l1 s^2 + (dG / M + l2) s + l3 / M = (s + pole)^3.

    Why: the encoders' counts (0.38 mrad at 14 bit) and their finite-difference rate (0.38 rad/s
    per count at 1 kHz) reach tau_phi through K_p and K_d, and the CoP answers tau_phi at once
    (c / M of the linear model, about 20 mm per N m): a low-pass on phi_dot trades that noise
    for phase. The observer's rate comes from the model driven by the known tau_phi and is
    corrected by phi alone, so the count noise is filtered by the observer's poles while the
    response to tau_phi has no lag. Integrated with the step's dt (explicit Euler: stable for
    pole * dt < 2/3)."""

    def __init__(self, M: float, dG: float, pole: float) -> None:
        if not (M > 0.0 and pole > 0.0 and math.isfinite(dG)):
            raise ValueError(f'observer needs M > 0 and pole > 0, got M={M}, pole={pole}')
        self.M, self.dG, self.pole = M, dG, pole
        self.l1 = 3.0 * pole
        self.l2 = 3.0 * pole ** 2 - dG / M
        self.l3 = M * pole ** 3
        self.phi = self.phi_dot = self.d = 0.0
        self.started = False

    def reset(self, phi: float, phi_dot: float, tau_phi: float) -> None:
        """Start at rest under ``tau_phi`` [N m]: d balances it (phi_dd = 0)."""
        self.phi, self.phi_dot = phi, phi_dot
        self.d = self.dG * phi - tau_phi
        self.started = True

    def update(self, dt: float, phi_measured: float, tau_phi: float) -> Tuple[float, float]:
        """One step of dt [s] under the last commanded tau_phi [N m], corrected by the measured
        phi [rad]; returns the estimated (phi, phi_dot) [rad, rad/s]."""
        if not self.started:
            self.reset(phi_measured, 0.0, tau_phi)
        e = phi_measured - self.phi
        acc = (tau_phi - self.dG * self.phi + self.d) / self.M
        self.phi += dt * (self.phi_dot + self.l1 * e)
        self.phi_dot += dt * (acc + self.l2 * e)
        self.d += dt * self.l3 * e
        return self.phi, self.phi_dot


class CopBalanceController(IntegralLaw):
    """Stateful controller: holds the CoP-error integral of eq. (26).

    ``step`` never returns a non-finite torque: invalid input (non-finite, too negative or
    implausibly large values, dt <= 0) yields zero effort and leaves the integral untouched; a
    low total load yields damping only and no integration. After a low-load episode the integral
    is re-initialized from the state (:meth:`restart_from`) by the caller, so the torque does
    not jump when the load returns.
    """

    def __init__(self, params: ControllerParams, linear=None) -> None:
        #: (M, dG) of the reduced model at phi = 0, for the observer (None: no observer).
        self._linear = linear
        self.observer = None
        self._tau_phi = 0.0          # the last commanded tau_phi, the observer's input
        super().__init__(params)

    @classmethod
    def for_model(cls, params: ControllerParams, model) -> 'CopBalanceController':
        """The law for a robot's reduced model (its linearization, for the observer)."""
        return cls(params, observer_model(model))

    @staticmethod
    def loop_gains(params: ControllerParams, model,
                   at: float) -> Tuple[float, float, float, float]:
        """(K_p, K_d, K_f, integral leak) of the linearized loop with law (26)."""
        return params.kp, params.kd, params.kf, 0.0

    @staticmethod
    def gains_text(params: ControllerParams) -> str:
        """The gains, for the node's stability log line."""
        return f'gains kp={params.kp} kd={params.kd} kf={params.kf}'

    def _configure(self, params: ControllerParams) -> None:
        self._cop_limit = params.cop_limit()
        if params.observer_pole <= 0.0:
            self.observer = None
        elif self.observer is None or self.observer.pole != params.observer_pole:
            if self._linear is None:
                raise ValueError('observer_pole needs the reduced model: build the law with '
                                 'for_model')
            old = self.observer
            self.observer = SwayObserver(*self._linear, params.observer_pole)
            if old is not None and old.started:   # a new pole goes on from the estimate
                self.observer.phi, self.observer.phi_dot, self.observer.d = \
                    old.phi, old.phi_dot, old.d
                self.observer.started = True

    def cop(self, F: Sequence[float]) -> float:
        """P_CoP of eq. (18) for F = (F_RO, F_RI, F_LI, F_LO), or 0 below min_total_force."""
        p = self.params
        P_cop, F_all = cop_from_corners(*F, p.x_f, p.l_f)
        return P_cop if F_all > p.min_total_force else 0.0

    def theta(self, q: Sequence[float]) -> Tuple[float, float, float, float]:
        """The paper's joint angles from the /joint_states positions [rad]."""
        s, o = self.params.joint_sign, self.params.joint_offset
        return (s[0] * q[0] + o[0], s[1] * q[1] + o[1], s[2] * q[2] + o[2],
                s[3] * q[3] + o[3])

    def restart_from(self, q: Sequence[float], q_dot: Sequence[float],
                     tau_measured: Sequence[float]) -> float:
        """Bumpless (re)start: choose the integral so that law (26) reproduces the generalized
        force the joints apply now, tau_phi = J(theta)^T tau (eq. 34), i.e.
        K_f I = tau_phi + K_d phi_dot - K_p (phi_d - phi), capped at integral_limit.

        q, q_dot, tau_measured in /joint_states convention [rad, rad/s, N m]. Non-finite input
        or K_f = 0 leaves the integral at 0. Returns the new integral [m s].
        """
        p = self.params
        s = p.joint_sign
        try:
            theta = self.theta(q)
            phi, phi_dot = sway(theta, [s[i] * q_dot[i] for i in range(4)])
            J = jacobian(theta, p.L, p.l_B)
            tau_phi = sum(J[i] * s[i] * tau_measured[i] for i in range(4))
            if self.observer is not None:
                # The observer starts at rest under the measured tau_phi (its rate at 0: a
                # finite-difference rate is mostly count noise).
                self.observer.reset(phi, 0.0, tau_phi)
                phi_dot = 0.0
            self._tau_phi = tau_phi
            value = (tau_phi + p.kd * phi_dot - p.kp * (p.phi_desired - phi)) / p.kf
        except (TypeError, ValueError, IndexError, ZeroDivisionError):
            value = math.nan
        return self._start_integral(value)

    def _measured(self, dt: float, q, q_dot, F):
        """The paper's angles and rates, the sway phi and its rate (eq. 25) and the corner
        forces, through the law's filters (valid input)."""
        p = self.params
        s = p.joint_sign
        theta = self.theta(q)
        theta_dot = [s[i] * q_dot[i] for i in range(4)]
        phi, phi_dot = sway(theta, theta_dot)
        if p.cop_filter_hz > 0.0 or p.velocity_filter_hz > 0.0:
            F = self.force_filter(F, dt)
            phi_dot = self.rate_filter((phi_dot,), dt)[0]
        if self.observer is not None:
            phi, phi_dot = self.observer.update(dt, phi, self._tau_phi)
        return theta, theta_dot, phi, phi_dot, F

    def _invalid(self, P_d: float) -> StepResult:
        """The answer to invalid input: zero effort, the integral untouched."""
        self._tau_phi = 0.0
        return StepResult((0.0, 0.0, 0.0, 0.0), math.nan, P_d, math.nan, math.nan, math.nan,
                          0.0, self.integral, INVALID_INPUT, False)

    def _valid(self, dt, q, q_dot, F, P_d) -> bool:
        """All inputs finite and plausible (a sensor fault otherwise)."""
        p = self.params
        try:
            if len(q) != 4 or len(q_dot) != 4 or len(F) != 4:
                return False
            # A sum is non-finite iff a term is NaN or infinite (or so large that it overflows,
            # an implausible input too).
            if not (math.isfinite(dt + P_d + sum(q) + sum(q_dot) + sum(F)) and dt > 0.0):
                return False
            return (min(F) >= p.min_corner_force and max(F) <= p.max_corner_force
                    and max(map(abs, q_dot)) <= p.max_joint_speed
                    and max(map(abs, q)) <= p.max_joint_angle)
        except TypeError:  # not numbers
            return False

    def step(self, dt: float, q: Sequence[float], q_dot: Sequence[float],
             F: Sequence[float], P_d: float) -> StepResult:
        """One control step.

        dt [s]; q, q_dot: joint positions [rad] and velocities [rad/s] in /joint_states convention,
        order right_ankle, right_hip, left_hip, left_ankle; F: vertical forces [N] at the corners
        RO, RI, LI, LO; P_d: desired CoP [m].
        """
        p = self.params
        if not self._valid(dt, q, q_dot, F, P_d):
            return self._invalid(P_d)
        theta, _, phi, phi_dot, F = self._measured(dt, q, q_dot, F)
        P_d = clamp(P_d, self._cop_limit)
        J = jacobian(theta, p.L, p.l_B)
        F_all = F[0] + F[1] + F[2] + F[3]                                        # eq. (19)
        if F_all < p.min_total_force or F_all <= 0.0:
            # CoP undefined (robot lifted): damping only, the integral frozen.
            tau, _ = distribute(-p.kd * phi_dot, J, 'free', 0.0, 0.0)
            tau, _ = self._clip(tau)
            return self._result(tau, math.nan, P_d, F_all, phi, phi_dot, LOW_LOAD, False, J)
        P_cop, F_all = cop_from_corners(*F, p.x_f, p.l_f)                        # eq. (18)
        error = P_d - P_cop
        candidate = clamp(self.integral + error * dt, p.integral_limit)
        tau_phi = -p.kd * phi_dot + p.kp * (p.phi_desired - phi) + p.kf * candidate  # eq. (26)
        margin = p.ankle_margin * p.l_f
        tau, limited = distribute(tau_phi, J, p.ankle_mode, margin * (F[0] + F[1]),
                                  margin * (F[2] + F[3]))
        tau, clipped = self._clip(tau)
        if clipped and (error * p.kf) * tau_phi > 0.0:
            # Conditional integration (anti-windup): keep the integral while the efforts saturate
            # and the error would drive them further.
            candidate = self.integral
        self.integral = candidate
        return self._result(tau, P_cop, P_d, F_all, phi, phi_dot, OK, limited or clipped, J,
                            clipped)

    def _clip(self, tau: Sequence[float]) -> Tuple[Tuple[float, ...], bool]:
        """Efforts clipped to the ankle and hip limits, and whether any was cut."""
        p = self.params
        limits = (p.ankle_effort_limit, p.hip_effort_limit, p.hip_effort_limit,
                  p.ankle_effort_limit)
        clipped = (clamp(tau[0], limits[0]), clamp(tau[1], limits[1]),
                   clamp(tau[2], limits[2]), clamp(tau[3], limits[3]))
        return clipped, clipped != tuple(tau)

    def _result(self, tau, P_cop, P_d, F_all, phi, phi_dot, status, saturated, J,
                clipped=False) -> StepResult:
        """The step's outputs; tau_phi is what the clipped torques produce (eq. 34)."""
        s = self.params.joint_sign
        tau_phi = J[0] * tau[0] + J[1] * tau[1] + J[2] * tau[2] + J[3] * tau[3]
        self._tau_phi = tau_phi
        return StepResult((s[0] * tau[0], s[1] * tau[1], s[2] * tau[2], s[3] * tau[3]), P_cop,
                          P_d, F_all, phi, phi_dot, tau_phi, self.integral, status, saturated,
                          clipped)
