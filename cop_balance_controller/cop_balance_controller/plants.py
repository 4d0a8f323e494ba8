"""Plant models: what the nodes, the analysis and the CLI need to know of a model, one object
each (no ROS, no string switch elsewhere).

A plant model names its topic set (joints, load cells, state fields: the contract's
``ModelStreams``), declares its own controller parameters, builds its law (a
:class:`~cop_balance_controller.law.BalanceLaw`) from the parameter values, checks the stability
of gains on its linearized closed loop, designs gains, and says how reports label its
generalized coordinate. ``PLANTS[name]`` is the registry; a new model is one more class here
(its sim backend lives in cop_balance_sim).
"""

from dataclasses import dataclass
import math
from typing import Dict, Mapping, Sequence, Tuple

from cop_balance_msgs_py.contract import (JOINT_OFFSET, JOINT_SIGN, MODEL_DOUBLE_SUPPORT,
                                          MODEL_UPRIGHT, model_streams, ModelStreams)
from cop_balance_msgs_py.paramspec import ParamSpec

from cop_balance_controller import upright
from cop_balance_controller.core import (ANKLE_MODES, ControllerParams, CopBalanceController)
from cop_balance_controller.law import BalanceLaw
from cop_balance_controller.model import (BipedModel, closed_loop_poles,
                                          controllability_determinant, design_gains, linearize,
                                          lqr_gains)

G = 9.81  # [m/s^2]


@dataclass(frozen=True)
class Stability:
    """Poles of the linearized closed loop for one gain set [1/s] and a note for the log."""

    poles: Tuple[complex, ...]
    note: str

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


class DoubleSupport:
    """The frontal five-link biped of sections 3-4: law (26) with the distribution (30)-(35)."""

    name = MODEL_DOUBLE_SUPPORT
    streams: ModelStreams = model_streams(MODEL_DOUBLE_SUPPORT)
    coordinate = 'phi'                      # eq. (25)
    coordinate_label = r'sway $\phi$'
    cop_axis = 'CoP x [cm] (+ left)'
    title = 'CoP weight shift (Ito et al. 2003, Figs. 2-4)'
    integral_unit = 'm s'                   # int (P_d - P_CoP) dt
    robot_mass = BipedModel().total_mass    # [kg] 5.0: M + 2 m + 2 m_f of section 4
    specs = (
        ParamSpec('phi_desired', 0.0, 'phi_d of eq. (26)', 'rad', (-0.5, 0.5)),
        ParamSpec('ankle_mode', 'distribute', 'distribute: minimum-norm joint torques with '
                  'ankle limits (eq. 35); free: hips only', choices=ANKLE_MODES),
        ParamSpec('ankle_margin', 0.8, 'fraction of the foot half width the foot CoP may use',
                  '', (0.0, 1.0)),
        ParamSpec('hip_effort_limit', 20.0, 'hip effort limit', 'N m', (0.0, 200.0)),
        # The geometry defaults are the law's (ControllerParams): declared once, there.
        ParamSpec('x_f', ControllerParams.x_f, 'ankle distance from the midpoint of the ankles',
                  'm', (0.0, 1.0), read_only=True),
        ParamSpec('l_f', ControllerParams.l_f, 'ankle to the side edge of the foot', 'm',
                  (0.0, 0.5), read_only=True),
        ParamSpec('L', ControllerParams.L, 'leg length', 'm', (0.01, 2.0), read_only=True),
        ParamSpec('l_B', ControllerParams.l_B, 'half the distance between the hip joints', 'm',
                  (0.01, 1.0), read_only=True),
    )
    FIELDS = ('kp', 'kd', 'kf', 'phi_desired', 'ankle_mode', 'ankle_margin',
              'hip_effort_limit', 'ankle_effort_limit', 'integral_limit', 'min_total_force',
              'cop_margin', 'x_f', 'l_f', 'L', 'l_B', 'max_corner_force', 'max_joint_speed',
              'max_joint_angle')

    def law_params(self, values: Mapping) -> ControllerParams:
        """The law's frozen parameters (raises ValueError with the reason)."""
        return ControllerParams(joint_sign=JOINT_SIGN, joint_offset=JOINT_OFFSET,
                                **{k: values[k] for k in self.FIELDS})

    def make_law(self, params: ControllerParams) -> BalanceLaw:
        return CopBalanceController(params)

    @staticmethod
    def reduced_model(values: Mapping) -> BipedModel:
        L, l_B = values['L'], values['l_B']
        return BipedModel(L=L, l_B=l_B, l_f=values['l_f'],
                          theta_A0=math.asin(min(max((values['x_f'] - l_B) / L, -1.0), 1.0)))

    def stability(self, values: Mapping, at: float) -> Stability:
        """Poles of the linearized closed loop (eqs. 42-43 with law 26) at sway ``at`` [rad],
        and the controllability determinant of eq. (45)."""
        lin = linearize(self.reduced_model(values), at)
        poles = closed_loop_poles(lin, values['kp'], values['kd'], values['kf'])
        det = controllability_determinant(lin)
        return Stability(tuple(complex(z) for z in poles),
                         f'controllability determinant (eq. 45) {det:.4g}')

    def design(self, values: Mapping, pole: float) -> Tuple[float, float, float]:
        """K_p, K_d, K_f of a triple pole at -pole [1/s] on the linear model at phi = 0."""
        return design_gains(linearize(self.reduced_model(values), 0.0), pole)

    def design_lqr(self, values: Mapping, q: Sequence[float], r: float
                   ) -> Tuple[float, float, float]:
        """K_p, K_d, K_f by LQR on the linear model at phi = 0 (the paper's Riccati design)."""
        return lqr_gains(linearize(self.reduced_model(values), 0.0), q, r)

    def describe(self, values: Mapping) -> str:
        lin = linearize(self.reduced_model(values), 0.0)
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

    name = MODEL_UPRIGHT
    streams: ModelStreams = model_streams(MODEL_UPRIGHT)
    coordinate = 'theta'
    coordinate_label = r'body lean $\theta$'
    cop_axis = 'CoP x [cm] (+ toe)'
    title = 'Upright posture control (Ito et al. 2003, section 2)'
    integral_unit = 'N s'                   # tau_f = int (F_H - F_T - D_d) dt, eq. (8)
    foot_mass = 0.5                         # m [kg] of the shipped upright_biped.urdf
    specs = (
        ParamSpec('theta_desired', 0.0, 'upright: theta_d of eq. (4)', 'rad', (-0.5, 0.5)),
        ParamSpec('body_mass', 4.5, 'upright: body mass M (stability check)', 'kg',
                  (0.01, 1000.0), read_only=True),
        ParamSpec('body_com_height', 0.30, 'upright: ankle to body CoG L', 'm', (0.01, 10.0),
                  read_only=True),
        ParamSpec('body_inertia', 0.465, 'upright: body inertia I about the ankle', 'kg m^2',
                  (1e-4, 1000.0), read_only=True),
        ParamSpec('foot_half_length', 0.06, 'upright: ankle to heel / toe l', 'm',
                  (0.001, 1.0), read_only=True),
    )

    @property
    def robot_mass(self) -> float:
        """[kg] body and foot (5.0 for the shipped model)."""
        return self.spec('body_mass').default + self.foot_mass

    def spec(self, name: str) -> ParamSpec:
        return next(s for s in self.specs if s.name == name)

    def law_params(self, values: Mapping) -> upright.UprightParams:
        return upright.UprightParams(
            kp=values['kp'], kd=values['kd'], kf=values['kf'],
            theta_desired=values['theta_desired'], effort_limit=values['ankle_effort_limit'],
            integral_limit=values['integral_limit'], min_total_force=values['min_total_force'],
            cop_margin=values['cop_margin'], l=values['foot_half_length'],
            max_force=values['max_corner_force'], max_speed=values['max_joint_speed'],
            max_angle=values['max_joint_angle'])

    def make_law(self, params: upright.UprightParams) -> BalanceLaw:
        return upright.UprightController(params)

    @staticmethod
    def _body(values: Mapping) -> Tuple[float, float, float, float]:
        """A = M g (eq. 2 without external force), L, I, l."""
        return (values['body_mass'] * G, values['body_com_height'], values['body_inertia'],
                values['foot_half_length'])

    def stability(self, values: Mapping, at: float) -> Stability:
        """Roots of the characteristic polynomial (theorem of section 2, A = M g) and
        conditions (5)-(7); the loop is linear in theta, so ``at`` does not matter."""
        A, L, I, l_ = self._body(values)
        r = upright.theorem_report(A, L, I, l_, values['kp'], values['kd'], values['kf'])
        held = ', '.join(f'({k}) {"holds" if v else "violated"}'
                         for k, v in r['conditions'].items())
        return Stability(tuple(complex(z) for z in r['poles']), f'theorem conditions {held}')

    def design(self, values: Mapping, pole: float) -> Tuple[float, float, float]:
        """K_p, K_d, K_f of a triple pole at -pole on I l s^3 + (l K_d - I K_f) s^2 +
        l (K_p - A L) s + A L K_f."""
        A, L, I, l_ = self._body(values)
        return upright.upright_gains(I, L, l_, A, pole)

    def describe(self, values: Mapping) -> str:
        A, L, I, l_ = self._body(values)
        return (f'section 2 model: M = {values["body_mass"]} kg, L = {L} m, I = {I} kg m^2, '
                f'l = {l_} m, A = M g = {A:.4f} N (eq. 2 without external force)')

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
        return {'model': self.name,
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
    return PLANTS[MODEL_DOUBLE_SUPPORT]
