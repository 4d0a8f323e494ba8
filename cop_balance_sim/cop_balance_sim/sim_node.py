"""ROS 2 node around a simulator backend (pybullet or MuJoCo): the simulated robot behind the
topic contract.

Publishes /clock, /joint_states and the four /foot_forces/* wrenches (one sample, one stamp) and
applies /effort_controller/commands. With each sample it publishes the truth a robot's sensors do
not give: /sim/true_cop, the CoP of the unimpaired corner forces at the sample's time, stamped
like the sample (the metrics' "true" figures). Two timing modes:

* ``lockstep`` (default): one physics step per received command, then the next sample - as fast
  as the loop allows and deterministic. The first sample goes out once the command publisher and
  ``min_subscribers`` subscribers of every sensor topic and ``min_clock_subscribers`` of /clock
  are matched (no sleeping and hoping).
* ``realtime``: a steady timer at ``rate_hz`` steps with the last command held, like hardware,
  but only for ``command_timeout``: after that without a command (controller dead) the watchdog
  applies zero effort until commands return. Until the first command arrives the joints are
  held at the initial posture (a robot on its brakes or a position-holding driver) and the
  measured effort is the holding torque, so the controller starts bumplessly from it. It starts
  streaming once the same subscribers as in lockstep are matched (``min_subscribers`` 0:
  at once, as a hardware driver does). Every step counts a deadline miss when no new command
  came since the previous step, and the latency of each applied command: from the publication
  of the newest sample at the command's arrival (the one it answers, as the controller acts on
  the newest complete sample) to the step that applies it, on the system clock. A command that
  arrives only after the next sample went out is a deadline miss, and its latency is counted
  from that next sample (so the latency figures describe the commands in time). Both are
  reported on
  /diagnostics (``cop_balance_sim: timing``) and in the closing log line.
  In lockstep a missing command stops the clock; the
  node says so every ``wait_log_period`` and offers the pending sample again every
  ``resend_period`` (for a restarted controller).

What the sample goes out on and the commands come in on is the ``hardware_interface``'s
(cop_balance_sim.hardware_io): the contract's topics above, or - realtime only - the topics of
ros2_control's topic-based hardware components, behind a genuine controller manager whose
broadcasters then publish the contract (no /clock then; the samples stamped with the system
clock, as the controller manager stamps).

Commands of the wrong length or with non-finite values are refused; efforts beyond the URDF
limits are clamped. Both are logged once per episode (and counted).

The sim is the clock source: it stamps with its own simulation time and does not use /clock.
"""

import collections
import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from cop_balance_msgs_py import (plant_streams, NODE_SIM, relative, TOPIC_CLOCK,
                                 TOPIC_DIAGNOSTICS, TOPIC_EXTERNAL_FORCE,
                                 TOPIC_ROBOT_DESCRIPTION, TOPIC_TRUE_COP, WORLD_FRAME)
from cop_balance_msgs_py.cdr import ClockEncoder, PointStampedEncoder
from cop_balance_msgs_py.params import ParameterTable
from cop_balance_msgs_py.description import cell_cop
from cop_balance_msgs_py.qos import CLOCK_QOS, DESCRIPTION_QOS, EXTERNAL_FORCE_QOS, STATUS_QOS
from cop_balance_msgs_py.realtime import configure as configure_realtime
from cop_balance_msgs_py.runtime import ns_to_stamp, run_node, Stalls
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
import rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import String

from cop_balance_sim.hardware_io import ContractIO, HARDWARE_IO
from cop_balance_sim.sim_params import PARAMS, robot_of
from cop_balance_sim.simulated_robot import SimulatedRobot


class SimNode(Node):

    def __init__(self, gui: bool = False) -> None:
        super().__init__(NODE_SIM)
        self.table = ParameterTable(self, PARAMS, self._apply)
        v = self.table.values
        if v['mode'] == 'realtime':      # the steady timer steps in this (the main) thread
            for level, text in configure_realtime(v['thread_priority'], v['lock_memory'],
                                                  v['cpu_affinity']):
                getattr(self.get_logger(), level)(text)
        self.dt = 1.0 / v['rate_hz']
        self.streams = plant_streams(v['plant'])
        self.robot = robot_of(v)
        self.get_logger().info(f'robot {self.robot.summary()}')
        self.simulated = SimulatedRobot.from_parameters(
            v, self.dt, self.robot, len(self.streams.corners), v['gui'] or gui)
        self.backend = self.simulated.backend
        self.get_logger().info(f'engine {v["engine"]}')
        self.joints = self.simulated.joint_names
        if not self.simulated.ideal:
            self.get_logger().info(
                f'sensor and actuator impairments: {self.simulated.impairments}')
        # The external force in effect (simulator truth, for markers and bags), latched; sent
        # when one is set and on each change.
        self.pub_external = self.create_publisher(WrenchStamped, relative(TOPIC_EXTERNAL_FORCE),
                                                  EXTERNAL_FORCE_QOS)
        self._external_sent = (0.0, 0.0)
        self._apply(v)
        # The description, latched and recorded with every run (as robot_state_publisher).
        self.pub_description = self.create_publisher(
            String, relative(TOPIC_ROBOT_DESCRIPTION), DESCRIPTION_QOS)
        self.pub_description.publish(String(data=self.robot.text))
        self.pub_clock = self.create_publisher(ClockMsg, relative(TOPIC_CLOCK), CLOCK_QOS)
        # The sample out and the commands in: the contract, or ros2_control's topic-based
        # hardware components (hardware_io).
        if v['hardware_interface'] != ContractIO.name and v['mode'] != 'realtime':
            raise ValueError(f'hardware_interface {v["hardware_interface"]} needs mode '
                             'realtime (the controller manager runs its own loop)')
        self.io = HARDWARE_IO[v['hardware_interface']](self, self.streams, self.joints,
                                                       self.robot, self._on_command)
        self.get_logger().info(f'hardware interface {self.io.name}')
        self.pub_true_cop = self.create_publisher(PointStamped, relative(TOPIC_TRUE_COP),
                                                  STATUS_QOS)
        self._encode_true_cop = PointStampedEncoder(WORLD_FRAME)
        self.pub_diag = self.create_publisher(DiagnosticArray, relative(TOPIC_DIAGNOSTICS),
                                              STATUS_QOS)
        self._encode_clock = ClockEncoder()
        self._commands_topic = self.io.commands_topic
        self.truth = self.simulated.truth      # the unimpaired sample (/sim/true_cop)
        self.obs = self.simulated.measured
        self.awaiting_command = False
        self.finished = False
        self.done = False       # run_node ends the node (exit_at_end)
        self.steps = 0
        self.refused = 0
        self.extra_commands = 0
        self._zero = (0.0,) * len(self.joints)
        self._last_cmd = self._zero
        # Where a lockstep step's wall time goes [s]: physics, publishing, waiting for the
        # command (controller + transport).
        self.physics_time = self.publish_time = self.wait_time = 0.0
        self._t_published = None
        self.clamped = 0
        self._clamping = False
        self._cmd_wall = None          # steady time of the last accepted command
        self._stood_since_cmd = 0.0    # of the time since, the loop stood still [s]
        self._watchdog_on = False
        self.watchdog_steps = 0
        self._waiting_logged = 0.0
        self._resent = 0.0
        self.resent = 0
        self._t_start_published = None
        # Real-time timing: system-clock publication times of the recent samples [ns], the
        # sample a new command answers, deadline misses, latencies of applied commands [s].
        self._pub_ns = collections.deque(maxlen=256)
        self._answers = None
        self.deadline_misses = 0
        self.commanded_steps = 0
        self.latencies = []
        # Ticks that came longer than command_timeout after the previous one (the process did
        # not run).
        self.stalls = Stalls()
        self.holding = True
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._steady = steady
        self.create_timer(0.1, self._wait_check, clock=steady)
        self._start_timer = self.create_timer(0.01, self._try_start, clock=steady)

    # -- parameters ------------------------------------------------------------------------
    def _apply(self, values) -> None:
        self.backend.set_external_force(values['external_force_x'], values['external_force_y'])
        F = (values['external_force_x'], values['external_force_y'])
        if F != self._external_sent:
            msg = WrenchStamped()
            msg.header.frame_id = WORLD_FRAME
            obs = getattr(self, 'obs', None)
            ns_to_stamp(int(round(obs.t * 1e9)) if obs is not None else 0, msg.header.stamp)
            msg.wrench.force.x, msg.wrench.force.z = F
            self.pub_external.publish(msg)
            self._external_sent = F
        self.backend.set_ground_slope(values['ground_slope'])
        self.max_sim_time = values['max_sim_time']

    # -- lockstep ----------------------------------------------------------------------------
    def _try_start(self) -> None:
        v = self.table.values
        need = v['min_subscribers']
        readers = all(p.get_subscription_count() >= need for p in self.io.sample_publishers) \
            and self.pub_clock.get_subscription_count() >= v['min_clock_subscribers'] \
            and self.pub_true_cop.get_subscription_count() >= v['min_truth_subscribers']
        ready = readers and (v['mode'] == 'realtime'
                             or self.count_publishers(self._commands_topic) >= 1)
        if not ready:
            return
        self._start_timer.cancel()
        if v['mode'] == 'realtime':
            self.get_logger().info(
                'realtime: sensor and clock subscribers matched, streaming at '
                f'{v["rate_hz"]:g} Hz; holding the initial posture until the first command')
            self.create_timer(self.dt, self._realtime_tick, clock=self._steady)
            self.create_timer(v['diagnostics_period'], self._publish_timing, clock=self._steady)
            self._publish(self.obs)
            return
        self.get_logger().info('lockstep: command publisher, sensor and clock subscribers '
                               'matched, starting')
        self._publish(self.obs)
        self._t_start_published = time.perf_counter()
        self.awaiting_command = True

    def _on_command(self, cmd, why: str) -> None:
        """A command the interface took (efforts in the sim's joint order), or None and why
        it is refused."""
        if cmd is None:
            self.refused += 1
            if self.refused == 1 or self.refused % 1000 == 0:
                self.get_logger().error(f'refusing command #{self.refused}: {why}')
            return
        lim = self.backend.effort_limits()
        beyond = any(abs(x) > m for x, m in zip(cmd, lim))
        if beyond:
            self.clamped += 1
            if not self._clamping:
                self.get_logger().warning(
                    f'clamping commands to the effort limits {lim} N m (first: {list(cmd)})')
        elif self._clamping:
            self.get_logger().info(f'commands within the effort limits again ({self.clamped} '
                                   'clamped so far)')
        self._clamping = beyond
        self._cmd_wall = time.monotonic()
        self._stood_since_cmd = 0.0
        self._waiting_logged = self._resent = 0.0
        if self.table.values['mode'] == 'realtime':
            self._last_cmd = cmd
            # It answers the newest sample out when it arrived (module docstring). (rclpy 7.1.6's
            # EventsExecutor cannot hand a callback the message info with the DDS source
            # timestamp: it passes the (message, info) tuple as one argument.)
            self._answers = self._pub_ns[-1] if self._pub_ns else None
            if self.holding:
                self.holding = False
                self.get_logger().info('first command: hold released, torque control')
            if self._watchdog_on:
                self._watchdog_on = False
                self.get_logger().info('commands resumed: watchdog released')
            return
        if not self.awaiting_command:
            if not self.finished:
                self.extra_commands += 1
            return
        self.awaiting_command = False
        self._advance(cmd)
        if not self.finished:
            self.awaiting_command = True

    # -- realtime -------------------------------------------------------------------------
    def _realtime_tick(self) -> None:
        if self.finished:
            return
        self._note_stall(time.monotonic())
        if self.holding:
            self._advance(None)
            return
        if self._answers is not None:
            self.latencies.append((time.time_ns() - self._answers) * 1e-9)
            if len(self.latencies) > 200000:
                del self.latencies[:100000]
            self._answers = None
        elif not self._watchdog_on:
            self.deadline_misses += 1
        self.commanded_steps += 1
        cmd = self._last_cmd
        now = time.monotonic()
        if self._cmd_wall is not None and now >= self.stalls.judge_after and \
                now - self._cmd_wall > self.table.values['command_timeout']:
            if not self._watchdog_on:
                self._watchdog_on = True
                self.get_logger().error(
                    f'watchdog: no command for {now - self._cmd_wall:.3f} s, the loop ran '
                    f'{now - self._cmd_wall - self._stood_since_cmd:.3f} s of it '
                    f'(command_timeout {self.table.values["command_timeout"]} s): applying '
                    'zero effort')
            cmd = self._zero
            self.watchdog_steps += 1
        self._advance(cmd)

    def _note_stall(self, now: float) -> None:
        """A tick later than command_timeout after the last one: the whole process stood still
        (the OS, or a publish blocked in the middleware - rclpy holds the GIL there,
        docs/faults.md), so neither the loop nor the watchdog ran. Logged, counted in the
        timing status. The controller had no sample to answer meanwhile, so the command
        timeout is judged from the resume, not over the stall."""
        timeout = self.table.values['command_timeout']
        gap = self.stalls.note(now, timeout, timeout)
        if gap is not None:
            if self._cmd_wall is not None:     # the part of it since the last command
                self._stood_since_cmd += min(gap, now - self._cmd_wall)
            self.get_logger().warning(
                f'realtime: the loop stood still for {gap:.3f} s (the process did not run); '
                'the last effort stayed applied, and the command timeout is judged from now '
                'on')

    def _wait_check(self) -> None:
        """Lockstep: say so when the loop stands still waiting for the controller, and offer
        the pending sample again every ``resend_period`` - a controller started after it was
        sent (a restart) never got it. A controller that did get it rejects the repeat by its
        stamp, so no sample is computed twice."""
        if not self.awaiting_command or self.finished:
            return
        v = self.table.values
        since = self._t_published if self._t_published is not None else self._t_start_published
        waited = time.perf_counter() - since
        if waited >= self._waiting_logged + v['wait_log_period']:
            self._waiting_logged = waited
            self.get_logger().warning(
                f'lockstep: waiting {waited:.1f} s for a command at t = {self.obs.t:.3f} s '
                f'(is the controller running?); sim time stands still')
        if waited >= self._resent + v['resend_period'] and \
                self.count_publishers(self._commands_topic) >= 1:
            self._resent = waited
            self.resent += 1
            self._publish(self.obs)

    # -- common -----------------------------------------------------------------------------
    def _advance(self, cmd) -> None:
        """One physics step with the efforts ``cmd`` (None: the posture held), then the
        sample."""
        t0 = time.perf_counter()
        if self._t_published is not None:
            self.wait_time += t0 - self._t_published
        self.truth, self.obs = self.simulated.step(cmd)
        t1 = time.perf_counter()
        self.physics_time += t1 - t0
        self.steps += 1
        try:
            self._publish(self.obs)
        except Exception:
            if rclpy.ok():
                raise
            return  # shut down while publishing
        self._t_published = time.perf_counter()
        self.publish_time += self._t_published - t1
        if self.max_sim_time > 0.0 and self.obs.t >= self.max_sim_time - 0.5 * self.dt:
            self.finished = True
            self.done = self.table.values['exit_at_end']
            self.get_logger().info(f'reached max_sim_time {self.max_sim_time} s after '
                                   f'{self.steps} steps; ' + ('exiting' if self.done
                                                              else 'holding'))

    def timing(self) -> dict:
        """Real-time figures: deadline misses, miss rate and command latency p50/p99/max [ms]."""
        lat = sorted(self.latencies)

        def pick(q):
            return lat[min(len(lat) - 1, int(q * len(lat)))] * 1e3 if lat else math.nan
        n = max(self.commanded_steps, 1)
        return {'steps': self.steps, 'commanded_steps': self.commanded_steps,
                'deadline_misses': self.deadline_misses,
                'miss_rate': self.deadline_misses / n, 'latency_p50_ms': pick(0.5),
                'latency_p99_ms': pick(0.99), 'latency_max_ms': lat[-1] * 1e3 if lat else math.nan,
                'watchdog_steps': self.watchdog_steps, 'stalls': self.stalls.count,
                'longest_stall_s': self.stalls.longest, 'holding': self.holding}

    def _publish_timing(self) -> None:
        st = DiagnosticStatus()
        st.name = f'{NODE_SIM}: timing'
        st.hardware_id = 'cop_balance'
        t = self.timing()
        st.level = bytes([1 if self._watchdog_on else 0])
        st.message = ('holding the initial posture until the first command' if self.holding
                      else 'watchdog: zero effort' if self._watchdog_on else 'running')
        st.values = [KeyValue(key=k, value=f'{x:.6g}' if isinstance(x, float) else str(x))
                     for k, x in t.items()]
        msg = DiagnosticArray()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(round(self.obs.t * 1e9)),
                                                                1_000_000_000)
        msg.status = [st]
        self.pub_diag.publish(msg)

    def _publish(self, obs) -> None:
        ns = self.io.stamp_ns(int(round(obs.t * 1e9)))
        sec, nsec = divmod(ns, 1_000_000_000)
        self.io.publish(sec, nsec, obs)
        self.pub_true_cop.publish(self._encode_true_cop(
            sec, nsec, cell_cop(self.truth.F, self.robot.cell_world_x)))
        # /clock goes last: the controller needs only the five sensor messages, so delivering
        # the clock (to every use_sim_time node) overlaps with its computation.
        if self.io.publishes_clock:
            self.pub_clock.publish(self._encode_clock(sec, nsec))
        self._pub_ns.append(time.time_ns())


def _close(node: SimNode) -> None:
    n = max(node.steps, 1)
    node.get_logger().info(
        f'{node.steps} steps, {node.refused} commands refused, {node.clamped} clamped, '
        f'{node.extra_commands} extra commands ignored, {node.watchdog_steps} watchdog steps, '
        f'{node.resent} samples resent; '
        f'per step: physics {node.physics_time / n * 1e6:.0f} us, publish '
        f'{node.publish_time / n * 1e6:.0f} us, wait for command '
        f'{node.wait_time / n * 1e6:.0f} us')
    if node.table.values['mode'] == 'realtime':
        t = node.timing()
        node.get_logger().info(
            f'realtime: {t["deadline_misses"]} deadline misses in {t["commanded_steps"]} '
            f'commanded steps ({t["miss_rate"] * 100:.3f} %), command latency p50 '
            f'{t["latency_p50_ms"]:.3f} ms, p99 {t["latency_p99_ms"]:.3f} ms, max '
            f'{t["latency_max_ms"]:.3f} ms; {t["stalls"]} stalls longer than command_timeout '
            f'(longest {t["longest_stall_s"]:.3f} s)')
    node.simulated.close()


def main(args=None) -> int:
    argv = list(sys.argv if args is None else args)
    gui = '--gui' in argv
    argv = [a for a in argv if a != '--gui']
    return run_node(lambda: SimNode(gui=gui), argv, on_shutdown=_close)


if __name__ == '__main__':
    sys.exit(main())
