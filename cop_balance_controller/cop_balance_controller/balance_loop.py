"""The balance loop around a law (no ROS): every rule between one complete sensor sample and
the effort command it gets. The controller node, the headless runs (``cop-balance study``,
``compare``) and the replay all step this one object, so they run the same controller.

The rules, per sample (stamp [ns], q [rad], q_dot [rad/s], measured efforts [N m], load-cell
forces F [N]):

* dt is the gap to the previous sample's stamp when it is in (0, ``MAX_DT``] s, else the
  nominal period (the first sample, a time-base change, a stamp that does not advance);
* no desired CoP received yet: the present CoP is held (zero error, no integration);
* a (re)start - the first sample, after a low-load episode, after :meth:`request_restart`
  (safe mode, a driver's new time base) - initializes the law's integral from the measured
  efforts (``restart_from``: bumpless) on the first sample loaded with at least
  ``min_total_force``; it is done once that step is OK;
* a command that is not finite is never sent: zero effort instead (counted);
* the conditions the step shows (invalid input, low load, the desired CoP clamped, effort
  limits cutting the torques) are returned with their level and text, for the node's episodes.
"""

import math
from typing import NamedTuple, Optional, Sequence, Tuple

from cop_balance_controller.law import BalanceLaw, INVALID_INPUT, LOW_LOAD, OK, StepResult

#: The longest stamp gap taken as the step's dt [s]; a longer one is a pause, not a step.
MAX_DT = 0.1


class Condition(NamedTuple):
    """A condition of one step: present or not, its level (1 WARN, 2 ERROR) and text."""

    key: str
    present: bool
    level: int
    text: str


class LoopStep(NamedTuple):
    """What one sample gave: the command to send, the law's result, the dt used [s], the
    desired CoP asked for before clamping [m], whether the law (re)started, the conditions."""

    tau: Tuple[float, ...]
    result: StepResult
    dt: float
    P_d_requested: float
    restarted: bool
    conditions: Tuple[Condition, ...]


class BalanceLoop:
    """One law, stepped once per complete sample by the rules of the module docstring."""

    def __init__(self, law: BalanceLaw, nominal_dt: float, n_joints: int) -> None:
        self.law = law
        self.nominal_dt = float(nominal_dt)
        self.P_d: Optional[float] = None     # the last desired CoP received [m]
        self.need_restart = True             # the first sample starts from the measured effort
        self.restarts = 0
        self.nonfinite_commands = 0
        self._last_stamp: Optional[int] = None
        self._zero = (0.0,) * n_joints

    def set_desired(self, P_d: float) -> None:
        """A desired CoP [m] (finite: the node rejects others before)."""
        self.P_d = float(P_d)

    def request_restart(self) -> None:
        """Restart bumplessly on the next loaded sample (safe mode, a new time base)."""
        self.need_restart = True

    def step(self, stamp_ns: int, q: Sequence[float], q_dot: Sequence[float],
             tau_measured: Sequence[float], F: Sequence[float]) -> LoopStep:
        dt = self.nominal_dt
        if self._last_stamp is not None:
            gap = (stamp_ns - self._last_stamp) * 1e-9
            if 0.0 < gap <= MAX_DT:
                dt = gap
        self._last_stamp = stamp_ns
        law = self.law
        P_d = self.P_d if self.P_d is not None else law.cop(F)
        restart = self.need_restart and sum(F) >= law.params.min_total_force
        if restart:
            law.restart_from(q, q_dot, tau_measured)
        r = law.step(dt, q, q_dot, F, P_d)
        restarted = restart and r.status == OK
        if restarted:
            self.need_restart = False
            self.restarts += 1
        low = r.status == LOW_LOAD
        if low:
            self.need_restart = True
        tau = r.tau
        if not math.isfinite(sum(tau)):    # never sent: the core's promise, checked anyway
            self.nonfinite_commands += 1
            tau = self._zero
        invalid = r.status == INVALID_INPUT
        conditions = (
            Condition('invalid_input', invalid, 2,
                      'invalid sensor sample (non-finite, negative or implausible value, or '
                      'bad dt): commanding zero effort'),
            Condition('low_load', low, 1,
                      f'total vertical force {r.F_all:.2f} N below min_total_force: CoP '
                      'undefined, damping only, integral frozen'),
            Condition('desired_clamped', not invalid and P_d != r.P_d, 1,
                      f'desired CoP {P_d:+.4f} m outside the support polygon: clamped to '
                      f'{r.P_d:+.4f} m'),
            Condition('effort_saturated', r.clipped, 1,
                      'effort limits cut the joint torques: integral held (anti-windup)'))
        return LoopStep(tuple(tau), r, dt, P_d, restarted, conditions)
