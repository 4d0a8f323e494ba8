"""Node tests: the real nodes in-process with rclpy, talking over DDS to a test node."""

import math
import time

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, WrenchStamped
from rcl_interfaces.srv import SetParameters, GetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from cop_balance_controller.controller_node import ControllerNode
from cop_balance_controller.cop_feedback import CopBalanceController
from cop_balance_tools.bags.bag import read_messages
from cop_balance_tools.nodes.recorder_node import RecorderNode
from cop_balance_controller.trajectory_node import TrajectoryNode
from cop_balance_msgs_py import (CORNER_NAMES, JOINT_NAMES, JOINT_OFFSET, JOINT_SIGN,
                                 NODE_CONTROLLER, TOPIC_CLOCK, TOPIC_COMMANDS,
                                 TOPIC_CONTROLLER_STATE, TOPIC_COP_DESIRED, TOPIC_COP_MEASURED,
                                 TOPIC_FOOT_FORCES, TOPIC_JOINT_STATES)
from cop_balance_msgs_py.qos import CLOCK_QOS, COMMAND_QOS, SENSOR_QOS, STATUS_QOS
from cop_balance_msgs_py.runtime import Stalls
from cop_balance_sim.sim_node import SimNode
from ros_tools import spin_until
from robots import controller_params, MODEL, publish_description, WEIGHT

Q0 = [(t - o) / s for t, s, o in zip(MODEL.initial_theta(), JOINT_SIGN, JOINT_OFFSET)]


class Harness(Node):
    """Plays the robot towards the controller: publishes samples, collects its outputs."""

    def __init__(self):
        super().__init__('test_harness')
        self.pub_js = self.create_publisher(JointState, TOPIC_JOINT_STATES, SENSOR_QOS)
        self.pub_description = publish_description(self)   # as robot_state_publisher
        self.pub_w = [self.create_publisher(WrenchStamped, TOPIC_FOOT_FORCES[c], SENSOR_QOS)
                      for c in CORNER_NAMES]
        self.pub_des = self.create_publisher(PointStamped, TOPIC_COP_DESIRED, STATUS_QOS)
        self.commands, self.cops, self.states = [], [], []
        self.create_subscription(Float64MultiArray, TOPIC_COMMANDS,
                                 lambda m: self.commands.append(list(m.data)), COMMAND_QOS)
        self.create_subscription(PointStamped, TOPIC_COP_MEASURED, self.cops.append, STATUS_QOS)
        self.create_subscription(JointState, TOPIC_CONTROLLER_STATE, self.states.append,
                                 STATUS_QOS)

    def matched(self):
        pubs = [self.pub_js, *self.pub_w, self.pub_des]
        return (all(p.get_subscription_count() >= 1 for p in pubs)
                and self.count_publishers(TOPIC_COMMANDS) >= 1)

    def sample(self, ns, q=Q0, F=(10.0, 10.0, 10.0, 10.0), names=JOINT_NAMES, drop=None,
               q_dot=None, effort=()):
        js = JointState()
        js.header.stamp.sec, js.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        js.name = list(names)
        js.position = [q[JOINT_NAMES.index(n)] if n in JOINT_NAMES else 0.0 for n in names]
        js.velocity = [0.0] * len(names) if q_dot is None else list(q_dot)
        js.effort = list(effort)
        self.pub_js.publish(js)
        for k, (pub, f) in enumerate(zip(self.pub_w, F)):
            if k == drop:
                continue
            w = WrenchStamped()
            w.header.stamp = js.header.stamp
            w.wrench.force.z = float(f)
            pub.publish(w)


def shipped_gains():
    """The gains config/cop_balance.yaml sets (the core's defaults, the paper's): without them
    the node designs its own from the description (81.895 / 14.595 / 787.58 here)."""
    p = controller_params()
    return [Parameter('kp', value=p.kp), Parameter('kd', value=p.kd),
            Parameter('kf', value=p.kf)]


@pytest.fixture
def controller(ros):
    node = ControllerNode(parameter_overrides=shipped_gains())
    harness = Harness()
    ros.add_node(node)
    ros.add_node(harness)
    assert spin_until(ros, harness.matched), 'discovery did not match within 10 s'
    yield node, harness
    node.destroy_node()
    harness.destroy_node()


def expected_command(P_d, F=(10.0,) * 4):
    core = CopBalanceController(controller_params())
    return list(core.step(0.001, Q0, [0.0] * 4, F, P_d).tau)


def test_controller_computes_once_per_complete_sample(controller, ros):
    node, h = controller
    d = PointStamped()
    d.point.x = 0.01
    h.pub_des.publish(d)
    assert spin_until(ros, lambda: node.loop.P_d == 0.01)
    h.sample(1_000_000, drop=2)  # one corner missing: no command
    h.sample(2_000_000)
    assert spin_until(ros, lambda: len(h.commands) >= 1)
    # One command, the complete sample's (below): the incomplete one produced none.
    assert len(h.commands) == 1 and node.assembler.dropped_incomplete == 1
    # First sample: dt = 1 / nominal_rate_hz = 1 ms, integral 0.01 * 0.001 (see test_cop_feedback).
    np.testing.assert_allclose(h.commands[0], expected_command(0.01), rtol=1e-12)
    assert spin_until(ros, lambda: len(h.cops) == 1 and len(h.states) == 1)
    assert h.cops[0].point.x == pytest.approx(0.0, abs=1e-15)
    assert h.cops[0].header.stamp.nanosec == 2_000_000
    # The model's names, then the commanded joints (contract order) with the effort sent.
    assert list(h.states[0].name) == ['phi', 'cop_integral', 'cop_desired', *JOINT_NAMES]
    assert h.states[0].position[2] == pytest.approx(0.01)
    assert h.states[0].position[1] == pytest.approx(1e-5)
    assert list(h.states[0].effort[3:]) == list(h.commands[0])


def test_joints_matched_by_name_and_bad_names_rejected(controller, ros):
    node, h = controller
    shuffled = ('left_ankle', 'right_hip', 'right_ankle', 'left_hip')
    h.sample(1_000_000, names=shuffled)
    assert spin_until(ros, lambda: len(h.commands) == 1)
    # No desired CoP yet: the controller holds the present CoP (zero error, no integration),
    # so the command is the K_p / K_d terms only: zero at rest in the symmetric posture.
    np.testing.assert_allclose(h.commands[0], [0.0] * 4, atol=1e-12)
    missing = ('right_ankle', 'right_hip', 'left_hip', 'left_knee')
    h.sample(2_000_000, q=Q0, names=missing)
    # The sample is never computed; after sensor_timeout (0.1 s) without a complete sample the
    # node enters safe mode and sends one zero command.
    assert spin_until(ros, lambda: len(h.commands) >= 2)
    assert node.samples == 1 and node.rejected['joint_names'] == 1
    assert h.commands[1:] == [[0.0] * 4] and node.safe_commands == 1


def test_a_late_watchdog_is_the_nodes_own_stall_and_defers_the_silence_judgement(controller):
    # The watchdog runs every WATCHDOG_PERIOD (20 ms); a run later than half the sensor
    # timeout means the node itself stood still (the SIGSTOP fault-matrix row shows why it
    # must not then judge the sensors silent). Its threshold never falls to the watchdog's own
    # period, or a small sensor_timeout would defer the judgement for ever.
    node, _ = controller
    period = node.WATCHDOG_PERIOD
    for timeout, late in ((0.1, 0.05), (0.005, 2 * period)):
        wall = 100.0
        node.stalls = Stalls()
        node._note_stall(wall, timeout)
        for _ in range(5):               # on time, and a little late: no stall
            wall += period * 1.5
            node._note_stall(wall, timeout)
        assert node.stalls.count == 0 and node.stalls.judge_after == 0.0
        wall += late * 1.01
        node._note_stall(wall, timeout)
        assert node.stalls.count == 1
        assert node.stalls.judge_after == pytest.approx(wall + timeout)
        assert node.stalls.longest == pytest.approx(late * 1.01)


def test_non_finite_sample_gives_zero_effort(controller, ros):
    node, h = controller
    h.sample(1_000_000, F=(10.0, math.nan, 10.0, 10.0))
    assert spin_until(ros, lambda: len(h.commands) == 1)
    assert h.commands[0] == [0.0, 0.0, 0.0, 0.0]


def _set(ros, client, params):
    req = SetParameters.Request(parameters=[p.to_parameter_msg() for p in params])
    future = client.call_async(req)
    assert spin_until(ros, future.done)
    return future.result().results


def test_parameters_validated_over_services(controller, ros):
    node, h = controller
    client = h.create_client(SetParameters, f'/{NODE_CONTROLLER}/set_parameters')
    getter = h.create_client(GetParameters, f'/{NODE_CONTROLLER}/get_parameters')
    assert spin_until(ros, lambda: client.service_is_ready() and getter.service_is_ready())
    ok = _set(ros, client, [Parameter('kf', value=300.0)])
    assert ok[0].successful
    assert node.controller.params.kf == 300.0
    refused = _set(ros, client, [Parameter('kf', value=-1.0)])
    assert not refused[0].successful
    nan = _set(ros, client, [Parameter('kd', value=float('nan'))])
    assert not nan[0].successful and 'kd' in nan[0].reason
    mode = _set(ros, client, [Parameter('ankle_mode', value='both')])
    assert not mode[0].successful and 'ankle_mode' in mode[0].reason
    read_only = _set(ros, client, [Parameter('x_f', value=0.2)])
    assert not read_only[0].successful
    # set_parameters applies one at a time; set_parameters_atomically refuses a batch whole.
    from rcl_interfaces.srv import SetParametersAtomically
    atomic = h.create_client(SetParametersAtomically,
                             f'/{NODE_CONTROLLER}/set_parameters_atomically')
    assert spin_until(ros, atomic.service_is_ready)
    kp_before = node.controller.params.kp
    req = SetParametersAtomically.Request(parameters=[
        Parameter('kp', value=10.0).to_parameter_msg(),
        Parameter('kd', value=-5.0).to_parameter_msg()])
    fut = atomic.call_async(req)
    assert spin_until(ros, fut.done)
    assert not fut.result().result.successful
    assert node.controller.params.kp == kp_before


@pytest.fixture
def sim(ros):
    node = SimNode()
    ros.add_node(node)
    yield node
    node.backend.close()
    node.destroy_node()


def test_sim_lockstep_and_command_refusal(sim, ros):
    h = Node('test_driver')
    ros.add_node(h)
    samples, wrenches = [], {c: [] for c in CORNER_NAMES}
    h.create_subscription(JointState, TOPIC_JOINT_STATES, samples.append, SENSOR_QOS)
    for c in CORNER_NAMES:
        h.create_subscription(WrenchStamped, TOPIC_FOOT_FORCES[c],
                              lambda m, c=c: wrenches[c].append(m), SENSOR_QOS)
    pub = h.create_publisher(Float64MultiArray, TOPIC_COMMANDS, COMMAND_QOS)
    # The first sample goes out once our command publisher and subscribers are matched.
    assert spin_until(ros, lambda: len(samples) == 1
                      and all(len(w) == 1 for w in wrenches.values()))
    assert list(samples[0].name) == list(JOINT_NAMES)
    assert samples[0].header.stamp.sec == 0 and samples[0].header.stamp.nanosec == 0
    assert sum(w[0].wrench.force.z for w in wrenches.values()) == pytest.approx(WEIGHT, rel=0.01)
    assert {w[0].header.frame_id for w in wrenches.values()} == \
        {c + '_load_cell' for c in CORNER_NAMES}
    pub.publish(Float64MultiArray(data=[0.0, 0.0, 0.0]))           # wrong length
    pub.publish(Float64MultiArray(data=[0.0, math.nan, 0.0, 0.0]))  # non-finite
    assert spin_until(ros, lambda: sim.refused == 2)
    assert len(samples) == 1
    pub.publish(Float64MultiArray(data=[0.0, 0.0, 0.0, 0.0]))
    assert spin_until(ros, lambda: len(samples) == 2)
    # One physics step of 1 ms per command; all five streams carry the same stamp.
    assert samples[1].header.stamp.nanosec == 1_000_000
    assert spin_until(ros, lambda: all(len(w) == 2 for w in wrenches.values()))
    assert {w[1].header.stamp.nanosec for w in wrenches.values()} == {1_000_000}
    h.destroy_node()


def test_sim_external_force_parameter_live(sim, ros):
    sim.set_parameters([Parameter('external_force_x', value=2.4525)])
    assert sim.backend.external_force == (2.4525, 0.0)
    result = sim.set_parameters([Parameter('ground_slope', value=1.0)])[0]
    assert not result.successful  # outside +/-0.3 rad
    assert sim.backend.ground_slope == 0.0


def test_a_parameter_the_node_does_not_declare_is_said_once(ros, monkeypatch):
    # rclpy keeps an override the node never declares and says nothing (rcl hands a node its
    # whole section); the table names it in one WARN at start-up and the node runs on.
    from rclpy.impl.rcutils_logger import RcutilsLogger
    said = []
    monkeypatch.setattr(RcutilsLogger, 'warning',
                        lambda self, msg, **kw: said.append(msg) or True)
    node = TrajectoryNode(parameter_overrides=[Parameter('use_sim_time', value=True),
                                               Parameter('schedule_time', value=[0.0, 1.0])])
    try:
        assert node.table.ignored == ['schedule_time']
        assert [m for m in said if 'schedule_time' in m] == [
            'parameters given to cop_balance_trajectory that it does not declare, ignored: '
            'schedule_time (its parameters: ros2 param list)']
    finally:
        node.destroy_node()
    quiet = TrajectoryNode(parameter_overrides=[Parameter('use_sim_time', value=True)])
    assert quiet.table.ignored == []
    quiet.destroy_node()


def test_trajectory_follows_clock(ros):
    node = TrajectoryNode(parameter_overrides=[Parameter('use_sim_time', value=True)])
    h = Node('test_clock')
    ros.add_node(node)
    ros.add_node(h)
    got = []
    h.create_subscription(PointStamped, TOPIC_COP_DESIRED, got.append, STATUS_QOS)
    clock = h.create_publisher(Clock, TOPIC_CLOCK, CLOCK_QOS)
    assert spin_until(ros, lambda: clock.get_subscription_count() >= 1
                      and h.count_publishers(TOPIC_COP_DESIRED) >= 1)
    # The schedule's t = 0 is the first tick the node gets (here 1 ms: t = 0 is no forward
    # jump of the clock), so it runs at 0, 0.399, 0.501 and 3.599 s.
    for t_ms in (1, 400, 502, 3600):
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(t_ms * 1_000_000, 1_000_000_000)
        clock.publish(c)
        assert spin_until(ros, lambda n=len(got): len(got) > n)
    # The paper's default schedule: 0 until 0.5 s, +0.04 m until 3.5 s, then -0.04 m.
    assert [m.point.x for m in got] == [0.0, 0.0, 0.04, -0.04]
    node.destroy_node()
    h.destroy_node()


def _sim_time_recorder(ros, bag, clock_qos):
    """A recorder with use_sim_time, and a test node publishing /clock (``clock_qos``) and
    /cop/desired to it; returns (recorder, test node, clock publisher, desired publisher)."""
    rec = RecorderNode(parameter_overrides=[Parameter('use_sim_time', value=True),
                                            Parameter('bag_path', value=str(bag))])
    h = Node('test_clock_source')
    ros.add_node(rec)
    ros.add_node(h)
    return (rec, h, h.create_publisher(Clock, TOPIC_CLOCK, clock_qos),
            h.create_publisher(PointStamped, TOPIC_COP_DESIRED, STATUS_QOS))


def test_recorder_log_times_are_the_recorded_clock(ros, tmp_path):
    """With use_sim_time the recorder stamps each message with the newest /clock it has
    received, read from the /clock stream it records: one /clock subscription in its process
    (rclpy's time source would add a second), and the node clock follows the same value."""
    bag = tmp_path / 'bag'
    rec, h, clock, des = _sim_time_recorder(ros, bag, CLOCK_QOS)
    assert spin_until(ros, lambda: clock.get_subscription_count() >= 1
                      and des.get_subscription_count() >= 1)
    assert rec.count_subscribers(TOPIC_CLOCK) == 1   # the graph's only reader: the recording
    # (clock [ms], then one /cop/desired with point.x = index) - log times must be 0 ms
    # (nothing received yet), then 2000, 2000 (no new clock between), 2500.
    events = [None, 2000, None, None, 2500, None]
    expected, k = [], 0
    for t_ms in events:
        if t_ms is None:
            m = PointStamped()
            m.point.x = float(k)
            des.publish(m)
            k += 1
            assert spin_until(ros, lambda n=k: rec.received[TOPIC_COP_DESIRED] >= n)
            expected.append(rec._clock_ns)
        else:
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(t_ms * 1_000_000, 1_000_000_000)
            clock.publish(c)
            assert spin_until(ros, lambda t=t_ms: rec._clock_ns == t * 1_000_000)
            assert rec.get_clock().now().nanoseconds == t_ms * 1_000_000
    assert expected == [0, 2_000_000_000, 2_000_000_000, 2_500_000_000]
    result = rec.set_parameters([Parameter('use_sim_time', value=False)])[0]
    assert not result.successful and 'fixed while recording' in result.reason
    assert rec.set_parameters([Parameter('use_sim_time', value=True)])[0].successful
    assert rec.close() == 0
    recorded = [(topic, t) for topic, _, t, _ in
                read_messages(bag, [TOPIC_COP_DESIRED, TOPIC_CLOCK])]
    assert [t for topic, t in recorded if topic == TOPIC_COP_DESIRED] == expected
    assert [t for topic, t in recorded if topic == TOPIC_CLOCK] == [2_000_000_000,
                                                                    2_500_000_000]
    rec.destroy_node()
    h.destroy_node()


def test_recorder_log_times_follow_a_best_effort_clock(ros, tmp_path):
    """A /clock offered best effort (rosbag2's player, other simulators) does not match the
    contract's reliable recording: the recorder says so and its log times follow it anyway.
    The incompatible-QoS event comes through the recorder's polled events
    (runtime.PolledEvents): none of its readers' QoS events is left to the executor, whose way
    of taking them deadlocks rmw_fastrtps 8.4.3 (tests/e2e/test_faults_recording.py)."""
    from rclpy.event_handler import EventHandler, QoSSubscriptionEventType
    bag = tmp_path / 'bag'
    rec, h, clock, des = _sim_time_recorder(
        ros, bag, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    subs = [sub for sub in rec._subs.values() if sub is not None]
    assert len(rec._events._handlers) == 2 * len(subs)     # message lost, incompatible QoS
    assert spin_until(ros, lambda: rec._clock_backup is not None
                      and clock.get_subscription_count() >= 1
                      and des.get_subscription_count() >= 1)
    # Also the best-effort /clock reader (a best-effort reader has no incompatible writer).
    assert not [w for w in rec.waitables if isinstance(w, EventHandler)
                and isinstance(w.event_type, QoSSubscriptionEventType)]
    c = Clock()
    c.clock.sec = 7
    # Best effort: publish until one arrives.
    assert spin_until(ros, lambda: clock.publish(c) or rec._clock_ns == 7_000_000_000)
    des.publish(PointStamped())
    assert spin_until(ros, lambda: rec.received[TOPIC_COP_DESIRED] >= 1)
    assert rec.close() == 0
    recorded = [(topic, t) for topic, _, t, _ in read_messages(bag)]
    # /clock itself is not recorded (incompatible), /cop/desired at the 7 s it offered.
    assert (TOPIC_COP_DESIRED, 7_000_000_000) in recorded
    assert all(topic != TOPIC_CLOCK for topic, _ in recorded)
    rec.destroy_node()
    h.destroy_node()


def test_live_kf_change_in_running_sim_shortens_rise_time(ros):
    # The real sim, controller and trajectory nodes in lockstep; K_f is raised 1.5x through the
    # parameter service while the robot stands at +0.04 m. The linear model (eqs. 42-43 with
    # law 26) predicts the 90 % rise time of each step; both must match within 30 %.
    from cop_balance_controller.model import closed_loop_matrix, linearize
    from rcl_interfaces.srv import SetParameters as SetParams
    sim = SimNode()
    ctrl = ControllerNode(parameter_overrides=shipped_gains())
    traj = TrajectoryNode(parameter_overrides=[
        Parameter('use_sim_time', value=True),
        Parameter('schedule_times', value=[0.0, 0.5, 3.5]),
        Parameter('schedule_positions', value=[0.0, 0.04, 0.0])])
    probe = Node('test_probe')
    cops = []
    probe.create_subscription(PointStamped, TOPIC_COP_MEASURED,
                              lambda m: cops.append((m.header.stamp.sec
                                                     + m.header.stamp.nanosec * 1e-9,
                                                     m.point.x)), STATUS_QOS)
    setter = probe.create_client(SetParams, f'/{NODE_CONTROLLER}/set_parameters')
    for n in (sim, ctrl, traj, probe):
        ros.add_node(n)
    try:
        assert spin_until(ros, lambda: sim.obs.t >= 3.0, timeout=120)
        fut = setter.call_async(SetParams.Request(
            parameters=[Parameter('kf', value=1.5 * 787.5).to_parameter_msg()]))
        assert spin_until(ros, fut.done, timeout=30) and fut.result().results[0].successful
        changed_at = sim.obs.t
        assert changed_at < 3.5
        assert spin_until(ros, lambda: sim.obs.t >= 5.0, timeout=120)
    finally:
        for n in (sim, ctrl, traj, probe):
            ros.remove_node(n)
        sim.backend.close()
        for n in (sim, ctrl, traj, probe):
            n.destroy_node()
    t = np.array([c[0] for c in cops])
    P = np.array([c[1] for c in cops])

    def rise(t0, P0, P1):
        hit = (t >= t0) & ((P - P0) / (P1 - P0) >= 0.9)
        return float(t[hit][0] - t0)
    lin = linearize(MODEL, 0.0)

    def predicted(kf):
        A = closed_loop_matrix(lin, 81.89, 14.59, kf)
        x, s = np.zeros(3), 0.0
        while lin['a'] * x[0] + lin['c'] * (A[1] @ x) < 0.9:
            x = x + 1e-4 * (A @ x + np.array([0.0, 0.0, 1.0]))
            s += 1e-4
        return s
    # The desired CoP reaches the controller one sample after its stamp (it is published on the
    # clock tick that follows the sample): the step starts at t0 + 1 ms.
    r1, r2 = rise(0.501, 0.0, 0.04), rise(3.501, 0.04, 0.0)
    print(f'rise times: measured {r1:.4f} s, {r2:.4f} s; '
          f'model {predicted(787.5):.4f} s, {predicted(1.5 * 787.5):.4f} s')
    assert r2 < r1
    assert r1 == pytest.approx(predicted(787.5), rel=0.3)
    assert r2 == pytest.approx(predicted(1.5 * 787.5), rel=0.3)


def test_matched_endpoints_on_diagnostics_and_the_start_waits_for_them(controller, ros, tmp_path,
                                                                       capsys):
    """The graph shows endpoints, not matches: a sample sent before writer and reader have
    matched does not reach the bag (a run's first controller samples were missing that way).
    The controller reports its publishers' matched readers and the recorder its readers'
    matched publishers on /diagnostics; `run` starts the sim once they reach what the graph
    shows. Expected counts: the rmw's own matched counts of the same endpoints."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from cop_balance_msgs_py import (MATCHED_READERS, MATCHED_WRITERS, STATUS_CONTROLLER,
                                     STATUS_RECORDER, TOPIC_DIAGNOSTICS)
    from cop_balance_tools.runs.launcher import wait_recorder_matched
    node, harness = controller

    def spin():
        ros.spin_once(timeout_sec=0.01)
    # Counts alone are not enough: a recorder whose reader of the controller's state the graph
    # does not show yet (its announcement is late) is not matched by the controller either,
    # and the counts agree ('2 of 2'). Its status (published here for it) lists the topic; the
    # wait holds until the graph shows the recorder's reader, here until its timeout.
    early = Node('test_recorder_status')
    ros.add_node(early)
    status = DiagnosticArray(status=[DiagnosticStatus(name=STATUS_RECORDER, values=[
        KeyValue(key=MATCHED_WRITERS + TOPIC_CONTROLLER_STATE, value='1')])])
    pub = early.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, STATUS_QOS)
    early.create_timer(0.05, lambda: pub.publish(status))
    wait_recorder_matched(harness, lambda t: t, [], spin, timeout=2.0)
    err = capsys.readouterr().err
    assert f"{TOPIC_CONTROLLER_STATE}: the recorder's reader not in the graph yet" in err, err
    early.destroy_node()
    rec = RecorderNode(parameter_overrides=[Parameter('bag_path', value=str(tmp_path / 'bag'))])
    ros.add_node(rec)
    last = {}
    harness.create_subscription(
        DiagnosticArray, TOPIC_DIAGNOSTICS,
        lambda m: last.update({st.name: {kv.key: kv.value for kv in st.values}
                               for st in m.status}), STATUS_QOS)
    # Both matched in full: the wait ends, no warning.
    wait_recorder_matched(harness, lambda t: t, [], spin, timeout=15.0)
    assert 'warning' not in capsys.readouterr().err
    spin_until(ros, lambda: STATUS_RECORDER in last and STATUS_CONTROLLER in last)
    cmd = MATCHED_READERS + TOPIC_COMMANDS
    assert spin_until(ros, lambda: last[STATUS_CONTROLLER].get(cmd) ==
                      str(node.pub_cmd.get_subscription_count()))
    assert int(last[STATUS_CONTROLLER][cmd]) >= 2     # the harness and the recorder
    desired = MATCHED_WRITERS + TOPIC_COP_DESIRED
    assert spin_until(ros, lambda: last[STATUS_RECORDER].get(desired) == '1')
    # A change is reported at once (within a few MATCH_PERIODs, not the 1 s period): a second
    # /cop/desired writer.
    extra = harness.create_publisher(PointStamped, TOPIC_COP_DESIRED, STATUS_QOS)
    assert spin_until(ros, lambda: rec._subs[TOPIC_COP_DESIRED].get_publisher_count() == 2)
    t0 = time.monotonic()
    assert spin_until(ros, lambda: last[STATUS_RECORDER].get(desired) == '2')
    assert time.monotonic() - t0 < 0.5
    harness.destroy_publisher(extra)
    # A writer the recording cannot match (best-effort /clock against the reliable recording):
    # the wait gives up after its timeout with a warning naming it.
    h = Node('test_best_effort_clock')
    ros.add_node(h)
    h.create_publisher(Clock, TOPIC_CLOCK, QoSProfile(depth=1,
                                                      reliability=ReliabilityPolicy.BEST_EFFORT))
    assert spin_until(ros, lambda: harness.count_publishers(TOPIC_CLOCK) == 1)
    wait_recorder_matched(harness, lambda t: t, [], spin, timeout=1.0)
    err = capsys.readouterr().err
    assert f'{STATUS_RECORDER}: {TOPIC_CLOCK} (0 of 1)' in err, err
    assert rec.close() == 0
    rec.destroy_node()
    h.destroy_node()


def test_another_publisher_on_the_command_topic_is_an_error_naming_it(controller, ros):
    """DDS lets anyone in the domain publish efforts (no DDS-Security in the PyPI Fast DDS): a
    second node publishing on the command topic - two controllers fighting, or a stray one - is
    an ERROR on /diagnostics naming that node, and ends when it is gone."""
    node, _ = controller
    stray = Node('stray_commander', namespace='/lab')
    pub = stray.create_publisher(Float64MultiArray, TOPIC_COMMANDS, COMMAND_QOS)
    ros.add_node(stray)
    try:
        assert spin_until(ros, lambda: 'other_commander' in node.episodes.active, timeout=10.0)
        level, text = node.episodes.active['other_commander']
        assert level == 2 and '/lab/stray_commander' in text
        assert '/cop_balance_controller' not in text.split(':', 1)[1]   # not itself
    finally:
        ros.remove_node(stray)
        stray.destroy_publisher(pub)
        stray.destroy_node()
    assert spin_until(ros, lambda: 'other_commander' not in node.episodes.active,
                      timeout=10.0)


class ScriptedRobot:
    """A SimulatedRobot (simulated_robot) that plays a fixed observation sequence, whatever it
    is commanded (an open loop, so the node and the headless run see the same samples), and
    keeps the commands."""

    class Backend:
        def set_external_force(self, F_x, F_y):
            pass

        def set_ground_slope(self, slope):
            pass

    def __init__(self, observations):
        self.backend = self.Backend()
        self.observations = list(observations)
        self.truth = self.measured = self.observations[0]
        self.commands = []

    def step(self, command):
        self.commands.append(tuple(command))
        self.truth = self.measured = self.observations[len(self.commands)]
        return self.truth, self.measured

    def close(self):
        pass


def loop_script(n=300):
    """Samples of a standing robot at 1 kHz (joints swaying 3 Hz about the initial posture, the
    load shifting, so the CoP is not the first desired one), with a low-load episode (samples
    100-119: 1 N per cell, under min_total_force's 5 N) and a 5 ms stamp gap before sample 200.
    """
    from cop_balance_sim.interface import Observation
    out = []
    for k in range(n):
        t = (k + (4 if k >= 200 else 0)) * 1e-3
        w = 2 * math.pi * 3.0
        q = tuple(a + 0.01 * math.sin(w * t + j) for j, a in enumerate(Q0))
        q_dot = tuple(0.01 * w * math.cos(w * t + j) for j in range(4))
        effort = tuple(0.3 * math.sin(w * t + 2 * j) for j in range(4))
        F = (1.0,) * 4 if 100 <= k < 120 else tuple(
            WEIGHT / 4 * (1.0 + 0.1 * math.sin(w * t + 1.5 * i)) for i in range(4))
        out.append(Observation(t, q, q_dot, effort, F, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0),
                               ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))))
    return out


def test_the_node_and_the_headless_run_command_alike(ros):
    """One sample sequence with a late first desired CoP (none for the first sample, as in a
    lockstep run), a low-load episode and a stamp gap, through the controller node in-process
    and through runs.headless: the same commands to the last bit (both step
    balance_loop.BalanceLoop; before it the headless loop restarted once only, used the
    schedule's P_d on the first sample and the nominal dt across gaps)."""
    from cop_balance_controller.controller_params import PARAMS
    from cop_balance_msgs_py import NODE_CONTROLLER, NODE_TRAJECTORY
    from cop_balance_controller.trajectory import Schedule
    from cop_balance_tools.runs.headless import parameter_values, run
    script = loop_script()
    traj = {'schedule_times': [0.0, 0.06, 0.25], 'schedule_positions': [0.0, 0.02, -0.01],
            'ramp_time': 0.0}
    values = parameter_values(overrides={NODE_TRAJECTORY: traj})
    robot = ScriptedRobot(script)
    s = run(values, duration=(len(script) - 1) * 1e-3, simulated=robot)
    headless = [tuple(c) for c in s['command']]
    assert len(headless) == len(script)
    # The node with the headless run's parameters (its gains designed for the shipped robot);
    # sensor_timeout long, so a stall of this busy machine cannot send it to safe mode.
    ctrl = values[NODE_CONTROLLER]
    given = [Parameter(p.name, value=ctrl[p.name]) for p in PARAMS
             if p.name in ctrl and p.name not in ('robot_description', 'sensor_timeout')]
    node = ControllerNode(parameter_overrides=given + [Parameter('sensor_timeout',
                                                                 value=30.0)])
    h = Harness()
    ros.add_node(node)
    ros.add_node(h)
    try:
        assert spin_until(ros, h.matched), 'discovery did not match within 10 s'
        schedule = Schedule(traj['schedule_times'], traj['schedule_positions'])
        for k, obs in enumerate(script):
            h.sample(int(round(obs.t * 1e9)), q=obs.q, F=obs.F, q_dot=obs.q_dot,
                     effort=obs.effort)
            assert spin_until(ros, lambda: len(h.commands) == k + 1), f'no command {k}'
            # The desired CoP of this tick, after its sample (as the trajectory node's).
            d = PointStamped()
            d.point.x = schedule(obs.t)
            h.pub_des.publish(d)
            assert spin_until(ros, lambda: node.loop.P_d == d.point.x)
        nodes = [tuple(c) for c in h.commands]
    finally:
        node.destroy_node()
        h.destroy_node()
    assert node.loop.restarts == 2 and node.episodes.count.get('low_load') == 1
    assert nodes == headless


def test_the_start_gate_holds_the_first_command_until_the_recorder_has_matched(ros):
    """Against a driver that streams already (`cop-balance run --no-sim` sets the gate): no
    command before the command topic has matched its 2 readers (the driver, here the harness,
    and a recorder) - a command written before a reader matched never reaches it (the genuine
    stack's run lost its first 197 commands from the bag). The late reader gets the first
    command; complete samples meanwhile are counted, not commanded. With the recorder never
    coming, the gate opens after start_gate_timeout with a warning."""
    def gated(timeout):
        return ControllerNode(parameter_overrides=shipped_gains() + [
            Parameter('min_command_subscribers', value=2),
            Parameter('min_state_subscribers', value=1),
            Parameter('start_gate_timeout', value=timeout),
            Parameter('sensor_timeout', value=30.0)])
    node, h = gated(30.0), Harness()
    late = Node('late_recorder')
    got = []
    ros.add_node(node)
    ros.add_node(h)
    try:
        assert spin_until(ros, h.matched), 'discovery did not match within 10 s'
        for k in range(1, 21):
            h.sample(k * 1_000_000)
            assert spin_until(ros, lambda: node._gated == k), (k, node._gated)
        assert h.commands == [] and node.samples == 0
        late.create_subscription(Float64MultiArray, TOPIC_COMMANDS,
                                 lambda m: got.append(list(m.data)), COMMAND_QOS)
        ros.add_node(late)
        assert spin_until(ros, lambda: node.pub_cmd.get_subscription_count() == 2)
        h.sample(21_000_000)
        assert spin_until(ros, lambda: len(got) == 1 and len(h.commands) == 1)
        assert got == h.commands and node.samples == 1 and node._gate is None
    finally:
        for n in (node, h, late):
            n.destroy_node()
    node, h = gated(0.2), Harness()
    ros.add_node(node)
    ros.add_node(h)
    try:
        assert spin_until(ros, h.matched), 'discovery did not match within 10 s'
        h.sample(1_000_000)
        assert spin_until(ros, lambda: node._gated == 1)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.3:
            ros.spin_once(timeout_sec=0.05)
        h.sample(2_000_000)
        assert spin_until(ros, lambda: len(h.commands) == 1) and node._gate is None
    finally:
        node.destroy_node()
        h.destroy_node()
