"""Plant models: what the nodes, the analysis and the CLI need to know of a model, one object
each (no ROS, no string switch elsewhere).

A plant model names its topic set (joints, load cells, state fields: the contract's
``PlantStreams``), declares its own controller parameters, builds its law (a
:class:`~cop_balance_controller.law.BalanceLaw`) from the parameter values, checks the stability
of gains on its linearized closed loop, designs gains, and says how reports label its
generalized coordinate. ``PLANTS[name]`` is the registry; a new model is one more class here
(its sim backend lives in cop_balance_sim).
"""

from dataclasses import dataclass
import math
from typing import Dict, Mapping, Sequence, Tuple

from cop_balance_msgs_py.contract import (G, PLANT_DOUBLE_SUPPORT, PLANT_UPRIGHT, plant_streams,
                                          PlantStreams)
from cop_balance_msgs_py.paramspec import build, ParamSpec

from cop_balance_controller import upright
from cop_balance_controller.baselines import JointTrajectoryLaw, ZmpStabilizerLaw
from cop_balance_controller.cop_feedback import (ANKLE_MODES, ControllerParams,
                                                 CopBalanceController)
from cop_balance_controller.law import BalanceLaw
from cop_balance_controller.model import (BipedModel, controllability_determinant,
                                          design_gains, linearize, loop_poles, LoopDynamics,
                                          lqr_gains, margins, stability_limit)


@dataclass(frozen=True)
class Hardware:
    """What the robot puts between the law and itself, for the stability check: the
    controller node's parameters of these names (:meth:`of`)."""

    sensor_delay: float            # sensor transport delay [s]
    command_delay: float           # delay before a command acts [s]
    actuator_time_constant: float  # the actuators' first-order lag [s]
    nominal_rate_hz: float         # the sample rate [Hz] (its hold: about dt/2 of delay)

    @classmethod
    def of(cls, values: Mapping) -> 'Hardware':
        """From the controller's parameter values (by name)."""
        return build(cls, values)


@dataclass(frozen=True)
class Stability:
    """Poles of the linearized closed loop for one gain set [1/s] and a note for the log."""

    poles: Tuple[complex, ...]
    note: str
    margins: Dict[str, float] = None

    @property
    def worst(self) -> complex:
        return max(self.poles, key=lambda z: z.real)

    @property
    def max_real(self) -> float:
        return float(self.worst.real)

    def text(self) -> str:
        return ', '.join(format_pole(z) for z in self.poles)


def format_pole(z: complex) -> str:
    return f'{z.real:.3f}{z.imag:+.3f}j'


def format_margins(m: Mapping) -> str:
    """The margins of :func:`model.margins` for a log line."""
    return (f'phase margin {m["phase_margin_deg"]:.1f} deg at {m["crossover_rad_s"]:.2f} '
            f'rad/s, delay margin {m["delay_margin_s"] * 1e3:.1f} ms, gain margin '
            f'{m["gain_margin"]:.3g} (reduction {m["gain_reduction_margin"]:.3g})')


class DoubleSupport:
    """The frontal five-link biped of sections 3-4: law (26) with the distribution (30)-(35)."""

    name = PLANT_DOUBLE_SUPPORT
    streams: PlantStreams = plant_streams(PLANT_DOUBLE_SUPPORT)
    coordinate = 'phi'                      # eq. (25)
    coordinate_label = r'sway $\phi$'
    cop_axis = 'CoP x [cm] (+ left)'
    title = 'CoP weight shift (Ito et al. 2003, Figs. 2-4)'
    integral_unit = 'm s'                   # int (P_d - P_CoP) dt
    #: Gain design for a robot without given gains: a triple pole at -DESIGN_POLE / sqrt(L / g)
    #: (8.0 1/s for the paper's robot, the rule of config/cop_balance.yaml's gains).
    DESIGN_POLE = 1.4894
    #: The paper's schedule as fractions of the support half width x_f + l_f (0.04 m is 31.5 %
    #: of the paper robot's 0.127 m): times [s] and positions.
    SCHEDULE = ((0.0, 0.5, 3.5, 6.5), (0.0, 0.315, -0.315, 0.315))
    #: The laws, by the controller's ``law`` parameter: the paper's and the two it is compared
    #: with (cop_balance_controller.baselines).
    LAWS = {'cop_feedback': CopBalanceController, 'joint_trajectory': JointTrajectoryLaw,
            'zmp_stabilizer': ZmpStabilizerLaw}
    specs = (
        ParamSpec('phi_desired', 0.0, 'phi_d of eq. (26)', 'rad', (-0.5, 0.5)),
        # The baselines (law joint_trajectory, zmp_stabilizer); defaults for the shipped robot
        # (baselines.joint_pd_gains: the sway's natural frequency 20 rad/s, critically damped).
        ParamSpec('joint_kp', 31.97, 'baselines: joint PD stiffness', 'N m/rad', (0.0, 1.0e5)),
        ParamSpec('joint_kd', 2.96, 'baselines: joint PD damping', 'N m s/rad', (0.0, 1.0e4)),
        ParamSpec('move_time', 0.6, 'baselines: minimum-jerk move between the static postures '
                  '(longer where the nominal CoP would leave the polygon)', 's', (0.01, 60.0)),
        ParamSpec('zmp_damping', 8.0, 'zmp_stabilizer: damping gain D of the CoP damping '
                  'control', 'N m s/rad', (1.0e-3, 1.0e5)),
        ParamSpec('zmp_time_constant', 1.5, 'zmp_stabilizer: time constant T of the damping '
                  'control (its leak)', 's', (1.0e-3, 1.0e4)),
        ParamSpec('max_correction', 0.3, 'zmp_stabilizer: largest posture correction', 'rad',
                  (0.0, 1.0)),
        ParamSpec('ankle_mode', 'distribute', 'distribute: minimum-norm joint torques with '
                  'ankle limits (eq. 35); free: hips only', choices=ANKLE_MODES),
        ParamSpec('ankle_margin', 0.8, 'fraction of the foot half width the foot CoP may use',
                  '', (0.0, 1.0)),
        ParamSpec('hip_effort_limit', 0.0, 'hip effort limit (0: the description\'s; at most '
                  'that)', 'N m', (0.0, 1.0e4)),
    )
    #: Read-only parameters showing what the node derived from the robot description.
    derived_specs = (
        ParamSpec('x_f', 0.0, 'derived: ankle distance from the midpoint of the ankles', 'm',
                  read_only=True),
        ParamSpec('l_f', 0.0, 'derived: ankle to the side-edge load cells', 'm', read_only=True),
        ParamSpec('L', 0.0, 'derived: leg length', 'm', read_only=True),
        ParamSpec('l_B', 0.0, 'derived: half the distance between the hip joints', 'm',
                  read_only=True),
        ParamSpec('robot_mass', 0.0, 'derived: total mass', 'kg', read_only=True),
    )

    @staticmethod
    def derived(robot) -> Dict[str, float]:
        return {'x_f': robot.x_f, 'l_f': robot.l_f, 'L': robot.L, 'l_B': robot.l_B,
                'robot_mass': robot.total_mass}

    @staticmethod
    def effort_limits(values: Mapping, robot) -> Tuple[float, float]:
        """(hip, ankle) limits [N m]: the parameters where set (> 0), at most the
        description's; ValueError beyond it."""
        out = []
        for key, limit in (('hip_effort_limit', robot.effort_limits[1]),
                           ('ankle_effort_limit', robot.effort_limits[0])):
            v = values[key]
            if v > limit:
                raise ValueError(f'{key} {v} N m exceeds the robot description\'s limit '
                                 f'{limit} N m')
            out.append(v if v > 0.0 else limit)
        return tuple(out)

    def law_params(self, values: Mapping, robot) -> ControllerParams:
        """The law's frozen parameters (raises ValueError with the reason)."""
        hip, ankle = self.effort_limits(values, robot)
        return build(ControllerParams, values, joint_sign=robot.joint_sign,
                     joint_offset=robot.joint_offset, x_f=robot.x_f, l_f=robot.l_f, L=robot.L,
                     l_B=robot.l_B, hip_effort_limit=hip, ankle_effort_limit=ankle)

    def make_law(self, params: ControllerParams, robot) -> BalanceLaw:
        return self.LAWS[params.law].for_model(params, self.reduced_model(robot))

    @staticmethod
    def reduced_model(robot) -> BipedModel:
        """The model of section 3 with the description's masses, lengths and inertias."""
        return BipedModel.from_description(robot)

    def law(self, values: Mapping):
        """The law class the parameter values choose (default the paper's)."""
        return self.LAWS[values.get('law', 'cop_feedback')]

    @staticmethod
    def loop_model(model: BipedModel, at: float) -> Dict[str, float]:
        """The linear model at sway ``at`` [rad], with M0 and dG0 of phi = 0: the model the
        law's observer runs (model.observer_law_parts)."""
        lin, lin0 = linearize(model, at), linearize(model, 0.0)
        return {**lin, 'M0': lin0['M'], 'dG0': lin0['dG']}

    def _loop(self, params: ControllerParams, hardware: Hardware, model: BipedModel,
              at: float) -> Tuple[Tuple[float, float, float], LoopDynamics]:
        """The law's loop gains (K_p, K_d, K_f) at sway ``at`` and the dynamics around them:
        the hardware's delays, lag and sample hold, the law's filters and integral leak."""
        *gains, leak = self.LAWS[params.law].loop_gains(params, model, at)
        rate = hardware.nominal_rate_hz
        return gains, LoopDynamics(
            sensor_delay=hardware.sensor_delay, command_delay=hardware.command_delay,
            actuator_time_constant=hardware.actuator_time_constant,
            cop_filter_hz=params.cop_filter_hz, velocity_filter_hz=params.velocity_filter_hz,
            observer_pole=params.observer_pole, dt=1.0 / rate if rate else 0.0,
            integral_leak=leak)

    def stability(self, params: ControllerParams, hardware: Hardware, robot,
                  at: float) -> Stability:
        """Poles of the linearized closed loop (eqs. 42-43 with the law of ``params``, eq. 26
        for the paper's) at sway ``at`` [rad] with the hardware's delays (Pade) and actuator
        lag and the law's filters; the controllability determinant of eq. (45) and the loop's
        margins (with the sample hold's dt/2 too: the poles leave it out, so a loop without
        delays has its 3 poles)."""
        from dataclasses import replace
        model = self.reduced_model(robot)
        lin = self.loop_model(model, at)
        gains, dyn = self._loop(params, hardware, model, at)
        poles = loop_poles(lin, *gains, replace(dyn, dt=0.0))
        det = controllability_determinant(lin)
        m = margins(lin, *gains, dyn)
        return Stability(tuple(complex(z) for z in poles),
                         f'controllability determinant (eq. 45) {det:.4g}; '
                         f'{format_margins(m)}', m)

    def limits(self, params: ControllerParams, hardware: Hardware, robot) -> Dict[str, float]:
        """Where the linear loop (with the other delays, lag and filters and the sample hold)
        turns unstable: the sensor delay [s] and the actuator time constant [s]."""
        model = self.reduced_model(robot)
        gains, dyn = self._loop(params, hardware, model, 0.0)
        lin = self.loop_model(model, 0.0)
        return {f: stability_limit(lin, *gains, dyn, f)
                for f in ('sensor_delay', 'actuator_time_constant')}

    def design(self, robot, pole: float) -> Tuple[float, float, float]:
        """K_p, K_d, K_f of a triple pole at -pole [1/s] on the linear model at phi = 0."""
        return design_gains(linearize(self.reduced_model(robot), 0.0), pole)

    def design_lqr(self, robot, q: Sequence[float], r: float) -> Tuple[float, float, float]:
        """K_p, K_d, K_f by LQR on the linear model at phi = 0 (the paper's Riccati design)."""
        return lqr_gains(linearize(self.reduced_model(robot), 0.0), q, r)

    def default_pole(self, robot) -> float:
        """[1/s] DESIGN_POLE / sqrt(L / g)."""
        return self.DESIGN_POLE / math.sqrt(robot.height / G)

    def default_gains(self, robot) -> Tuple[float, Tuple[float, float, float]]:
        """The gains of a robot whose parameters set none: (pole [1/s], (K_p, K_d, K_f)) of
        :meth:`design` at :meth:`default_pole`, to 6 significant digits (what `run --robot`
        and the controller node log and set)."""
        pole = self.default_pole(robot)
        kp, kd, kf = (float(f'{k:.6g}') for k in self.design(robot, pole))
        return pole, (kp, kd, kf)

    def schedule(self, robot) -> Tuple[Tuple[float, ...], Tuple[float, ...]]:
        """The paper's schedule scaled to the robot's support polygon."""
        times, frac = self.SCHEDULE
        return times, tuple(round(f * robot.support_half_width, 6) for f in frac)

    def describe(self, robot) -> str:
        lin = linearize(self.reduced_model(robot), 0.0)
        return (f'linear model at phi = 0: M = {lin["M"]:.6f} kg m^2, dG/dphi = '
                f'{lin["dG"]:.4f} N m/rad, dP/dphi = {lin["a"]:.6f} m/rad, dP/dphi_dd = '
                f'{lin["c"]:.6f} m s^2/rad')

    @staticmethod
    def min_foot_load(F) -> float:
        """The smaller of the two feet's loads over a run (F: samples x corners) [N]."""
        return float(min((F[:, 0] + F[:, 1]).min(), (F[:, 2] + F[:, 3]).min()))

    def extra_metrics(self, series: Mapping, F, F_all, t_force, t_state) -> Dict:
        return {}


class Upright:
    """The sagittal body on one foot of section 2: law (4) / (17)."""

    name = PLANT_UPRIGHT
    streams: PlantStreams = plant_streams(PLANT_UPRIGHT)
    coordinate = 'theta'
    coordinate_label = r'body lean $\theta$'
    cop_axis = 'CoP x [cm] (+ toe)'
    title = 'Upright posture control (Ito et al. 2003, section 2)'
    integral_unit = 'N s'                   # tau_f = int (F_H - F_T - D_d) dt, eq. (8)
    #: A triple pole at -DESIGN_POLE / sqrt(L / g) (4.0 1/s for the shipped upright robot).
    DESIGN_POLE = 0.6995
    SCHEDULE = ((0.0,), (0.0,))       # P_d = 0: F_H = F_T, eq. (4)
    specs = (
        ParamSpec('theta_desired', 0.0, 'upright: theta_d of eq. (4)', 'rad', (-0.5, 0.5)),
    )
    derived_specs = (
        ParamSpec('body_mass', 0.0, 'derived: body mass M', 'kg', read_only=True),
        ParamSpec('body_com_height', 0.0, 'derived: ankle to body CoG L', 'm', read_only=True),
        ParamSpec('body_inertia', 0.0, 'derived: body inertia I about the ankle', 'kg m^2',
                  read_only=True),
        ParamSpec('foot_half_length', 0.0, 'derived: ankle to heel / toe l', 'm',
                  read_only=True),
        ParamSpec('robot_mass', 0.0, 'derived: total mass', 'kg', read_only=True),
    )

    @staticmethod
    def derived(robot) -> Dict[str, float]:
        return {'body_mass': robot.M, 'body_com_height': robot.L, 'body_inertia': robot.I,
                'foot_half_length': robot.l, 'robot_mass': robot.total_mass}

    LAWS = {'cop_feedback': upright.UprightController}

    def law(self, values: Mapping):
        name = values.get('law', 'cop_feedback')
        if name not in self.LAWS:
            raise ValueError(f'law {name} is not available for the upright model (only '
                             f'{", ".join(self.LAWS)})')
        return self.LAWS[name]

    def law_params(self, values: Mapping, robot) -> upright.UprightParams:
        self.law(values)
        limit = robot.effort_limits[0]
        if values['ankle_effort_limit'] > limit:
            raise ValueError(f'ankle_effort_limit {values["ankle_effort_limit"]} N m exceeds '
                             f'the robot description\'s limit {limit} N m')
        return build(upright.UprightParams, values, l=robot.l,
                     ankle_effort_limit=values['ankle_effort_limit'] or limit)

    def make_law(self, params: upright.UprightParams, robot) -> BalanceLaw:
        return upright.UprightController(params)

    @staticmethod
    def _body(robot) -> Tuple[float, float, float, float]:
        """A = M g (eq. 2 without external force), L, I, l."""
        return robot.M * G, robot.L, robot.I, robot.l

    def stability(self, params: upright.UprightParams, hardware: Hardware, robot,
                  at: float) -> Stability:
        """Roots of the characteristic polynomial (theorem of section 2, A = M g) and
        conditions (5)-(7); the loop is linear in theta, so ``at`` does not matter, and the
        theorem's loop has no delays (``hardware`` is not in it)."""
        A, L, I, l_ = self._body(robot)
        r = upright.theorem_report(A, L, I, l_, params.kp, params.kd, params.kf)
        held = ', '.join(f'({k}) {"holds" if v else "violated"}'
                         for k, v in r['conditions'].items())
        return Stability(tuple(complex(z) for z in r['poles']), f'theorem conditions {held}')

    def design(self, robot, pole: float) -> Tuple[float, float, float]:
        """K_p, K_d, K_f of a triple pole at -pole on I l s^3 + (l K_d - I K_f) s^2 +
        l (K_p - A L) s + A L K_f."""
        A, L, I, l_ = self._body(robot)
        return upright.upright_gains(I, L, l_, A, pole)

    default_pole = DoubleSupport.default_pole
    default_gains = DoubleSupport.default_gains
    schedule = DoubleSupport.schedule

    def describe(self, robot) -> str:
        A, L, I, l_ = self._body(robot)
        return (f'section 2 model: M = {robot.M:g} kg, L = {L:g} m, I = {I:g} kg m^2, '
                f'l = {l_:g} m, A = M g = {A:.4f} N (eq. 2 without external force)')

    @staticmethod
    def min_foot_load(F) -> float:
        """The smaller of the heel and toe loads over a run [N] (one foot)."""
        return float(F.min())

    def extra_metrics(self, series: Mapping, F, F_all, t_force, t_state) -> Dict:
        """theta and the heel-toe balance over the last 0.5 s (the theorem's F_H = F_T)."""
        if not len(F):
            return {}
        end = t_force >= t_force[-1] - 0.5
        end_state = t_state >= t_state[-1] - 0.5
        return {'plant': self.name,
                'theta_final': float(series['coordinate'][end_state].mean()),
                'heel_toe_imbalance_final': float(((F[end, 0] - F[end, 1])
                                                   / F_all[end]).mean()),
                'total_force_final_N': float(F_all[end].mean())}


PLANTS = {p.name: p for p in (DoubleSupport(), Upright())}


def plant_of_state(names: Sequence[str]):
    """The plant model whose controller state has these joint names (a bag's
    /cop_balance_controller/state), double support when none matches."""
    for plant in PLANTS.values():
        if plant.streams.state_names[0] in names:
            return plant
    return PLANTS[PLANT_DOUBLE_SUPPORT]
