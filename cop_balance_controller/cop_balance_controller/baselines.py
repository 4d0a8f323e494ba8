"""The laws the paper argues against (section 1), on the interface of law (26), numpy only.

* :class:`JointTrajectoryLaw` plans joint trajectories from the nominal model and tracks them:
  for each desired CoP P_d the nominal model (the controller's robot description, no external
  force, no slope) gives the static posture whose CoP is P_d (:func:`model.equilibrium_phi`);
  a minimum-jerk reference moves the sway phi there (``move_time``, lengthened where the
  nominal model says the CoP of the move would leave the support polygon); the joints track
  theta(phi_ref) (eq. 29) by PD, with the nominal model's gravity G(phi_ref) and the planned
  acceleration's inertia M(phi_ref) phi_ref_dd (eq. 36) as feed-forward. It never looks at
  the load cells except for safety (low load).
* :class:`ZmpStabilizerLaw` adds CoP feedback as position-controlled humanoid stabilizers do:
  the damping control of Kajita et al. (2010, eq. 14), as hrpsys-base's Stabilizer
  (``calcDampingControl``) applies it to the foot moments: the posture reference is corrected
  by ``delta``, with

      delta_dot = F_all (P_ref - P_CoP) / D - delta / T,

  F_all (P_ref - P_CoP) the ground moment error about the reference CoP [N m], D the damping
  gain [N m s/rad] and T its time constant [s] (hrpsys-base's default ``eefm_rot_time_const``
  is 1.5 s). P_ref is the nominal model's CoP of the planned motion. The leak 1/T makes it a
  damping control, not an integral: a steady disturbance leaves an error of about 1 / (1 +
  a F_all T / D) of the joint-trajectory law's (a = dP/dphi).

Both use the joint-space PD on the servoed joints (ankles and hips with ``ankle_mode``
``distribute``, hips only with ``free``), so on the closed chain their generalized force is
tau_phi = G(phi_cmd) + K (phi_cmd - phi) - D_phi phi_dot with K = joint_kp |J|^2 and
D_phi = joint_kd |J|^2 (|J|^2 over the servoed joints). The safety of law (26) applies
unchanged (invalid input, low load, clamps, effort limits).
"""

import math
from typing import Sequence, Tuple

import numpy as np

from cop_balance_controller.cop_feedback import (ControllerParams, cop_from_corners,
                                                 CopBalanceController, distribute, jacobian,
                                                 observer_model, sway)
from cop_balance_controller.law import clamp, LOW_LOAD, OK, StepResult
from cop_balance_controller.model import (BipedModel, configuration, cop, generalized_gravity,
                                          linearize, mass_matrix)

#: Sway range of the tables [rad] (the CoP limit of the shipped robot is reached at about
#: 0.5 rad; the chain closes up to well beyond).
SPAN = 0.6


class NominalPostures:
    """Static postures of the nominal model tabulated over phi: theta(phi) (eq. 29), G(phi)
    and M(phi) (eq. 36), the static CoP P_s(phi) and c(phi) = dP/dphi_dd (the CoP of an
    acceleration); P_s is monotonic on the table, so P_d -> phi is an interpolation."""

    def __init__(self, model: BipedModel, n: int = 241) -> None:
        self.phi = np.linspace(-SPAN, SPAN, n)
        self.theta = np.array([configuration(model, p) for p in self.phi])    # (n, 4)
        self.G = np.array([generalized_gravity(model, p) for p in self.phi])
        self.M = np.array([mass_matrix(model, p) for p in self.phi])
        P0 = np.array([cop(model, p, 0.0, 0.0)[0] for p in self.phi])
        self.P_s = P0
        self.c = np.array([cop(model, p, 0.0, 1.0)[0] for p in self.phi]) - P0
        if np.any(np.diff(P0) <= 0.0):
            raise ValueError('the static CoP of the nominal model is not monotonic in phi')

    def phi_of_cop(self, P: float) -> float:
        """The static posture whose CoP is P [rad] (clamped to the table)."""
        return float(np.interp(P, self.P_s, self.phi))

    def at(self, phi: float) -> Tuple[Tuple[float, ...], float, float]:
        """theta(phi) [rad], G(phi) [N m] and M(phi) [kg m^2]."""
        th = tuple(float(np.interp(phi, self.phi, self.theta[:, i])) for i in range(4))
        G = float(np.interp(phi, self.phi, self.G))
        return th, G, float(np.interp(phi, self.phi, self.M))

    def planned_cop(self, phi, phi_ddot):
        """The nominal CoP of a motion [m] (velocity terms left out: second order)."""
        return np.interp(phi, self.phi, self.P_s) + np.interp(phi, self.phi, self.c) * phi_ddot


class Quintic:
    """Minimum-jerk move from (p0, v0, a0) to (p1, 0, 0) in T seconds; held after."""

    def __init__(self, p0: float, v0: float, a0: float, p1: float, T: float) -> None:
        self.T, self.p1 = T, p1
        d = p1 - p0 - v0 * T - 0.5 * a0 * T * T
        dv = -v0 - a0 * T
        da = -a0
        self.k = (p0, v0, 0.5 * a0,
                  (10 * d - 4 * dv * T + 0.5 * da * T * T) / T ** 3,
                  (-15 * d + 7 * dv * T - da * T * T) / T ** 4,
                  (6 * d - 3 * dv * T + 0.5 * da * T * T) / T ** 5)

    def __call__(self, t: float) -> Tuple[float, float, float]:
        """Position, velocity, acceleration at t [s] after the start."""
        if t >= self.T:
            return self.p1, 0.0, 0.0
        k = self.k
        t = max(t, 0.0)
        p = k[0] + t * (k[1] + t * (k[2] + t * (k[3] + t * (k[4] + t * k[5]))))
        v = k[1] + t * (2 * k[2] + t * (3 * k[3] + t * (4 * k[4] + t * 5 * k[5])))
        a = 2 * k[2] + t * (6 * k[3] + t * (12 * k[4] + t * 20 * k[5]))
        return p, v, a


SERVOED = {'distribute': (1.0, 1.0, 1.0, 1.0), 'free': (0.0, 1.0, 1.0, 0.0)}


def servo_j2(model: BipedModel, phi: float, ankle_mode: str) -> float:
    """|J|^2 over the servoed joints at the posture phi: the joint PD's stiffness and damping
    times this are K and D_phi of the sway."""
    J = jacobian(configuration(model, phi), model.L, model.l_B)
    return sum(w * j * j for w, j in zip(SERVOED[ankle_mode], J))


def joint_pd_gains(model: BipedModel, omega: float, zeta: float = 1.0,
                   ankle_mode: str = 'distribute') -> Tuple[float, float]:
    """joint_kp [N m/rad], joint_kd [N m s/rad] that give the sway at phi = 0 the natural
    frequency omega [rad/s] and damping ratio zeta: M s^2 + D_phi s + (K + dG) with
    K = joint_kp |J|^2, D_phi = joint_kd |J|^2."""
    lin = linearize(model, 0.0)
    J2 = servo_j2(model, 0.0, ankle_mode)
    return (lin['M'] * omega ** 2 - lin['dG']) / J2, 2.0 * zeta * omega * lin['M'] / J2


class JointTrajectoryLaw(CopBalanceController):
    """Joint-trajectory tracking from the nominal model (module docstring). ``integral`` is the
    posture correction (0 here; the stabilizer's delta) [rad]."""

    integral_unit = 'rad'

    def __init__(self, params: ControllerParams, model: BipedModel) -> None:
        self.postures = NominalPostures(model)
        self.t = 0.0               # time since the (re)start [s]
        self.plan = None           # the phi reference (Quintic), started at plan_t0
        self.plan_t0 = 0.0
        self.target = None         # the P_d the plan goes to [m]
        super().__init__(params, observer_model(model))

    @classmethod
    def for_model(cls, params: ControllerParams, model: BipedModel) -> 'JointTrajectoryLaw':
        return cls(params, model)

    @staticmethod
    def loop_gains(params: ControllerParams, model: BipedModel,
                   at: float) -> Tuple[float, float, float, float]:
        """The linearized loop is law (26)'s with K_p = K, K_d = D_phi and no CoP term: the
        feed-forward G(phi_ref) cancels the nominal gravity at the reference, not its
        slope."""
        J2 = servo_j2(model, at, params.ankle_mode)
        return params.joint_kp * J2, params.joint_kd * J2, 0.0, 0.0

    @staticmethod
    def gains_text(params: ControllerParams) -> str:
        return (f'joint gains joint_kp={params.joint_kp} joint_kd={params.joint_kd}, '
                f'move_time={params.move_time}')

    def set_params(self, params: ControllerParams) -> None:
        """New parameters between steps; the posture correction is kept (capped)."""
        kept = self.integral
        super().set_params(params)
        self.integral = clamp(kept, params.max_correction)

    def _servoed(self) -> Tuple[float, float, float, float]:
        return SERVOED[self.params.ankle_mode]

    def reference(self) -> Tuple[float, float, float]:
        """phi_ref, its rate and acceleration now."""
        if self.plan is None:
            return 0.0, 0.0, 0.0
        return self.plan(self.t - self.plan_t0)

    def _replan(self, P_d: float) -> None:
        """A new move from the present reference to the posture of P_d; the nominal CoP of
        the move must stay inside the polygon (cop_limit): else the move takes longer."""
        p0, v0, a0 = self.reference()
        p1 = self.postures.phi_of_cop(P_d)
        T = self.params.move_time
        limit = self._cop_limit
        tt = np.linspace(0.0, 1.0, 101)
        for _ in range(60):           # at most 1.25^60 times longer
            plan = Quintic(p0, v0, a0, p1, T)
            ph, _, acc = np.array([plan(x * T) for x in tt]).T
            if np.max(np.abs(self.postures.planned_cop(ph, acc))) <= limit:
                break
            T *= 1.25
        self.plan, self.plan_t0, self.target = plan, self.t, P_d

    def restart_from(self, q: Sequence[float], q_dot: Sequence[float],
                     tau_measured: Sequence[float]) -> float:
        """Bumpless (re)start: the reference starts at the measured posture, at rest; the next
        P_d plans the move from there. Returns the correction (0)."""
        self.t = 0.0
        self.target = None
        try:
            phi = sway(self.theta(q), (0.0,) * 4)[0]
        except (TypeError, ValueError, IndexError):
            phi = math.nan
        self.plan = Quintic(phi, 0.0, 0.0, phi, 1e-3) if math.isfinite(phi) else None
        self.plan_t0 = 0.0
        return self._start_integral(0.0)

    def _correction(self, dt: float, P_ref: float, P_cop: float, F_all: float) -> float:
        """The posture correction [rad] (none for the plain trajectory law)."""
        return 0.0

    def step(self, dt: float, q: Sequence[float], q_dot: Sequence[float],
             F: Sequence[float], P_d: float) -> StepResult:
        p = self.params
        if not self._valid(dt, q, q_dot, F, P_d):
            return self._invalid(P_d)
        theta, theta_dot, phi, phi_dot, F = self._measured(dt, q, q_dot, F)   # eq. (25)
        J = jacobian(theta, p.L, p.l_B)
        F_all = F[0] + F[1] + F[2] + F[3]
        if F_all < p.min_total_force or F_all <= 0.0:
            tau, _ = distribute(-p.joint_kd * phi_dot * self._j2(J), J, 'free', 0.0, 0.0)
            tau, _ = self._clip(tau)
            return self._result(tau, math.nan, P_d, F_all, phi, phi_dot, LOW_LOAD, False, J)
        self.t += dt
        P_d = clamp(P_d, self._cop_limit)
        if self.plan is None:
            self.plan = Quintic(phi, 0.0, 0.0, phi, 1e-3)
        if self.target is None or abs(P_d - self.target) > 1e-9:
            self._replan(P_d)
        phi_ref, phi_ref_dot, phi_ref_dd = self.reference()
        P_cop, F_all = cop_from_corners(*F, p.x_f, p.l_f)
        P_ref = float(self.postures.planned_cop(phi_ref, phi_ref_dd))
        delta = self._correction(dt, P_ref, P_cop, F_all)
        theta_ref, G, M = self.postures.at(phi_ref + delta)
        J_ref = jacobian(theta_ref, p.L, p.l_B)
        margin = p.ankle_margin * p.l_f
        # Feed-forward: the nominal model's gravity and the planned motion's inertia (eq. 36,
        # velocity terms left out), split over the joints as law (26)'s tau_phi.
        tau_ff, limited = distribute(G + M * phi_ref_dd, J_ref, p.ankle_mode,
                                     margin * (F[0] + F[1]), margin * (F[2] + F[3]))
        w = self._servoed()
        tau = [tau_ff[i] + w[i] * (p.joint_kp * (theta_ref[i] - theta[i])
                                   - p.joint_kd * (theta_dot[i] - J_ref[i] * phi_ref_dot))
               for i in range(4)]
        # The ankles, as in law (26)'s distribution: each foot's CoP within ankle_margin l_f of
        # its ankle, so that the servo does not roll a foot onto its edge.
        for i, load in ((0, F[0] + F[1]), (3, F[2] + F[3])):
            limit = margin * load
            if abs(tau[i]) > limit:
                tau[i] = math.copysign(limit, tau[i])
                limited = True
        tau, clipped = self._clip(tau)
        return self._result(tau, P_cop, P_d, F_all, phi, phi_dot, OK, limited or clipped, J,
                            clipped)

    def _j2(self, J) -> float:
        w = self._servoed()
        return sum(w[i] * J[i] * J[i] for i in range(4))


class ZmpStabilizerLaw(JointTrajectoryLaw):
    """The joint-trajectory law with the damping control of the CoP (module docstring);
    ``integral`` is delta [rad], capped at ``max_correction``."""

    @staticmethod
    def loop_gains(params: ControllerParams, model: BipedModel,
                   at: float) -> Tuple[float, float, float, float]:
        """Linearized, tau_phi = (K + dG) delta - K phi - D_phi phi_dot and delta_dot =
        (W / D)(P_ref - P) - delta / T at the weight W: law (26)'s loop with K_f = (K + dG)
        W / D and an integral leaking at 1 / T."""
        K, D_phi, _, _ = JointTrajectoryLaw.loop_gains(params, model, at)
        dG = linearize(model, at)['dG']
        W = model.total_mass * model.g
        return K, D_phi, (K + dG) * W / params.zmp_damping, 1.0 / params.zmp_time_constant

    @staticmethod
    def gains_text(params: ControllerParams) -> str:
        return (JointTrajectoryLaw.gains_text(params) + f', damping control zmp_damping='
                f'{params.zmp_damping} zmp_time_constant={params.zmp_time_constant}')

    def _correction(self, dt: float, P_ref: float, P_cop: float, F_all: float) -> float:
        p = self.params
        rate = F_all * (P_ref - P_cop) / p.zmp_damping - self.integral / p.zmp_time_constant
        self.integral = clamp(self.integral + rate * dt, p.max_correction)
        return self.integral
