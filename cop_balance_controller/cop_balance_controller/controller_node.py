"""ROS 2 node around the CoP balance core: messages -> arrays -> core.step -> messages.

Subscribes /joint_states (matched by joint name) and the four /foot_forces/* wrenches, groups
them into samples by stamp (the load cells within ``stamp_tolerance`` of a period of the joint
states: ros2_control stamps each broadcaster microseconds apart), computes once per complete
sample - the newest one: when messages of newer samples are already waiting (the node fell
behind), they are taken first and the older complete samples are skipped and counted - and
publishes the effort command, the measured CoP and the generalized state (phi, phi_dot,
tau_phi, integral). Outputs carry the joint-state stamp of the sample they were computed from.

Faults and their reactions (each logged once when it starts and once when it ends, and reported
on /diagnostics with its level and reason):

* bad sample (non-finite, negative or implausible value, missing or duplicate joint, arrays of
  mismatched length, stale or jumping stamp): rejected; a sample whose values are bad is answered
  with zero effort (ERROR), one that cannot be assembled gets no command;
* total vertical force below ``min_total_force``: damping only, integral frozen (WARN); when the
  load returns the integral restarts from the state, so the torque does not jump;
* no complete sample for ``sensor_timeout`` of node time (ROS time: the sim clock with
  use_sim_time): SAFE MODE - one zero-effort command, ERROR naming the silent streams; the first
  sample after it restarts bumplessly. If the sim clock stops too (lockstep sim waiting, paused),
  nothing is commanded and a WARN says so;
* desired CoP outside the support polygon less ``cop_margin``: clamped (WARN);
* effort limits cutting the torques: integral held (conditional integration), WARN.

Every (re)start - the first sample, after low load, after safe mode, after a driver time-base
change - initializes the integral from the measured joint efforts (core.restart_from).
"""

import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from cop_balance_msgs_py import (JOINT_OFFSET, JOINT_SIGN, MODEL_DOUBLE_SUPPORT, MODEL_UPRIGHT,
                                 MODELS, model_streams, NODE_CONTROLLER,
                                 TOPIC_COMMANDS, TOPIC_CONTROLLER_STATE, TOPIC_COP_DESIRED,
                                 TOPIC_COP_MEASURED, TOPIC_DIAGNOSTICS, TOPIC_JOINT_STATES,
                                 WORLD_FRAME)
from cop_balance_msgs_py.cdr import (CdrError, decode_wrench_force_z, JointStateDecoder,
                                     Float64ArrayEncoder, JointStateEncoder, PointStampedEncoder)
from cop_balance_msgs_py.params import ParameterTable, ParamSpec
from cop_balance_msgs_py.qos import COMMAND_QOS, SENSOR_QOS, STATUS_QOS
from cop_balance_msgs_py.runtime import decode_raw, run_node, stamp_to_ns
from geometry_msgs.msg import PointStamped, WrenchStamped
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from cop_balance_controller.core import (ANKLE_MODES, CopBalanceController, ControllerParams,
                                         INVALID_INPUT, LOW_LOAD, OK)
from cop_balance_controller.model import (BipedModel, closed_loop_poles,
                                          controllability_determinant, linearize)
from cop_balance_controller.sampling import SampleAssembler
from cop_balance_controller import upright

PARAMS = (
    ParamSpec('model', MODEL_DOUBLE_SUPPORT, 'double_support: law (26) on the frontal biped; '
              'upright: law (4)/(17) on the sagittal body-on-foot model of section 2',
              choices=MODELS, read_only=True),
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
    ParamSpec('integral_limit', 0.05, 'cap of the integral (double_support: of the CoP error '
              '[m s]; upright: of F_H - F_T [N s])', '', (0.0, 1000.0)),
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
    ParamSpec('max_corner_force', 1000.0, 'a corner force beyond this is a sensor fault', 'N',
              (1.0, 1.0e6)),
    ParamSpec('max_joint_speed', 100.0, 'a joint speed beyond this is a sensor fault', 'rad/s',
              (0.1, 1.0e4)),
    ParamSpec('max_joint_angle', 6.2832, 'a |joint angle| beyond this is a sensor fault', 'rad',
              (0.1, 100.0)),
    ParamSpec('sensor_timeout', 0.1, 'no complete sample for this long: safe mode', 's',
              (0.005, 60.0)),
    ParamSpec('stamp_tolerance', 0.3, 'a load-cell message belongs to the sample whose '
              'joint-state stamp is this close, as a fraction of the nominal period (< 0.5: '
              'neighbouring samples never share a window)', '', (0.0, 0.49), read_only=True),
    ParamSpec('max_stamp_jump', 1.0, 'a sample stamp this far from the last one is rejected '
              '(twice in a row: a new time base)', 's', (0.001, 3600.0), read_only=True),
    ParamSpec('diagnostics_period', 0.5, 'period of /diagnostics (also sent on every change)',
              's', (0.05, 60.0), read_only=True),
    ParamSpec('theta_desired', 0.0, 'upright: theta_d of eq. (4)', 'rad', (-0.5, 0.5)),
    ParamSpec('body_mass', 4.5, 'upright: body mass M (stability check)', 'kg', (0.01, 1000.0),
              read_only=True),
    ParamSpec('body_com_height', 0.30, 'upright: ankle to body CoG L', 'm', (0.01, 10.0),
              read_only=True),
    ParamSpec('body_inertia', 0.465, 'upright: body inertia I about the ankle', 'kg m^2',
              (1e-4, 1000.0), read_only=True),
    ParamSpec('foot_half_length', 0.06, 'upright: ankle to heel / toe l', 'm', (0.001, 1.0),
              read_only=True),
    ParamSpec('episode_hold', 0.5, 'a condition counts as ended after this long without it '
              '(one log line per episode, not per sample)', 's', (0.0, 60.0)),
)
CORE_FIELDS = ('kp', 'kd', 'kf', 'phi_desired', 'ankle_mode', 'ankle_margin', 'hip_effort_limit',
               'ankle_effort_limit', 'integral_limit', 'min_total_force', 'cop_margin', 'x_f',
               'l_f', 'L', 'l_B', 'max_corner_force', 'max_joint_speed', 'max_joint_angle')


def core_params(values):
    """The frozen core dataclass from a parameter dict (raises ValueError with the reason)."""
    if values['model'] == MODEL_UPRIGHT:
        return upright.UprightParams(
            kp=values['kp'], kd=values['kd'], kf=values['kf'],
            theta_desired=values['theta_desired'], effort_limit=values['ankle_effort_limit'],
            integral_limit=values['integral_limit'], min_total_force=values['min_total_force'],
            cop_margin=values['cop_margin'], l=values['foot_half_length'],
            max_force=values['max_corner_force'], max_speed=values['max_joint_speed'],
            max_angle=values['max_joint_angle'])
    return ControllerParams(joint_sign=JOINT_SIGN, joint_offset=JOINT_OFFSET,
                            **{k: values[k] for k in CORE_FIELDS})


def make_core(params):
    if isinstance(params, upright.UprightParams):
        return upright.UprightController(params)
    return CopBalanceController(params)


def stability_report(values, phi: float):
    """Poles of the linearized closed loop (eqs. 42-43 with law 26) at sway phi and the
    controllability determinant (eq. 45), for the geometry in ``values``; for the upright model
    the roots of its characteristic polynomial (theorem of section 2, A = M g) and conditions
    (5)-(7)."""
    fmt = lambda z: f'{z.real:.3f}{z.imag:+.3f}j'  # noqa: E731
    if values['model'] == MODEL_UPRIGHT:
        r = upright.stability_report(values['body_mass'] * 9.81, values['body_com_height'],
                                     values['body_inertia'], values['foot_half_length'],
                                     values['kp'], values['kd'], values['kf'])
        held = ', '.join(f'({k}) {"holds" if v else "violated"}'
                         for k, v in r['conditions'].items())
        return {'poles': ', '.join(fmt(z) for z in r['poles']), 'worst': fmt(r['worst']),
                'max_real': r['max_real'], 'extra': f'theorem conditions {held}'}
    L, l_B = values['L'], values['l_B']
    model = BipedModel(L=L, l_B=l_B, l_f=values['l_f'],
                       theta_A0=math.asin(min(max((values['x_f'] - l_B) / L, -1.0), 1.0)))
    lin = linearize(model, phi)
    poles = closed_loop_poles(lin, values['kp'], values['kd'], values['kf'])
    worst = max(poles, key=lambda z: z.real)
    det = controllability_determinant(lin)
    return {'poles': ', '.join(fmt(z) for z in poles), 'worst': fmt(worst),
            'max_real': float(worst.real), 'det': det,
            'extra': f'controllability determinant (eq. 45) {det:.4g}'}


LEVEL_NAMES = {0: 'OK', 1: 'WARN', 2: 'ERROR'}


class Episodes:
    """Conditions that start and end: logged once at each edge, reported with a level.

    A condition starts at once and ends only after ``hold`` s (node time) without it, so a
    condition that flickers from sample to sample is one episode, one log line.
    """

    def __init__(self, logger) -> None:
        self.logger = logger
        self.active = {}        # key -> (level, text)
        self.last_seen = {}     # key -> time [s]
        self.count = {}         # key -> number of episodes
        self.changed = False

    def update(self, key: str, present: bool, now: float, hold: float, level: int = 1,
               text: str = '') -> None:
        if present:
            self.last_seen[key] = now
            if key not in self.active:
                self.active[key] = (level, text)
                self.count[key] = self.count.get(key, 0) + 1
                # Two call sites: rclpy refuses one call site logging at two severities.
                if level >= 2:
                    self.logger.error(text)
                else:
                    self.logger.warning(text)
                self.changed = True
        elif key in self.active and now - self.last_seen.get(key, now) >= hold:
            del self.active[key]
            self.logger.info(f'recovered: {key}')
            self.changed = True

    def end(self, key: str) -> None:
        """End a condition at once (its cause is known to be gone)."""
        if key in self.active:
            del self.active[key]
            self.logger.info(f'recovered: {key}')
            self.changed = True

    def level(self) -> int:
        return max((lv for lv, _ in self.active.values()), default=0)


class ControllerNode(Node):

    def __init__(self) -> None:
        super().__init__(NODE_CONTROLLER)
        self.controller = None
        self._phi_now = 0.0
        self._allow_unstable = False
        self.table = ParameterTable(self, PARAMS, self._apply)
        v = self.table.values
        self.model = v['model']
        self.streams = model_streams(self.model)
        n_joints = len(self.streams.joints)
        self.controller = make_core(self._params)
        self.nominal_dt = 1.0 / v['nominal_rate_hz']
        self.assembler = SampleAssembler(
            1 + len(self.streams.corners),
            tolerance_ns=int(v['stamp_tolerance'] * 1e9 / v['nominal_rate_hz']),
            max_jump_ns=int(v['max_stamp_jump'] * 1e9))
        self.P_d = None
        self._last_stamp = None
        self._name_order = None
        self._index = None
        self.samples = 0
        self.latencies = []
        self.episodes = Episodes(self.get_logger())
        # Rejected inputs by kind, commands by kind: the numbers /diagnostics reports.
        self.rejected = {'invalid_values': 0, 'joint_names': 0, 'array_lengths': 0,
                         'desired_invalid': 0, 'malformed': 0}
        self.safe_commands = 0
        self.nonfinite_commands = 0
        self.restarts = 0
        self._need_restart = True        # the first sample starts from the measured effort
        self._time_bases = 0
        self._stamp_rejects = 0   # stale + jumping stamps seen at the last step
        self._safe = False
        self._clock = self.get_clock()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._sample_ros = None           # node time of the last complete sample [ns]
        self._sample_wall = None          # steady time of the last complete sample [s]
        # steady time of each stream's last message
        self._arrival = [None] * (1 + len(self.streams.corners))
        self.pub_cmd = self.create_publisher(Float64MultiArray, TOPIC_COMMANDS, COMMAND_QOS)
        self.pub_cop = self.create_publisher(PointStamped, TOPIC_COP_MEASURED, STATUS_QOS)
        self.pub_state = self.create_publisher(JointState, TOPIC_CONTROLLER_STATE, STATUS_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, STATUS_QOS)
        # The sensor streams arrive as CDR bytes and the outputs leave as bytes (cdr module:
        # rclpy's message conversion cost more than the whole control step).
        self._sensor_subs = [(self.create_subscription(
            JointState, TOPIC_JOINT_STATES, self._on_joints, SENSOR_QOS, raw=True),
            self._read_joints)]
        for k, topic in enumerate(self.streams.corner_topics):
            self._sensor_subs.append((self.create_subscription(
                WrenchStamped, topic, lambda buf, k=k: self._on_wrench(k, buf), SENSOR_QOS,
                raw=True), lambda buf, k=k: self._read_wrench(k, buf)))
        self.create_subscription(PointStamped, TOPIC_COP_DESIRED, self._on_desired, STATUS_QOS)
        self._decode_joints = JointStateDecoder()
        self._encode_cmd = Float64ArrayEncoder(n_joints)
        self._encode_cop = PointStampedEncoder(WORLD_FRAME)
        self._encode_state = JointStateEncoder(self.streams.state_names)
        self._zero = [0.0] * n_joints
        self._diag_due = 0.0
        self.create_timer(0.02, self._watchdog, clock=self._steady)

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
                f'{report["poles"]} at phi={self._phi_now:.4f} rad; {report["extra"]}')
        self._allow_unstable = values['allow_unstable_gains']
        self._params = params
        if self.controller is not None:
            self.controller.set_params(params)

    # -- episodes and diagnostics --------------------------------------------------------------
    def _now_s(self) -> float:
        return self._clock.now().nanoseconds * 1e-9

    def _flag(self, key: str, present: bool, level: int = 1, text: str = '',
              now: float = None) -> None:
        if present or key in self.episodes.active:
            self.episodes.update(key, present, self._now_s() if now is None else now,
                                 self.table.values['episode_hold'], level, text)

    def _watchdog(self) -> None:
        """Steady 50 Hz: sensor timeout / safe mode, episode ends, /diagnostics."""
        v = self.table.values
        wall = time.monotonic()
        now = self._now_s()
        timeout = v['sensor_timeout']
        if self._sample_wall is not None and now > 0.0:
            silent_ros = now - self._sample_ros * 1e-9
            silent_wall = wall - self._sample_wall
            if silent_ros > timeout:
                if not self._safe:
                    self._enter_safe_mode(silent_ros, wall)
                self.episodes.end('clock_stopped')
            elif silent_wall > timeout and not self._safe:
                self._flag('clock_stopped', True, 1,
                           f'no sensor sample for {silent_wall:.2f} s while the node clock '
                           'stands still too (simulation paused or a lockstep sim waiting): '
                           'nothing commanded', now)
            else:
                self.episodes.end('clock_stopped')
        timed = ('sensor_timeout', 'clock_stopped')
        for key in [k for k in self.episodes.active if k not in timed]:
            self.episodes.update(key, False, now, v['episode_hold'])
        if self.episodes.changed or wall >= self._diag_due:
            self._publish_diagnostics(wall)

    def _enter_safe_mode(self, silent: float, wall: float) -> None:
        timeout = self.table.values['sensor_timeout']
        names = ['joint_states'] + list(self.streams.corners)
        quiet = [n for n, t in zip(names, self._arrival) if t is None or wall - t > timeout]
        why = (f'streams silent: {", ".join(quiet)}' if quiet
               else 'messages arrive but no complete valid sample')
        self._safe = True
        self._need_restart = True
        self.pub_cmd.publish(self._encode_cmd(self._zero))
        self.safe_commands += 1
        self._flag('sensor_timeout', True, 2,
                   f'SAFE MODE: no complete sensor sample for {silent:.3f} s ({why}); '
                   'commanded zero effort', self._now_s())

    def _publish_diagnostics(self, wall: float) -> None:
        ep = self.episodes
        ep.changed = False
        self._diag_due = wall + self.table.values['diagnostics_period']
        level = ep.level()
        st = DiagnosticStatus()
        st.name = f'{NODE_CONTROLLER}: balance'
        st.hardware_id = 'cop_balance'
        st.level = bytes([level])
        if ep.active:
            st.message = '; '.join(f'{k}: {t}' for k, (lv, t) in sorted(ep.active.items()))
        elif self._sample_wall is None:
            st.message = 'waiting for the first complete sensor sample'
        else:
            st.message = 'balancing'
        a = self.assembler
        values = {'samples': self.samples, 'safe_mode': self._safe,
                  'safe_commands': self.safe_commands,
                  'nonfinite_commands': self.nonfinite_commands,
                  'bumpless_restarts': self.restarts,
                  'rejected_stale_stamps': a.rejected_stale,
                  'rejected_stamp_jumps': a.rejected_jump,
                  'time_base_changes': a.time_base_changes,
                  'dropped_incomplete': a.dropped_incomplete,
                  'skipped_stale_samples': a.skipped_stale,
                  'integral_m_s': f'{self.controller.integral:.6g}',
                  **{f'rejected_{k}': n for k, n in self.rejected.items()},
                  **{f'episodes_{k}': n for k, n in sorted(ep.count.items())}}
        st.values = [KeyValue(key=k, value=str(x)) for k, x in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self._clock.now().to_msg()
        msg.status = [st]
        self.pub_diag.publish(msg)

    # -- inputs ----------------------------------------------------------------------------
    def _on_desired(self, msg: PointStamped) -> None:
        x = msg.point.x
        if math.isfinite(x):
            self.P_d = x
            self._flag('desired_invalid', False)
        else:
            self.rejected['desired_invalid'] += 1
            self._flag('desired_invalid', True, 1, f'ignoring non-finite desired CoP {x}; '
                       f'keeping {self.P_d}')

    def _malformed(self, stream: str, exc: Exception) -> None:
        self.rejected['malformed'] += 1
        self._flag('malformed', True, 2, f'rejecting a {stream} message that does not '
                   f'deserialize ({exc})')

    def _on_joints(self, buf: bytes) -> None:
        self._add(0, self._read_joints(buf))

    def _on_wrench(self, k: int, buf: bytes) -> None:
        self._add(1 + k, self._read_wrench(k, buf))

    def _read_joints(self, buf: bytes):
        """(stamp, (q, q_dot, effort)) in the contract's joint order, or None (counted)."""
        self._arrival[0] = time.monotonic()
        try:
            stamp, names, pos, vel, eff = decode_raw(
                buf, self._decode_joints, JointState, lambda m: (
                    stamp_to_ns(m.header.stamp), tuple(m.name), m.position, m.velocity,
                    m.effort))
        except CdrError as exc:
            self._malformed('joint_states', exc)
            return None
        if names != self._name_order:
            try:
                if len(set(names)) != len(names):
                    raise ValueError('duplicate joint names')
                index = tuple(names.index(j) for j in self.streams.joints)
            except ValueError as exc:
                self.rejected['joint_names'] += 1
                self._flag('joint_names', True, 2,
                           f'rejecting joint states: need joints {self.streams.joints}, got '
                           f'{names} '
                           f'({exc})')
                return None
            self._name_order, self._index = names, index
            self._flag('joint_names', False)
        n = len(names)
        if len(pos) != n or len(vel) != n or len(eff) not in (0, n):
            self.rejected['array_lengths'] += 1
            self._flag('array_lengths', True, 2,
                       f'rejecting joint states: {n} names but {len(pos)} positions, '
                       f'{len(vel)} velocities, {len(eff)} efforts')
            return None
        i = self._index
        if len(i) == 4:  # the double-support hot path, unrolled
            value = ((pos[i[0]], pos[i[1]], pos[i[2]], pos[i[3]]),
                     (vel[i[0]], vel[i[1]], vel[i[2]], vel[i[3]]),
                     (eff[i[0]], eff[i[1]], eff[i[2]], eff[i[3]]) if len(eff) else ())
        else:
            value = (tuple(pos[k] for k in i), tuple(vel[k] for k in i),
                     tuple(eff[k] for k in i) if len(eff) else ())
        return stamp, value

    def _read_wrench(self, k: int, buf: bytes):
        """(stamp, force.z) of load cell k, or None (counted)."""
        self._arrival[1 + k] = time.monotonic()
        try:
            return decode_raw(buf, decode_wrench_force_z, WrenchStamped, lambda m: (
                stamp_to_ns(m.header.stamp), m.wrench.force.z))
        except CdrError as exc:
            self._malformed(self.streams.corners[k], exc)
            return None

    def _add(self, source: int, read) -> None:
        if read is None or not self.assembler.add(source, *read):
            return
        # A sample is complete. Messages of newer samples may be waiting already (the node fell
        # behind): take them first, so the step acts on the newest complete sample.
        for k, (sub, reader) in enumerate(self._sensor_subs):
            for _ in range(self.assembler.max_pending):
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                got = reader(taken[0])
                if got is not None:
                    self.assembler.add(k, *got)
        done = self.assembler.pop_newest()
        if done is None:
            return
        try:
            self._compute(done)
        except Exception:
            if rclpy.ok():
                raise
            # SIGINT/SIGTERM shut the context down while this sample was in flight.

    # -- the control step ------------------------------------------------------------------
    def _compute(self, done) -> None:
        t0 = time.perf_counter()
        stamp, values = done
        (q, q_dot, tau_meas) = values[0]
        F = values[1:]
        dt = self.nominal_dt
        if self._last_stamp is not None:
            gap = (stamp - self._last_stamp) * 1e-9
            if 0.0 < gap <= 0.1:
                dt = gap
        self._last_stamp = stamp
        if self.assembler.time_base_changes != self._time_bases:
            self._time_bases = self.assembler.time_base_changes
            self._need_restart = True
        P_d = self.P_d
        ctrl = self.controller
        if P_d is None:  # no desired CoP yet: hold the present CoP (no integration)
            P_d = ctrl.cop(F)
        # (Re)start bumplessly once the robot stands loaded again (the integral stays frozen
        # through a low-load episode).
        restart = self._need_restart and sum(F) >= self._params.min_total_force
        if restart:
            ctrl.restart_from(q, q_dot, tau_meas)
        r = ctrl.step(dt, q, q_dot, F, P_d)
        if restart and r.status == OK:
            self._need_restart = False
            self.restarts += 1
        tau = r.tau
        if not math.isfinite(sum(tau)):    # never sent: the core's promise, checked anyway
            self.nonfinite_commands += 1
            tau = self._zero
        self.pub_cmd.publish(self._encode_cmd(tau))
        self.latencies.append(time.perf_counter() - t0)
        if len(self.latencies) > 200000:
            del self.latencies[:100000]
        sec, nsec = divmod(stamp, 1_000_000_000)
        if math.isfinite(r.P_cop):
            self.pub_cop.publish(self._encode_cop(sec, nsec, r.P_cop))
        phi = r.phi if math.isfinite(r.phi) else 0.0
        phi_dot = r.phi_dot if math.isfinite(r.phi_dot) else 0.0
        self.pub_state.publish(self._encode_state(
            sec, nsec, (phi, r.integral, r.P_d), (phi_dot, 0.0, 0.0),
            (r.tau_phi, self._params.kf * r.integral, 0.0)))
        self.samples += 1
        self._after_step(r, P_d, stamp)

    def _after_step(self, r, P_d_requested: float, stamp: int) -> None:
        """Bookkeeping off the latency path: timing, episodes."""
        now_ns = self._clock.now().nanoseconds
        # With use_sim_time the node clock reads 0 until the first /clock arrives (the sim
        # sends it after the sample): the sample's stamp is then the node time it stands for.
        # (Otherwise a controller started at t = 0.6 s saw 0.6 s of "silence" and went to
        # safe mode on its first sample.)
        self._sample_ros, self._sample_wall = (now_ns if now_ns > 0 else stamp), time.monotonic()
        now = now_ns * 1e-9
        if r.phi == r.phi:  # not NaN
            self._phi_now = r.phi
        if self._safe:
            self._safe = False
            self.episodes.end('sensor_timeout')
        invalid = r.status == INVALID_INPUT
        if invalid:
            self.rejected['invalid_values'] += 1
        self._flag('invalid_input', invalid, 2,
                   'invalid sensor sample (non-finite, negative or implausible value, or bad '
                   'dt): commanding zero effort', now)
        low = r.status == LOW_LOAD
        if low:
            self._need_restart = True
        self._flag('low_load', low, 1,
                   f'total vertical force {r.F_all:.2f} N below min_total_force: CoP '
                   'undefined, damping only, integral frozen', now)
        clamped = not invalid and P_d_requested != r.P_d
        self._flag('desired_clamped', clamped, 1,
                   f'desired CoP {P_d_requested:+.4f} m outside the support polygon: clamped '
                   f'to {r.P_d:+.4f} m', now)
        self._flag('effort_saturated', r.clipped, 1,
                   'effort limits cut the joint torques: integral held (anti-windup)', now)
        a = self.assembler
        self._flag('stamps', a.rejected_jump + a.rejected_stale > self._stamp_rejects, 1,
                   f'rejected samples with stale or jumping stamps (stale '
                   f'{a.rejected_stale}, jumps {a.rejected_jump})', now)
        self._stamp_rejects = a.rejected_jump + a.rejected_stale


def _summary(node: ControllerNode) -> None:
    lat = sorted(node.latencies)
    if lat:
        p50 = lat[len(lat) // 2] * 1e6
        p99 = lat[min(len(lat) - 1, int(0.99 * len(lat)))] * 1e6
        node.get_logger().info(
            f'{node.samples} samples; compute+publish latency p50 {p50:.1f} us, p99 {p99:.1f} us;'
            f' dropped incomplete {node.assembler.dropped_incomplete}, skipped stale '
            f'{node.assembler.skipped_stale}, rejected stale stamps '
            f'{node.assembler.rejected_stale}')


def main(args=None) -> int:
    return run_node(ControllerNode, args, on_shutdown=_summary)


if __name__ == '__main__':
    sys.exit(main())
