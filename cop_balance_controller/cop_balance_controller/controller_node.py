"""ROS 2 node around the CoP balance core: messages -> arrays -> core.step -> messages.

Subscribes /joint_states (matched by joint name) and the four /foot_forces/* wrenches, computes
once per complete same-stamp sample set, and publishes the effort command, the measured CoP and
the generalized state (phi, phi_dot, tau_phi, integral). Outputs carry the stamp of the sample
they were computed from.
"""

import math
import sys
import time

from cop_balance_msgs_py import (CORNER_NAMES, JOINT_NAMES, JOINT_OFFSET, JOINT_SIGN,
                                 NODE_CONTROLLER, STATE_JOINT_DESIRED, STATE_JOINT_INTEGRAL,
                                 STATE_JOINT_PHI,
                                 TOPIC_COMMANDS, TOPIC_CONTROLLER_STATE, TOPIC_COP_DESIRED,
                                 TOPIC_COP_MEASURED, TOPIC_FOOT_FORCES, TOPIC_JOINT_STATES,
                                 WORLD_FRAME)
from cop_balance_msgs_py.params import ParameterTable, ParamSpec
from cop_balance_msgs_py.qos import COMMAND_QOS, SENSOR_QOS, STATUS_QOS
from cop_balance_msgs_py.runtime import run_node, stamp_to_ns
from geometry_msgs.msg import PointStamped, WrenchStamped
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from cop_balance_controller.core import (ANKLE_MODES, CopBalanceController, ControllerParams,
                                         INVALID_INPUT, LOW_LOAD)
from cop_balance_controller.model import (BipedModel, closed_loop_poles,
                                          controllability_determinant, linearize)
from cop_balance_controller.sampling import SampleAssembler

PARAMS = (
    ParamSpec('kp', 81.89, 'K_p of eq. (26), sway stiffness', 'N m/rad', (0.0, 2000.0)),
    ParamSpec('kd', 14.59, 'K_d of eq. (26), sway damping', 'N m s/rad', (0.0, 500.0)),
    ParamSpec('kf', 787.5, 'K_f of eq. (26), CoP integral gain', 'N m/(m s)', (0.0, 20000.0)),
    ParamSpec('phi_desired', 0.0, 'phi_d of eq. (26)', 'rad', (-0.5, 0.5)),
    ParamSpec('ankle_mode', 'distribute',
              'distribute: minimum-norm joint torques with ankle limits (eq. 35); free: hips only',
              choices=ANKLE_MODES),
    ParamSpec('ankle_margin', 0.8, 'fraction of the foot half width the foot CoP may use', '',
              (0.0, 1.0)),
    ParamSpec('hip_effort_limit', 20.0, 'hip effort limit', 'N m', (0.0, 200.0)),
    ParamSpec('ankle_effort_limit', 5.0, 'ankle effort limit', 'N m', (0.0, 200.0)),
    ParamSpec('integral_limit', 0.05, 'cap of the CoP-error integral', 'm s', (0.0, 10.0)),
    ParamSpec('min_total_force', 5.0, 'below this total vertical force the CoP is undefined',
              'N', (0.0, 1000.0)),
    ParamSpec('cop_margin', 0.005, 'desired CoP kept this far inside the support polygon', 'm',
              (0.0, 0.1)),
    ParamSpec('x_f', 0.0969929, 'ankle distance from the midpoint of the ankles', 'm',
              (0.0, 1.0), read_only=True),
    ParamSpec('l_f', 0.03, 'ankle to the side edge of the foot', 'm', (0.0, 0.5),
              read_only=True),
    ParamSpec('L', 0.34, 'leg length', 'm', (0.01, 2.0), read_only=True),
    ParamSpec('l_B', 0.08, 'half the distance between the hip joints', 'm', (0.01, 1.0),
              read_only=True),
    ParamSpec('allow_unstable_gains', False,
              'accept gains whose linearized closed loop is unstable (experiments only)'),
    ParamSpec('nominal_rate_hz', 1000.0, 'expected sample rate (dt of the first sample)', 'Hz',
              (1.0, 100000.0), read_only=True),
)
CORE_FIELDS = ('kp', 'kd', 'kf', 'phi_desired', 'ankle_mode', 'ankle_margin', 'hip_effort_limit',
               'ankle_effort_limit', 'integral_limit', 'min_total_force', 'cop_margin', 'x_f',
               'l_f', 'L', 'l_B')


def core_params(values) -> ControllerParams:
    """The frozen core dataclass from a parameter dict (raises ValueError with the reason)."""
    return ControllerParams(joint_sign=JOINT_SIGN, joint_offset=JOINT_OFFSET,
                            **{k: values[k] for k in CORE_FIELDS})


def stability_report(values, phi: float):
    """Poles of the linearized closed loop (eqs. 42-43 with law 26) at sway phi and the
    controllability determinant (eq. 45), for the geometry in ``values``."""
    L, l_B = values['L'], values['l_B']
    model = BipedModel(L=L, l_B=l_B, l_f=values['l_f'],
                       theta_A0=math.asin(min(max((values['x_f'] - l_B) / L, -1.0), 1.0)))
    lin = linearize(model, phi)
    poles = closed_loop_poles(lin, values['kp'], values['kd'], values['kf'])
    worst = max(poles, key=lambda z: z.real)
    fmt = lambda z: f'{z.real:.3f}{z.imag:+.3f}j'  # noqa: E731
    return {'poles': ', '.join(fmt(z) for z in poles), 'worst': fmt(worst),
            'max_real': float(worst.real), 'det': controllability_determinant(lin)}


class ControllerNode(Node):

    def __init__(self) -> None:
        super().__init__(NODE_CONTROLLER)
        self.controller = None
        self._phi_now = 0.0
        self._allow_unstable = False
        self.table = ParameterTable(self, PARAMS, self._apply)
        self.controller = CopBalanceController(self._params)
        self.nominal_dt = 1.0 / self.table.values['nominal_rate_hz']
        self.assembler = SampleAssembler(1 + len(CORNER_NAMES))
        self.P_d = None
        self._last_stamp = None
        self._name_order = None
        self._index = None
        self.samples = 0
        self.latencies = []
        self._episodes = {}
        self.pub_cmd = self.create_publisher(Float64MultiArray, TOPIC_COMMANDS, COMMAND_QOS)
        self.pub_cop = self.create_publisher(PointStamped, TOPIC_COP_MEASURED, STATUS_QOS)
        self.pub_state = self.create_publisher(JointState, TOPIC_CONTROLLER_STATE, STATUS_QOS)
        self.create_subscription(JointState, TOPIC_JOINT_STATES, self._on_joints, SENSOR_QOS)
        for k, corner in enumerate(CORNER_NAMES):
            self.create_subscription(WrenchStamped, TOPIC_FOOT_FORCES[corner],
                                     lambda msg, k=k: self._on_wrench(k, msg), SENSOR_QOS)
        self.create_subscription(PointStamped, TOPIC_COP_DESIRED, self._on_desired, STATUS_QOS)
        self._cmd = Float64MultiArray()
        self._cop = PointStamped()
        self._cop.header.frame_id = WORLD_FRAME
        self._state = JointState()
        self._state.name = [STATE_JOINT_PHI, STATE_JOINT_INTEGRAL, STATE_JOINT_DESIRED]

    def _apply(self, values) -> None:
        params = core_params(values)
        old = getattr(self, '_params', None)
        gains = (params.kp, params.kd, params.kf)
        if old is None or gains != (old.kp, old.kd, old.kf) or \
                values['allow_unstable_gains'] != self._allow_unstable:
            report = stability_report(values, self._phi_now)
            if report['max_real'] >= 0.0 and not values['allow_unstable_gains']:
                raise ValueError(
                    f'gains kp={params.kp} kd={params.kd} kf={params.kf} make the linearized '
                    f'loop unstable at phi={self._phi_now:.4f} rad: pole {report["worst"]} '
                    f'(set allow_unstable_gains to override)')
            self.get_logger().info(
                f'gains kp={params.kp} kd={params.kd} kf={params.kf}: closed-loop poles '
                f'{report["poles"]} at phi={self._phi_now:.4f} rad; controllability '
                f'determinant (eq. 45) {report["det"]:.4g}')
        self._allow_unstable = values['allow_unstable_gains']
        self._params = params
        if self.controller is not None:
            self.controller.set_params(params)

    def _episode(self, key: str, active: bool, text: str) -> None:
        """Log a condition once when it starts and once when it ends."""
        was = self._episodes.get(key, False)
        if active and not was:
            self.get_logger().warning(text)
        elif was and not active:
            self.get_logger().info(f'recovered: {key}')
        self._episodes[key] = active

    def _on_desired(self, msg: PointStamped) -> None:
        if math.isfinite(msg.point.x):
            self.P_d = msg.point.x
            self._episode('desired_invalid', False, '')
        else:
            self._episode('desired_invalid', True, 'ignoring non-finite desired CoP')

    def _on_joints(self, msg: JointState) -> None:
        names = tuple(msg.name)
        if names != self._name_order:
            try:
                if len(set(names)) != len(names):
                    raise ValueError('duplicate joint names')
                index = tuple(names.index(j) for j in JOINT_NAMES)
            except ValueError as exc:
                self._episode('joint_names', True,
                              f'rejecting joint states: need joints {JOINT_NAMES}, got {names} '
                              f'({exc})')
                return
            self._name_order, self._index = names, index
            self._episode('joint_names', False, '')
        n = len(names)
        if len(msg.position) != n or len(msg.velocity) != n:
            self._episode('joint_lengths', True, 'rejecting joint states: position/velocity '
                          'arrays do not match the names')
            return
        self._episode('joint_lengths', False, '')
        pos, vel = msg.position, msg.velocity
        i = self._index
        value = ((pos[i[0]], pos[i[1]], pos[i[2]], pos[i[3]]),
                 (vel[i[0]], vel[i[1]], vel[i[2]], vel[i[3]]))
        self._add(stamp_to_ns(msg.header.stamp), 0, value)

    def _on_wrench(self, k: int, msg: WrenchStamped) -> None:
        self._add(stamp_to_ns(msg.header.stamp), 1 + k, msg.wrench.force.z)

    def _add(self, stamp: int, source: int, value) -> None:
        done = self.assembler.add(stamp, source, value)
        if done is None:
            return
        try:
            self._compute(done)
        except Exception:
            if rclpy.ok():
                raise
            # SIGINT/SIGTERM shut the context down while this sample was in flight.

    def _compute(self, done) -> None:
        t0 = time.perf_counter()
        stamp, values = done
        (q, q_dot) = values[0]
        F = values[1:]
        dt = self.nominal_dt
        if self._last_stamp is not None:
            gap = (stamp - self._last_stamp) * 1e-9
            if 0.0 < gap <= 0.1:
                dt = gap
        self._last_stamp = stamp
        P_d = self.P_d
        if P_d is None:  # no desired CoP yet: hold the present CoP (no integration)
            F_all = sum(F)
            p = self._params
            P_d = (((F[3] - F[0]) * (p.x_f + p.l_f) + (F[2] - F[1]) * (p.x_f - p.l_f)) / F_all
                   if F_all > p.min_total_force else 0.0)
        r = self.controller.step(dt, q, q_dot, F, P_d)
        if r.phi == r.phi:  # not NaN
            self._phi_now = r.phi
        self._episode('invalid_input', r.status == INVALID_INPUT,
                      'invalid sensor sample (non-finite, negative force or bad dt): '
                      'commanding zero effort')
        self._episode('low_load', r.status == LOW_LOAD,
                      f'total vertical force {r.F_all:.2f} N below min_total_force: CoP '
                      'undefined, damping only')
        cmd = self._cmd
        cmd.data = list(r.tau)
        self.pub_cmd.publish(cmd)
        self.latencies.append(time.perf_counter() - t0)
        if len(self.latencies) > 200000:
            del self.latencies[:100000]
        sec, nsec = divmod(stamp, 1_000_000_000)
        if math.isfinite(r.P_cop):
            cop = self._cop
            cop.header.stamp.sec, cop.header.stamp.nanosec = sec, nsec
            cop.point.x = r.P_cop
            self.pub_cop.publish(cop)
        st = self._state
        st.header.stamp.sec, st.header.stamp.nanosec = sec, nsec
        phi = r.phi if math.isfinite(r.phi) else 0.0
        phi_dot = r.phi_dot if math.isfinite(r.phi_dot) else 0.0
        st.position = [phi, r.integral, r.P_d]
        st.velocity = [phi_dot, 0.0, 0.0]
        st.effort = [r.tau_phi, self._params.kf * r.integral, 0.0]
        self.pub_state.publish(st)
        self.samples += 1


def _summary(node: ControllerNode) -> None:
    lat = sorted(node.latencies)
    if lat:
        p50 = lat[len(lat) // 2] * 1e6
        p99 = lat[min(len(lat) - 1, int(0.99 * len(lat)))] * 1e6
        node.get_logger().info(
            f'{node.samples} samples; compute+publish latency p50 {p50:.1f} us, p99 {p99:.1f} us;'
            f' dropped incomplete {node.assembler.dropped_incomplete}, stale '
            f'{node.assembler.rejected_stale}')


def main(args=None) -> int:
    return run_node(ControllerNode, args, on_shutdown=_summary)


if __name__ == '__main__':
    sys.exit(main())
