"""The balance-law interface the nodes use, and what the laws share (no ROS, no numpy).

A law holds one state, the integral of its force-feedback term (eq. 26: of the CoP error; eq. 4:
of F_H - F_T), and answers one call per control step, ``step(dt, q, q_dot, F, P_d)``, with
plain floats in and out. The controller node, the replay and the studies only use
:class:`BalanceLaw`; which law runs is the plant model's choice (:mod:`plants`).
"""

import math
from typing import NamedTuple, Protocol, Sequence, Tuple

# Status codes of a step (also used by the node for its log and diagnostics).
OK = 'ok'
LOW_LOAD = 'low_load'            # total load below min_total_force: CoP undefined, no integration
INVALID_INPUT = 'invalid_input'  # a non-finite or out-of-range input: safe command only


class StepResult(NamedTuple):
    """Outputs of one control step, for any law."""

    tau: Tuple[float, ...]  # joint efforts in /joint_states convention [N m]
    P_cop: float            # measured CoP [m] (nan when undefined)
    P_d: float              # desired CoP after clamping to what the robot can reach [m]
    F_all: float            # total vertical force [N]
    coordinate: float       # the law's generalized coordinate: phi (eq. 25) or theta [rad]
    coordinate_rate: float  # its rate [rad/s]
    generalized_force: float  # tau_phi (eq. 34) or the ankle torque tau [N m]
    integral: float         # the integral state (unit: the plant model's integral_unit)
    status: str             # OK, LOW_LOAD or INVALID_INPUT
    saturated: bool         # an effort or ankle limit was active
    clipped: bool = False   # an effort limit cut the torques (the integral was held)


class BalanceLaw(Protocol):
    """What a node needs of a law."""

    params: object
    integral: float

    def step(self, dt: float, q: Sequence[float], q_dot: Sequence[float],
             F: Sequence[float], P_d: float) -> StepResult:
        """One control step: dt [s], joint positions [rad] and velocities [rad/s], load-cell
        forces [N], desired CoP [m]."""

    def restart_from(self, q: Sequence[float], q_dot: Sequence[float],
                     tau_measured: Sequence[float]) -> float:
        """Bumpless (re)start: the integral that reproduces the measured effort."""

    def set_params(self, params) -> None:
        """New gains and limits between steps, bumpless."""

    def cop(self, F: Sequence[float]) -> float:
        """The CoP of these forces [m] (0 below min_total_force)."""


def clamp(value: float, limit: float) -> float:
    """value limited to [-limit, limit]."""
    return limit if value > limit else (-limit if value < -limit else value)


def check_numbers(params, names: Sequence[str], signed: Sequence[str] = ()) -> list:
    """Reasons why fields of a parameter dataclass are unusable: each must be a finite number,
    and >= 0 unless it is in ``signed``."""
    problems = []
    for name in names:
        value = getattr(params, name)
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            problems.append(f'{name} must be a finite number, got {value!r}')
        elif name not in signed and value < 0.0:
            problems.append(f'{name} must be >= 0, got {value!r}')
    return problems


class LowPass:
    """First-order low-pass per element, y += (1 - exp(-2 pi f dt)) (x - y) with the step's dt;
    cutoff 0: none. It starts at its first input and restarts there after :meth:`reset`, so a
    (re)start of the law does not make the filtered signal jump."""

    def __init__(self, hz: float = 0.0) -> None:
        self.hz = float(hz)
        self.y = None

    def reset(self) -> None:
        self.y = None

    def __call__(self, x: Sequence[float], dt: float) -> Tuple[float, ...]:
        if self.hz <= 0.0:
            return tuple(x)
        if self.y is None:
            self.y = tuple(x)
        else:
            a = 1.0 - math.exp(-2.0 * math.pi * self.hz * dt)
            self.y = tuple(y + a * (v - y) for v, y in zip(x, self.y))
        return self.y


class IntegralLaw:
    """What both laws share: the integral state, its cap, bumpless gain changes.

    A subclass's params have ``kf``, ``integral_limit`` and the cutoffs ``cop_filter_hz`` (of
    the load-cell forces) and ``velocity_filter_hz`` (of the coordinate's rate); it sets what it
    derives from them in ``_configure``."""

    def __init__(self, params) -> None:
        self.integral = 0.0
        self.params = None
        self.force_filter = LowPass()
        self.rate_filter = LowPass()
        self.set_params(params)

    def reset(self, integral: float = 0.0) -> None:
        """Reset the integral state."""
        self.integral = float(integral)

    def set_params(self, params) -> None:
        """Swap parameters between steps, bumplessly: when K_f changes the integral is rescaled
        so that its torque K_f * integral (which holds the body at rest) stays the same."""
        old = self.params
        if old is not None and params.kf != old.kf and params.kf > 0.0:
            self.integral = clamp(self.integral * old.kf / params.kf, params.integral_limit)
        self.params = params
        # A new cutoff keeps the filter's state: the filtered signal goes on from where it is.
        self.force_filter.hz = params.cop_filter_hz
        self.rate_filter.hz = params.velocity_filter_hz
        self._configure(params)

    def _configure(self, params) -> None:
        """Derived constants of the new parameters."""

    def _start_integral(self, value: float) -> float:
        """Set the integral for a (re)start to ``value`` (0 when not finite), capped; the
        filters restart from the next sample."""
        self.force_filter.reset()
        self.rate_filter.reset()
        self.integral = clamp(value if math.isfinite(value) else 0.0,
                              self.params.integral_limit)
        return self.integral
