"""ROS 2 node around the balance laws' core: messages -> arrays -> the law's step -> messages.

Subscribes /joint_states (matched by joint name) and the four /foot_forces/* wrenches, groups
them into samples by stamp (each load-cell message to the nearest joint-state stamp within
``stamp_tolerance`` of a period: ros2_control stamps each broadcaster microseconds apart, a
driver stamping at publish time hundreds of microseconds), computes once per complete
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
  nothing is commanded and a WARN says so. Silence is judged on the time the node ran: after
  the node itself stood still (WARN, counted as ``stalls``), from when it resumed;
* desired CoP outside the support polygon less ``cop_margin``: clamped (WARN);
* effort limits cutting the torques: integral held (conditional integration), WARN.

Every (re)start - the first sample, after low load, after safe mode, after a driver time-base
change - initializes the integral from the measured joint efforts (the law's restart_from).
The rules of one step (dt, restart, no desired CoP yet, the non-finite guard, the step's
conditions) are balance_loop.BalanceLoop's, which the headless runs step too; this node adds
the messages, the association (sampling), safe mode and the episodes.
"""

import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from cop_balance_msgs_py import (MATCHED_READERS, NODE_CONTROLLER, relative, STATUS_CONTROLLER,
                                 TOPIC_COMMANDS,
                                 TOPIC_CONTROLLER_STATE, TOPIC_COP_DESIRED, TOPIC_COP_MEASURED,
                                 TOPIC_DIAGNOSTICS, TOPIC_JOINT_STATES, TOPIC_ROBOT_DESCRIPTION,
                                 WORLD_FRAME)
from cop_balance_msgs_py.cdr import (CdrError, decode_wrench_force_z, JointStateDecoder,
                                     Float64ArrayEncoder, JointStateEncoder, PointStampedEncoder)
from cop_balance_msgs_py.description import load
from cop_balance_msgs_py.params import ParameterTable
from cop_balance_msgs_py.qos import COMMAND_QOS, DESCRIPTION_QOS, SENSOR_QOS, STATUS_QOS
from cop_balance_msgs_py.realtime import configure as configure_realtime
from cop_balance_msgs_py.runtime import (decode_raw, Refusable, run_node, Stalls, stamp_to_ns,
                                         take)
from geometry_msgs.msg import PointStamped, WrenchStamped
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

from cop_balance_controller.balance_loop import BalanceLoop
from cop_balance_controller.controller_params import PARAMS
from cop_balance_controller.episodes import Episodes
from cop_balance_controller.law import INVALID_INPUT
from cop_balance_controller.plants import format_pole, Hardware, PLANTS
from cop_balance_controller.sampling import SampleAssembler


class ControllerNode(Node, Refusable):

    def __init__(self, **node_options) -> None:
        """``node_options``: rclpy Node's keyword arguments (e.g. ``parameter_overrides``)."""
        super().__init__(NODE_CONTROLLER, **node_options)
        self.table = ParameterTable(self, PARAMS, self._apply)
        v = self.table.values
        # The executor runs the control step in this (the main) thread.
        for level, text in configure_realtime(v['thread_priority'], v['lock_memory'],
                                              v['cpu_affinity']):
            getattr(self.get_logger(), level)(text)
        self.plant = PLANTS[v['plant']]
        self.streams = self.plant.streams
        self.robot = None
        self._params = self._allow_unstable = self._loop = None
        self._description_sub = None
        if v['robot_description']:
            self._configure(v['robot_description'])   # raises ValueError on a bad description
        else:
            # Read once from the topic (transient local: the sim's latched message).
            self.get_logger().info('waiting for the robot description on '
                                   f'{self.resolve_topic_name(relative(TOPIC_ROBOT_DESCRIPTION))}')
            self._description_sub = self.create_subscription(
                String, relative(TOPIC_ROBOT_DESCRIPTION), self._on_description, DESCRIPTION_QOS)

    def _on_description(self, msg: String) -> None:
        if self.robot is not None or self.refusal is not None:
            return
        try:
            self._configure(msg.data)
        except ValueError as exc:
            self.refuse(str(exc))          # run_node ends the node: one line, exit code 2
            return
        self.destroy_subscription(self._description_sub)

    def _configure(self, text: str) -> None:
        """Everything that depends on the robot: the derived read-only parameters, the law,
        the streams. Raises ValueError (DescriptionError) naming what is wrong."""
        robot = load(text, self.plant.name)
        derived = self.plant.derived(robot)
        for spec in self.plant.derived_specs:
            self.declare_parameter(spec.name, float(derived[spec.name]), spec.descriptor())
            given = self.get_parameter(spec.name).value
            if abs(given - derived[spec.name]) > 1e-9 * max(1.0, abs(derived[spec.name])):
                raise ValueError(f'{spec.name} is derived from the robot description '
                                 f'({derived[spec.name]:.7g}), a parameter file sets {given}: '
                                 'remove it there (read-only)')
        self.robot = robot
        self.get_logger().info(f'robot {robot.summary()}')
        v = self.table.values
        n_joints = len(robot.joint_names)
        self._operating_point = 0.0     # the generalized coordinate the gain check linearizes at
        designed = self._design_gains(robot, v)
        try:
            self._apply(v)              # raises ValueError with the reason on a bad set
        except ValueError:
            self.robot = None           # not set up: nothing to summarize at shutdown
            raise
        self.controller = self.plant.make_law(self._params, robot)
        self.get_logger().info(f'law {v["law"]}')
        self.loop = BalanceLoop(self.controller, 1.0 / v['nominal_rate_hz'], n_joints)
        self.assembler = SampleAssembler(
            1 + len(self.streams.corners),
            tolerance_ns=int(v['stamp_tolerance'] * 1e9 / v['nominal_rate_hz']),
            max_jump_ns=int(v['max_stamp_jump'] * 1e9), period_fraction=v['stamp_tolerance'])
        self._name_order = None
        self._index = None
        self.samples = 0
        self.latencies = []
        # Node time when each command went out less its sample's stamp [s]: the sample's age
        # at its command (on a driver's clock - wall time for a robot - the stack's delivery
        # and this node's wait and step; in lockstep the /clock a sample's tick brings).
        self.ages = []
        self.episodes = Episodes(self.get_logger())
        # Rejected inputs by kind, commands by kind: the numbers /diagnostics reports.
        self.rejected = {'invalid_values': 0, 'joint_names': 0, 'array_lengths': 0,
                         'desired_invalid': 0, 'malformed': 0}
        self.safe_commands = 0
        self.stalls = Stalls()           # of the watchdog (_note_stall)
        self._time_bases = 0
        self._stamp_rejects = 0   # stale + jumping stamps seen at the last step
        self._safe = False
        self._clock = self.get_clock()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._sample_ros = None           # node time of the last complete sample [ns]
        self._sample_wall = None          # steady time of the last complete sample [s]
        # steady time of each stream's last message
        self._arrival = [None] * (1 + len(self.streams.corners))
        # The start gate: None once open; 0.0 until the first complete sample, then its time.
        self._gate = 0.0 if v['min_command_subscribers'] or v['min_state_subscribers'] else None
        self._gated = 0
        self.pub_cmd = self.create_publisher(Float64MultiArray, relative(TOPIC_COMMANDS),
                                             COMMAND_QOS)
        self.pub_cop = self.create_publisher(PointStamped, relative(TOPIC_COP_MEASURED),
                                             STATUS_QOS)
        self.pub_state = self.create_publisher(JointState, relative(TOPIC_CONTROLLER_STATE),
                                               STATUS_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, relative(TOPIC_DIAGNOSTICS),
                                              STATUS_QOS)
        # Their matched readers are reported on /diagnostics (contract.MATCHED_READERS).
        self._outputs = (self.pub_cmd, self.pub_cop, self.pub_state, self.pub_diag)
        self._matched = ()
        # The sensor streams arrive as CDR bytes and the outputs leave as bytes (cdr module:
        # rclpy's message conversion cost more than the whole control step).
        self._sensor_subs = [(self.create_subscription(
            JointState, relative(TOPIC_JOINT_STATES), self._on_joints, SENSOR_QOS, raw=True),
            self._read_joints)]
        for k, topic in enumerate(self.streams.corner_topics):
            self._sensor_subs.append((self.create_subscription(
                WrenchStamped, relative(topic), lambda buf, k=k: self._on_wrench(k, buf),
                SENSOR_QOS, raw=True), lambda buf, k=k: self._read_wrench(k, buf)))
        self.create_subscription(PointStamped, relative(TOPIC_COP_DESIRED), self._on_desired,
                                 STATUS_QOS)
        self._decode_joints = JointStateDecoder()
        self._encode_cmd = Float64ArrayEncoder(n_joints)
        self._encode_cop = PointStampedEncoder(WORLD_FRAME)
        self._encode_state = JointStateEncoder(self.streams.state_names +
                                               list(robot.joint_names))
        self._zero = [0.0] * n_joints
        self._diag_due = 0.0
        self._graph_due, self._others = 0.0, []
        self.create_timer(self.WATCHDOG_PERIOD, self._watchdog, clock=self._steady)
        if designed:                    # `ros2 param get kp` shows what the loop runs with
            self.table.set_designed(designed)

    def _design_gains(self, robot, v) -> dict:
        """K_p, K_d, K_f where the parameters do not set them (into ``v``): all three unset,
        designed for this robot as `cop-balance run --robot` does (a triple pole at
        -DESIGN_POLE / sqrt(L / g) on its linear model); some unset, those take the shipped
        defaults (a warning). Returns what it chose."""
        unset = [k for k in ('kp', 'kd', 'kf') if k in self.table.unset]
        if not unset:
            return {}
        if len(unset) == 3:
            pole, gains = self.plant.default_gains(robot)
            chosen = dict(zip(unset, gains))
            self.get_logger().info(
                f'gains not set by the parameters: designed for {robot.name} from its '
                f'description, a triple pole at -{pole:.4g} 1/s (-{self.plant.DESIGN_POLE} / '
                f'sqrt(L / g)): ' + ' '.join(f'{k}={x:g}' for k, x in chosen.items()))
        else:
            chosen = {k: v[k] for k in unset}
            self.get_logger().warning(
                f'{", ".join(unset)} not set while the other gains are: the defaults '
                + ' '.join(f'{k}={x:g}' for k, x in chosen.items()))
        v.update(chosen)
        return chosen

    def _apply(self, values) -> None:
        """A new parameter set (start-up or a change): the law's parameters, gains checked on
        the plant's linearized closed loop at the present operating point. Raises ValueError
        with the reason, which refuses the change. Before the robot description has come
        (read from the topic) there is nothing to check yet: the values apply at the start."""
        if self.robot is None:
            return
        params = self.plant.law_params(values, self.robot)
        old = self._params
        # What the loop's stability depends on: the law's parameters (gains, filters, the law),
        # the hardware's delays and lag.
        loop = (params, Hardware.of(values))
        if old is None or loop != self._loop or \
                values['allow_unstable_gains'] != self._allow_unstable:
            at = self._operating_point
            report = self.plant.stability(*loop, self.robot, at)
            where = f'{self.plant.coordinate}={at:.4f} rad'
            gains = self.plant.law(values).gains_text(params)
            if report.max_real >= 0.0 and not values['allow_unstable_gains']:
                raise ValueError(
                    f'{gains} make the linearized loop unstable at {where}: pole '
                    f'{format_pole(report.worst)} (set allow_unstable_gains to override)')
            self.get_logger().info(
                f'{gains}: closed-loop poles {report.text()} at {where}; {report.note}')
        self._allow_unstable = values['allow_unstable_gains']
        self._loop = loop
        self._params = params
        if old is not None:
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
        self._note_stall(wall, timeout)
        # The silence is judged on the time the node itself ran: after it stood still, what
        # the sensors sent meanwhile has yet to reach its callbacks (or even its middleware
        # threads, stopped with it), so it judges again one sensor_timeout after it resumed.
        if self._sample_wall is not None and now > 0.0 and wall >= self.stalls.judge_after:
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
        others = self._other_commanders(wall)
        if others:
            self._flag('other_commander', True, 2,
                       f'another publisher on {self.pub_cmd.topic_name}: {", ".join(others)} '
                       '(two controllers fighting, or a stray node; DDS lets anyone in the '
                       'domain publish efforts)', now)
        else:
            self.episodes.end('other_commander')
        timed = ('sensor_timeout', 'clock_stopped', 'other_commander')
        for key in [k for k in self.episodes.active if k not in timed]:
            self.episodes.update(key, False, now, v['episode_hold'])
        matched = tuple(p.get_subscription_count() for p in self._outputs)
        if self.episodes.changed or wall >= self._diag_due or matched != self._matched:
            self._matched = matched
            self._publish_diagnostics(wall)

    WATCHDOG_PERIOD = 0.02   # [s]

    def _note_stall(self, wall: float, timeout: float) -> None:
        """The watchdog ran more than half the sensor timeout (and two of its periods) after
        its last run: the node stood still (its process did not run, or a callback held it),
        long enough that its own stall and the normal gap between two samples could pass for
        the sensors' silence. Logged, counted on /diagnostics; the silence is judged again one
        sensor timeout after the node resumed."""
        gap = self.stalls.note(wall, max(0.5 * timeout, 2.0 * self.WATCHDOG_PERIOD), timeout)
        if gap is not None:
            self.get_logger().warning(
                f'the controller stood still for {gap:.3f} s (its process did not run, or a '
                'callback held it): the sensor timeout is judged from now on, not over that '
                'time')

    GRAPH_PERIOD = 1.0   # [s] the command topic's publishers are looked up this often

    def _other_commanders(self, wall: float):
        """The nodes other than this one that the ROS graph shows publishing on the command
        topic (looked up every GRAPH_PERIOD; the last answer in between)."""
        if wall >= self._graph_due:
            self._graph_due = wall + self.GRAPH_PERIOD
            me = (self.get_name(), self.get_namespace())
            # A participant whose node the graph has not named yet shows as rmw's
            # _NODE_NAME_UNKNOWN_ (its discovery is still under way).
            self._others = sorted(
                'a node the graph does not name yet' if 'UNKNOWN' in i.node_name else
                f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                for i in self.get_publishers_info_by_topic(self.pub_cmd.topic_name)
                if (i.node_name, i.node_namespace) != me)
        return self._others

    def _enter_safe_mode(self, silent: float, wall: float) -> None:
        timeout = self.table.values['sensor_timeout']
        names = ['joint_states'] + list(self.streams.corners)
        quiet = [n for n, t in zip(names, self._arrival) if t is None or wall - t > timeout]
        why = (f'streams silent: {", ".join(quiet)}' if quiet
               else 'messages arrive but no complete valid sample')
        self._safe = True
        self.loop.request_restart()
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
        st.name = STATUS_CONTROLLER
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
                  'nonfinite_commands': self.loop.nonfinite_commands,
                  'bumpless_restarts': self.loop.restarts,
                  'stalls': self.stalls.count,
                  'longest_stall_s': f'{self.stalls.longest:.3f}',
                  'rejected_stale_stamps': a.rejected_stale,
                  'rejected_stamp_jumps': a.rejected_jump,
                  'time_base_changes': a.time_base_changes,
                  'dropped_incomplete': a.dropped_incomplete,
                  'skipped_stale_samples': a.skipped_stale,
                  'unmatched_cell_messages': a.unmatched,
                  'integral': f'{self.controller.integral:.6g} '
                  f'{getattr(self.controller, "integral_unit", self.plant.integral_unit)}',
                  **{f'rejected_{k}': n for k, n in self.rejected.items()},
                  **{f'episodes_{k}': n for k, n in sorted(ep.count.items())},
                  **{MATCHED_READERS + p.topic_name: n
                     for p, n in zip(self._outputs, self._matched)}}
        st.values = [KeyValue(key=k, value=str(x)) for k, x in values.items()]
        msg = DiagnosticArray()
        msg.header.stamp = self._clock.now().to_msg()
        msg.status = [st]
        self.pub_diag.publish(msg)

    # -- inputs ----------------------------------------------------------------------------
    def _on_desired(self, msg: PointStamped) -> None:
        x = msg.point.x
        if math.isfinite(x):
            self.loop.set_desired(x)
            self._flag('desired_invalid', False)
        else:
            self.rejected['desired_invalid'] += 1
            self._flag('desired_invalid', True, 1, f'ignoring non-finite desired CoP {x}; '
                       f'keeping {self.loop.P_d}')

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
                index = tuple(names.index(j) for j in self.robot.joint_names)
            except ValueError as exc:
                self.rejected['joint_names'] += 1
                self._flag('joint_names', True, 2,
                           f'rejecting joint states: need joints {self.robot.joint_names}, got '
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
        value = ([pos[k] for k in i], [vel[k] for k in i], [eff[k] for k in i] if len(eff) else [])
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
        # behind): take them first, so the step acts on the newest complete sample. A newer
        # sample needs newer joint states, so the load cells are taken only when there were.
        if self._take_waiting(0):
            for k in range(1, len(self._sensor_subs)):
                self._take_waiting(k)
        done = self.assembler.pop_newest()
        if done is None or not self._gate_open():
            return
        try:
            self._compute(done)
        except Exception:
            if rclpy.ok():
                raise
            # SIGINT/SIGTERM shut the context down while this sample was in flight.

    def _gate_open(self) -> bool:
        """The start gate (min_command_subscribers, min_state_subscribers): no command until
        the outputs have matched their readers - a driver, a recorder - so that the recording
        holds the first command (`cop-balance run --no-sim` sets them: a driver streams from
        before the controller exists). Bounded by start_gate_timeout, then a warning."""
        if self._gate is None:
            return True
        v = self.table.values
        short = [f'{p.topic_name} ({p.get_subscription_count()} of {need} readers)'
                 for p, need in ((self.pub_cmd, v['min_command_subscribers']),
                                 (self.pub_state, v['min_state_subscribers']))
                 if p.get_subscription_count() < need]
        now = time.monotonic()
        if self._gate == 0.0:
            self._gate = now
            if short:
                self.get_logger().info(f'start gate: waiting for {", ".join(short)}')
        if short and now - self._gate < v['start_gate_timeout']:
            self._gated += 1
            return False
        waited = f'{now - self._gate:.3f} s, {self._gated} complete samples not commanded'
        if short:
            self.get_logger().warning(f'start gate: commanding after {waited}, without '
                                      f'{", ".join(short)}: the recording misses commands')
        elif self._gated:
            self.get_logger().info(f'start gate: outputs matched after {waited}')
        self._gate = None
        return True

    def _take_waiting(self, k: int) -> int:
        """Take what stream k's subscription holds into the assembler (outside the executor,
        which then finds nothing for those messages); returns how many were taken."""
        sub, reader = self._sensor_subs[k]
        for n in range(self.assembler.max_pending):
            taken = take(sub)
            if taken is None:
                return n
            got = reader(taken[0])
            if got is not None:
                self.assembler.add(k, *got)
        return self.assembler.max_pending

    # -- the control step ------------------------------------------------------------------
    def _compute(self, done) -> None:
        t0 = time.perf_counter()
        stamp, values = done
        (q, q_dot, tau_meas) = values[0]
        if self.assembler.time_base_changes != self._time_bases:
            self._time_bases = self.assembler.time_base_changes
            self.loop.request_restart()
        step = self.loop.step(stamp, q, q_dot, tau_meas, values[1:])
        r = step.result
        self.pub_cmd.publish(self._encode_cmd(step.tau))
        self.latencies.append(time.perf_counter() - t0)
        if len(self.latencies) > 200000:
            del self.latencies[:100000]
        sec, nsec = divmod(stamp, 1_000_000_000)
        if math.isfinite(r.P_cop):
            self.pub_cop.publish(self._encode_cop(sec, nsec, r.P_cop))
        x = r.coordinate if math.isfinite(r.coordinate) else 0.0
        x_dot = r.coordinate_rate if math.isfinite(r.coordinate_rate) else 0.0
        self.pub_state.publish(self._encode_state(
            sec, nsec, (x, r.integral, r.P_d, *q), (x_dot, 0.0, 0.0, *q_dot),
            (r.generalized_force, self._params.kf * r.integral, 0.0, *step.tau)))
        self.samples += 1
        self._after_step(step, stamp)

    def _after_step(self, step, stamp: int) -> None:
        """Bookkeeping off the latency path: timing, episodes."""
        now_ns = self._clock.now().nanoseconds
        if now_ns > 0:
            self.ages.append((now_ns - stamp) * 1e-9)
            if len(self.ages) > 200000:
                del self.ages[:100000]
        # With use_sim_time the node clock reads 0 until the first /clock arrives (the sim
        # sends it after the sample): the sample's stamp is then the node time it stands for.
        # (Otherwise a controller started at t = 0.6 s saw 0.6 s of "silence" and went to
        # safe mode on its first sample.)
        self._sample_ros, self._sample_wall = (now_ns if now_ns > 0 else stamp), time.monotonic()
        now = now_ns * 1e-9
        r = step.result
        if math.isfinite(r.coordinate):
            self._operating_point = r.coordinate
        if self._safe:
            self._safe = False
            self.episodes.end('sensor_timeout')
        if r.status == INVALID_INPUT:
            self.rejected['invalid_values'] += 1
        for c in step.conditions:
            self._flag(c.key, c.present, c.level, c.text, now)
        a = self.assembler
        self._flag('stamps', a.rejected_jump + a.rejected_stale > self._stamp_rejects, 1,
                   f'rejected samples with stale or jumping stamps (stale '
                   f'{a.rejected_stale}, jumps {a.rejected_jump})', now)
        self._stamp_rejects = a.rejected_jump + a.rejected_stale


def _summary(node: ControllerNode) -> None:
    if node.robot is None:
        return
    lat, ages = sorted(node.latencies), sorted(node.ages)

    def pick(values, q):
        return values[min(len(values) - 1, int(q * len(values)))] * 1e6
    if lat:
        age = (f'; sample age at its command p50 {pick(ages, 0.5):.0f} us, p99 '
               f'{pick(ages, 0.99):.0f} us' if ages else '')
        node.get_logger().info(
            f'{node.samples} samples; compute+publish latency p50 {pick(lat, 0.5):.1f} us, p99 '
            f'{pick(lat, 0.99):.1f} us; dropped incomplete {node.assembler.dropped_incomplete}, '
            f'skipped stale {node.assembler.skipped_stale}, rejected stale stamps '
            f'{node.assembler.rejected_stale}, unmatched cell messages '
            f'{node.assembler.unmatched}{age}')


def main(args=None) -> int:
    return run_node(ControllerNode, args, on_shutdown=_summary)


if __name__ == '__main__':
    sys.exit(main())
