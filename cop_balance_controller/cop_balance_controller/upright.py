"""Upright posture control of section 2 (Ito et al., IFAC 2003) - the functional core.

Sagittal model (Fig. 1a): a body (mass M, inertia I about the ankle, CoG at L above it) on a
symmetric foot (mass m, ankle at its middle at zero height, heel and toe at -l and +l) with two
load cells F_H, F_T, the ankle torque tau as input and an unknown constant external force
(F_x, F_y) on the body. theta is the body lean from the vertical, positive towards the toe; a
positive tau accelerates theta positive (eq. 1).

Control law eq. (4), tau = -K_d theta_dot + K_p (theta_d - theta) + K_f int (F_H - F_T) dt,
written for a desired CoP P_d as in eq. (17): with P_CoP = l (F_T - F_H) / (F_H + F_T)
(eq. 14) the integrand is (F_H - F_T) - (F_H - F_T)_d, (F_H - F_T)_d = -P_d (F_H + F_T) / l, so
P_d = 0 is eq. (4) exactly and any P_d is eq. (17) with K'_f = K_f / K_w. No ROS, no numpy on
the hot path; same step / restart_from / set_params interface as the double-support core.
Units: rad, rad/s, N, m, N m, s; K_p [N m/rad], K_d [N m s/rad], K_f [m/s].
"""

from dataclasses import dataclass
import math
from typing import Dict, Sequence, Tuple

import numpy as np

from cop_balance_controller.law import (check_numbers, clamp, IntegralLaw, INVALID_INPUT,
                                        LOW_LOAD, OK, StepResult)
from cop_balance_controller.model import upright_characteristic_polynomial, upright_conditions


@dataclass(frozen=True)
class UprightParams:
    """Gains, limits and geometry of the upright controller, named as the node's parameters
    (no defaults here: ``plants.Upright.law_params`` builds it from a node's values)."""

    l: float                    # ankle to heel / toe [m] (the robot description)
    ankle_effort_limit: float   # |tau| [N m] (at most the description's limit)
    kp: float                   # K_p [N m/rad]
    kd: float                   # K_d [N m s/rad]
    kf: float                   # K_f [m/s] on int (F_H - F_T) dt [N s]
    theta_desired: float        # theta_d [rad]
    integral_limit: float       # |int (F_H - F_T) dt| [N s]
    min_total_force: float      # F_H + F_T below this: CoP undefined [N]
    cop_margin: float           # P_d kept this far inside [-l, l] [m]
    max_corner_force: float     # a load cell beyond this is a sensor fault [N]
    min_corner_force: float     # below this too; between it and 0: offset and noise [N]
    max_joint_speed: float      # |theta_dot| beyond this is a sensor fault [rad/s]
    max_joint_angle: float      # |theta| beyond this is a sensor fault [rad]
    cop_filter_hz: float        # low-pass of F_H, F_T [Hz], 0: none
    velocity_filter_hz: float   # low-pass of theta_dot [Hz], 0: none

    def __post_init__(self) -> None:
        problems = check_numbers(
            self, ('kp', 'kd', 'kf', 'theta_desired', 'ankle_effort_limit', 'integral_limit',
                   'min_total_force', 'cop_margin', 'l', 'max_corner_force', 'max_joint_speed',
                   'max_joint_angle', 'cop_filter_hz', 'velocity_filter_hz', 'min_corner_force'),
            signed=('theta_desired', 'min_corner_force'))
        if not problems and self.l <= 0.0:
            problems.append('l must be > 0')
        if not problems and self.min_corner_force > 0.0:
            problems.append(f'min_corner_force must be <= 0, got {self.min_corner_force!r}')
        if problems:
            raise ValueError('; '.join(problems))


def cop_heel_toe(F_H: float, F_T: float, l: float) -> Tuple[float, float]:
    """P_CoP [m] of eq. (14) (from the ankle, + towards the toe) and F_H + F_T [N]."""
    F_all = F_H + F_T
    return l * (F_T - F_H) / F_all, F_all


def load_amplitude(M: float, g: float, F_x: float, F_y: float) -> float:
    """A of eq. (2): sqrt((M g - F_y)^2 + F_x^2) [N]."""
    return math.hypot(M * g - F_y, F_x)


def theta_f(M: float, g: float, F_x: float, F_y: float) -> float:
    """The balanced lean of eq. (3): sin theta_f = -F_x / A, cos theta_f = (M g - F_y) / A."""
    return math.atan2(-F_x, M * g - F_y)


def upright_gains(I: float, L: float, l: float, A: float, pole: float
                  ) -> Tuple[float, float, float]:
    """K_p, K_d, K_f placing a triple pole at s = -pole [1/s] on the characteristic polynomial
    I l s^3 + (l K_d - I K_f) s^2 + l (K_p - A L) s + A L K_f (matching s^3 + 3a s^2 + 3a^2 s +
    a^3 after dividing by I l): K_f = a^3 I l / (A L), K_p = A L + 3 a^2 I,
    K_d = I (3 a + K_f / l)."""
    a = float(pole)
    kf = a ** 3 * I * l / (A * L)
    kp = A * L + 3.0 * a * a * I
    kd = I * (3.0 * a + kf / l)
    return kp, kd, kf


def poles(A: float, L: float, I: float, l: float, kp: float, kd: float, kf: float
          ) -> np.ndarray:
    """Roots of the characteristic polynomial of the linearized loop (9), (12)."""
    return np.roots(upright_characteristic_polynomial(A, L, I, l, kp, kd, kf))


def theorem_report(A: float, L: float, I: float, l: float, kp: float, kd: float,
                   kf: float) -> Dict:
    """Poles, the dominant one, and conditions (5)-(7) for one gain set."""
    p = poles(A, L, I, l, kp, kd, kf)
    worst = max(p, key=lambda z: z.real)
    return {'poles': p, 'worst': complex(worst), 'max_real': float(worst.real),
            'conditions': upright_conditions(A, L, I, l, kp, kd, kf)}


class UprightController(IntegralLaw):
    """Stateful controller for eq. (4)/(17): holds tau_f = int (F_H - F_T - D_d) dt (eq. 8).

    step(dt, q, q_dot, F, P_d) with q = (theta,), q_dot = (theta_dot,), F = (F_H, F_T), like
    the double-support core; invalid input gives zero torque, low load damping only.
    """

    @staticmethod
    def gains_text(params: UprightParams) -> str:
        """The gains, for the node's stability log line."""
        return f'gains kp={params.kp} kd={params.kd} kf={params.kf}'

    def _configure(self, params: UprightParams) -> None:
        self._cop_limit = max(params.l - params.cop_margin, 0.0)

    def cop(self, F: Sequence[float]) -> float:
        """P_CoP of eq. (14) for F = (F_H, F_T), or 0 below min_total_force."""
        F_H, F_T = F
        F_all = F_H + F_T
        return self.params.l * (F_T - F_H) / F_all if F_all > self.params.min_total_force \
            else 0.0

    def restart_from(self, q: Sequence[float], q_dot: Sequence[float],
                     tau_measured: Sequence[float]) -> float:
        """Bumpless (re)start: K_f tau_f = tau + K_d theta_dot - K_p (theta_d - theta)."""
        p = self.params
        try:
            value = (tau_measured[0] + p.kd * q_dot[0] - p.kp * (p.theta_desired - q[0])) / p.kf
        except (TypeError, ValueError, IndexError, ZeroDivisionError):
            value = math.nan
        return self._start_integral(value)

    def step(self, dt: float, q: Sequence[float], q_dot: Sequence[float],
             F: Sequence[float], P_d: float) -> StepResult:
        p = self.params
        try:
            (theta,), (theta_dot,), (F_H, F_T) = q, q_dot, F
            total = dt + P_d + theta + theta_dot + F_H + F_T
            valid = math.isfinite(total) and dt > 0.0 \
                and p.min_corner_force <= F_H <= p.max_corner_force \
                and p.min_corner_force <= F_T <= p.max_corner_force \
                and abs(theta_dot) <= p.max_joint_speed and abs(theta) <= p.max_joint_angle
        except (TypeError, ValueError):
            valid = False
        if not valid:
            return StepResult((0.0,), math.nan, P_d, math.nan, math.nan, math.nan, 0.0,
                              self.integral, INVALID_INPUT, False)
        if p.cop_filter_hz > 0.0 or p.velocity_filter_hz > 0.0:
            F_H, F_T = self.force_filter((F_H, F_T), dt)
            theta_dot = self.rate_filter((theta_dot,), dt)[0]
        P_d = clamp(P_d, self._cop_limit)
        F_all = F_H + F_T
        if F_all < p.min_total_force or F_all <= 0.0:
            tau, clipped = self._clip(-p.kd * theta_dot)
            return StepResult((tau,), math.nan, P_d, F_all, theta, theta_dot, tau,
                              self.integral, LOW_LOAD, clipped, clipped)
        P_cop = p.l * (F_T - F_H) / F_all                       # eq. (14)
        error = (F_H - F_T) + P_d * F_all / p.l                 # (F_H - F_T) - (F_H - F_T)_d
        candidate = clamp(self.integral + error * dt, p.integral_limit)
        tau = -p.kd * theta_dot + p.kp * (p.theta_desired - theta) + p.kf * candidate  # eq. (4)
        tau, clipped = self._clip(tau)
        if clipped and error * p.kf * tau > 0.0:
            candidate = self.integral   # anti-windup: hold while saturated and pushing on
        self.integral = candidate
        return StepResult((tau,), P_cop, P_d, F_all, theta, theta_dot, tau, self.integral, OK,
                          clipped, clipped)

    def _clip(self, tau: float) -> Tuple[float, bool]:
        out = clamp(tau, self.params.ankle_effort_limit)
        return out, out != tau
