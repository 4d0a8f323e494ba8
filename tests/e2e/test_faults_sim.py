"""Fault-injection matrix, simulator and commands: the real sim and controller processes;
this process sends bad commands, kills and restarts the controller, and watches /joint_states
(whose effort field is what the sim applied during the last step); and it stops the controller
of a `cop-balance run` behind the wall-time driver shaped after ros2_control."""

import math
import os
from pathlib import Path
import re
import signal
import subprocess
import time

import pytest
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from cop_balance_msgs_py import TOPIC_COMMANDS, TOPIC_COP_DESIRED, TOPIC_JOINT_STATES
from cop_balance_msgs_py.qos import COMMAND_QOS, SENSOR_QOS, STATUS_QOS
from cop_balance_tools.reports.analysis import compute_metrics, load_series
from fault_tools import all_finite, node_process, report, spin_for, spin_until, stop, \
    write_report
from ros2_control_driver import DriverProcess

ROOT = Path(__file__).resolve().parents[2]
COP_BALANCE = str(ROOT / '.venv' / 'bin' / 'cop-balance')
LIMITS = [5.0, 20.0, 20.0, 5.0]  # URDF effort limits: ankles 5 N m, hips 20 N m


@pytest.fixture(autouse=True)
def _report():
    yield
    write_report()


class Watcher(Node):
    def __init__(self):
        super().__init__('fault_watcher')
        self.joints = []     # (wall, t, effort)
        self.commands = []   # (wall, data)
        self.pub_cmd = self.create_publisher(Float64MultiArray, TOPIC_COMMANDS, COMMAND_QOS)
        self.pub_des = self.create_publisher(PointStamped, TOPIC_COP_DESIRED, STATUS_QOS)
        self.create_subscription(JointState, TOPIC_JOINT_STATES, self._on_js, SENSOR_QOS)
        self.create_subscription(Float64MultiArray, TOPIC_COMMANDS, self._on_cmd, COMMAND_QOS)

    def _on_js(self, m):
        t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        self.joints.append((time.monotonic(), t, list(m.effort)))

    def _on_cmd(self, m):
        self.commands.append((time.monotonic(), list(m.data)))

    def send(self, data):
        self.pub_cmd.publish(Float64MultiArray(data=[float(x) for x in data]))

    def effort(self):
        return self.joints[-1][2] if self.joints else None


def test_sim_refuses_or_clamps_bad_commands(ros, tmp_path):
    log = tmp_path / 'sim.log'
    sim = node_process('cop_balance_sim.sim_node', 'mode:=realtime', 'command_timeout:=30.0',
                       'min_subscribers:=0',
                       log=log)
    w = Watcher()
    ros.add_node(w)
    try:
        assert spin_until(ros, lambda: w.pub_cmd.get_subscription_count() >= 1
                          and len(w.joints) > 10, 30), log.read_text()

        good, other = [0.1, -0.2, 0.2, -0.1], [0.05, -0.1, 0.1, -0.05]

        def shows(data):
            assert spin_until(ros, lambda: w.effort() == pytest.approx(data), 10), w.effort()

        def refused(data, before):
            """Sends ``data`` 10 times, then a valid command ``after``: every state the sim
            published until ``after`` shows kept ``before`` (one reliable writer delivers in
            order, so the bad ones were all taken by then; the sim's log counts them)."""
            after = other if before == good else good
            k = len(w.joints)
            for _ in range(10):
                w.send(data)
            w.send(after)
            shows(after)
            shown = [e for _, _, e in w.joints[k:]]
            first = next(i for i, e in enumerate(shown) if e == pytest.approx(after))
            assert all(e == pytest.approx(before) for e in shown[:first]), shown[:first]
            return after
        # Until the sim has matched this publisher too (discovery is asymmetric), resend.
        assert spin_until(ros, lambda: w.send(good) or w.effort() == pytest.approx(good), 10)
        applied = refused([1.0, 2.0, 3.0], good)                        # wrong length
        applied = refused([1.0, 2.0, 3.0, 4.0, 5.0], applied)
        applied = refused([math.nan, 0, 0, 0], applied)                 # non-finite
        applied = refused([math.inf, 0, 0, 0], applied)
        # Beyond the limits: clamped to +/- the URDF limits.
        for _ in range(10):
            w.send([100.0, -100.0, 100.0, -100.0])
        shows([5.0, -20.0, 20.0, -5.0])
        w.send(good)
        shows(good)
        assert all(all_finite(e) for _, _, e in w.joints)
    finally:
        ros.remove_node(w)
        w.destroy_node()
        assert stop(sim) in (0, -2)
    text = log.read_text()
    # 40 refused commands: logged at the first (and every 1000th), one clamping episode.
    assert text.count('refusing command') == 1
    assert text.count('clamping commands') == 1
    assert '40 commands refused, 10 clamped' in text
    report('simulator and commands', 'wrong length / NaN / inf / beyond limits', 50,
           'refused (effort unchanged) or clamped to the URDF limits, logged once', True,
           refused=40, clamped=10)


def _realtime_loop(ros, tmp_path):
    """The real-time sim (command_timeout 0.1 s) and a controller, running; a Watcher."""
    sim_log, ctrl_log = tmp_path / 'sim.log', tmp_path / 'ctrl.log'
    sim = node_process('cop_balance_sim.sim_node', 'mode:=realtime', 'command_timeout:=0.1',
                       'use_sim_time:=false', log=sim_log)
    ctrl = node_process('cop_balance_controller.controller_node', 'use_sim_time:=true',
                        log=ctrl_log)
    w = Watcher()
    ros.add_node(w)
    return sim, ctrl, sim_log, ctrl_log, w


def test_realtime_watchdog_zeroes_effort_when_controller_dies(ros, tmp_path):
    sim, ctrl, sim_log, ctrl_log, w = _realtime_loop(ros, tmp_path)
    try:
        assert spin_until(ros, lambda: len(w.commands) > 300, 60), ctrl_log.read_text()
        assert any(abs(x) > 1e-6 for x in w.effort())
        ctrl.send_signal(signal.SIGKILL)
        ctrl.wait()
        t_kill = time.monotonic()
        assert spin_until(ros, lambda: w.effort() == [0.0] * 4, 5), sim_log.read_text()
        t_zero = next(wall for wall, _, e in w.joints if wall > t_kill and e == [0.0] * 4)
        n = len(w.joints)
        spin_for(ros, 0.3)
        assert all(e == [0.0] * 4 for _, _, e in w.joints[n:])   # zero is held
    finally:
        ros.remove_node(w)
        w.destroy_node()
        stop(ctrl)
        stop(sim)
    reaction = t_zero - t_kill      # as this test's process saw it (informational)
    text = sim_log.read_text()
    # The sim held the last command for command_timeout (0.1 s) from its own arrival (its log
    # line gives the time since, on its clock), then zeroed. That last command arrived before
    # the kill, so the sim's hold bounds the reaction from the kill above; it is not bounded
    # below from the kill (a controller starved on a loaded machine sent its last command
    # earlier: once 0.087 s from the kill). The test's own receipt times are not a bound: its
    # Python subscriber of the 1 kHz stream lagged 1.0 s behind once on a loaded machine while
    # the sim's hold was 0.102 s. The upper bound leaves room for a loaded 2-core machine
    # (measured 0.10-0.11 s).
    line = text.split('watchdog: no command for ')[-1]
    hold = float(line.split()[0])
    # The part of the hold the sim's loop ran (stepped the robot under the held command): a
    # loop that stood still meanwhile does not step (a publish can block in Fast DDS's
    # shared-memory transport after the subscriber's death, docs/faults.md: once 4.006 s), and
    # its timeout is judged from the resume, so the whole hold is then the stall plus
    # command_timeout; its log says so, and the failure shows those lines.
    ran = float(line.split('the loop ran ')[1].split()[0])
    stalls = [ln for ln in text.splitlines() if 'stood still' in ln]
    assert 0.1 <= ran <= hold, (ran, hold, stalls)
    assert ran <= 0.5, (ran, hold, reaction, stalls)
    assert stalls or hold <= 0.5, (hold, reaction)
    # One log line per watchdog episode: each one before the kill (a controller starved for
    # 0.1 s on a loaded machine is one too) ended with 'commands resumed', the last one did not.
    assert text.count('watchdog: no command') == text.count('commands resumed') + 1 >= 1, text
    report('simulator and commands', 'controller SIGKILL, realtime', 1,
           'last command held for command_timeout, then zero effort', True,
           reaction_s=round(reaction, 3), hold_s=round(hold, 3), ran_s=round(ran, 3))


def test_realtime_sim_frozen_says_how_long_its_loop_stood_still(ros, tmp_path):
    # The sim's own process stops (SIGSTOP for 0.4 s: what a blocking middleware call or the
    # OS does to it). Nothing inside it can act meanwhile; on the next tick it logs the gap
    # and counts it in its timing status (docs/faults.md).
    sim, ctrl, sim_log, ctrl_log, w = _realtime_loop(ros, tmp_path)
    try:
        assert spin_until(ros, lambda: len(w.commands) > 300, 60), ctrl_log.read_text()
        sim.send_signal(signal.SIGSTOP)
        t_stop = time.monotonic()
        spin_for(ros, 0.4)
        sim.send_signal(signal.SIGCONT)
        frozen = time.monotonic() - t_stop
        assert spin_until(ros, lambda: 'stood still' in sim_log.read_text(), 10), \
            sim_log.read_text()
        assert spin_until(ros, lambda: len(w.commands) > 600, 30)   # and it runs on
    finally:
        ros.remove_node(w)
        w.destroy_node()
        stop(ctrl)
        assert stop(sim) in (0, -2)
    text = sim_log.read_text()
    stood = [float(ln.split('stood still for ')[1].split()[0]) for ln in text.splitlines()
             if 'stood still' in ln]
    # The frozen interval as this process timed it, within what SIGSTOP/SIGCONT delivery and
    # one tick add (a loaded machine may add a stall of its own before or after: any()).
    assert any(abs(g - frozen) < 0.1 for g in stood), (stood, frozen)
    assert 'stalls longer than command_timeout' in text
    # The controller had no sample to answer while the sim stood still: no watchdog on the
    # tick that resumes (a log stamp within 50 ms of the stall's line; one later on would be a
    # controller starved by a loaded machine, which the watchdog test describes).
    stamp = re.compile(r'\[(\d+\.\d+)\]')
    resumed = [float(stamp.search(ln).group(1)) for ln in text.splitlines() if 'stood still' in ln]
    zeroed = [float(stamp.search(ln).group(1)) for ln in text.splitlines()
              if 'watchdog: no command' in ln]
    assert not [z for z in zeroed for r in resumed if 0.0 <= z - r < 0.05], text
    report('simulator and commands', 'real-time sim frozen (SIGSTOP 0.4 s)', 1,
           'on the next tick: WARN with the time it stood still, counted in its timing status',
           True, frozen_s=round(frozen, 3), logged_s=max(stood))


def test_lockstep_waits_for_a_killed_controller_and_resumes_bumplessly(ros, tmp_path):
    sim_log = tmp_path / 'sim.log'
    sim = node_process('cop_balance_sim.sim_node', 'wait_log_period:=0.5', log=sim_log)
    logs = [tmp_path / 'ctrl1.log', tmp_path / 'ctrl2.log']
    ctrl = node_process('cop_balance_controller.controller_node', 'use_sim_time:=true',
                        log=logs[0])
    w = Watcher()
    ros.add_node(w)
    try:
        assert spin_until(ros, lambda: w.pub_des.get_subscription_count() >= 1, 30)
        w.pub_des.publish(PointStamped())      # P_d = 0
        assert spin_until(ros, lambda: w.joints and w.joints[-1][1] >= 0.3, 60)
        msg = PointStamped()
        msg.point.x = 0.03                     # a weight shift in progress when it dies
        w.pub_des.publish(msg)
        assert spin_until(ros, lambda: w.joints[-1][1] >= 0.6, 60)
        ctrl.send_signal(signal.SIGKILL)
        ctrl.wait()
        t_kill = time.monotonic()

        # A command whose publish the kill cut short can still reach the sim up to ~1 s later
        # (Fast DDS shared memory; 7 of 62 runs on a loaded machine, one timed: the sim stepped
        # 1.0 s after the kill). Only then does the sim stand: wait until it has offered the
        # same sample again, past that time.
        def standing():
            return time.monotonic() - t_kill >= 1.5 and len(w.joints) >= 2 \
                and w.joints[-1][1] == w.joints[-2][1]
        assert spin_until(ros, standing, 10), sim_log.read_text()
        t_frozen = w.joints[-1][1]
        applied = w.effort()     # the effort the sim applies while it waits (the last command)
        n = len(w.joints)
        spin_for(ros, 1.2)
        # Sim time stands still: no step without a command; the pending sample is offered
        # again every resend_period (0.5 s) with its old stamp, 2 or 3 times in 1.2 s.
        assert {t for _, t, _ in w.joints[n:]} <= {t_frozen}, \
            ([(round(wall - t_kill, 3), t) for wall, t, _ in w.joints[n - 3:]],
             [round(wall - t_kill, 3) for wall, _ in w.commands if wall > t_kill - 0.1],
             sim_log.read_text()[-3000:])
        resent = len(w.joints) - n
        assert 1 <= resent <= 3, sim_log.read_text()
        assert w.effort() == applied
        assert any(abs(x) > 1e-3 for x in applied)   # a shift in progress, not a trivial zero
        k = len(w.commands)
        ctrl = node_process('cop_balance_controller.controller_node', 'use_sim_time:=true',
                            log=logs[1])
        assert spin_until(ros, lambda: len(w.commands) > k, 60), logs[1].read_text()
        first_cmd = w.commands[k][1]
        w.pub_des.publish(msg)
        assert spin_until(ros, lambda: w.joints[-1][1] >= t_frozen + 1.5, 60)
    finally:
        ros.remove_node(w)
        w.destroy_node()
        stop(ctrl)
        stop(sim)
    jump = max(abs(a - b) for a, b in zip(first_cmd, applied))
    # The new controller restarts from the measured effort (the last command, still applied):
    # its first torques differ only by one step of the state and of the integral,
    # K_f * |P_d - P_CoP| * dt <= 787.5 * 0.03 * 0.001 = 0.024 N m in tau_phi. The CoP target
    # then comes back from the new controller's desired: it holds until the shift resumes.
    assert jump <= 0.05, (first_cmd, applied, logs[1].read_text())
    text = sim_log.read_text()
    assert 'lockstep: waiting' in text and 'is the controller running?' in text
    assert all(all_finite(c) for _, c in w.commands)
    report('simulator and commands', 'controller SIGKILL + restart, lockstep', 1,
           'sim waits and says so; restart from the measured effort', True,
           torque_jump_Nm=float(f"{jump:.2e}"), last_command=[round(x, 4) for x in applied],
           samples_resent=resent)


def test_saturation_does_not_wind_up_and_the_cop_recovers(tmp_path):
    # Effort limits just above the holding torques (hips 0.49 N m, ankles 0.40 N m at
    # P_d = +/-0.04 m, from bags/paper_fx0) cut the transients of both weight shifts: the
    # integral must not wind up, so the CoP settles like an unsaturated run.
    from cop_balance_tools.bags.bag import read_decoded
    import json
    import numpy as np
    import subprocess
    import sys
    hip, ankle = 0.6, 0.45
    params = tmp_path / 'sat.yaml'
    params.write_text(
        'cop_balance_controller:\n  ros__parameters:\n'
        f'    hip_effort_limit: {hip}\n    ankle_effort_limit: {ankle}\n'
        'cop_balance_trajectory:\n  ros__parameters:\n'
        '    schedule_times: [0.0, 0.5, 2.5]\n    schedule_positions: [0.0, 0.04, -0.04]\n')
    out = tmp_path / 'run'
    r = subprocess.run([sys.executable, '-m', 'cop_balance_tools.cli', 'run', '--out',
                        str(out), '--duration', '5', '--params-file', str(params)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    d = read_decoded(out / 'bag', ['/effort_controller/commands', '/cop/measured',
                                   '/cop_balance_controller/state', '/diagnostics'])
    cmd = np.array([m.data for _, m in d['/effort_controller/commands']])
    lim = np.array([ankle, hip, hip, ankle])
    clipped = np.any(np.abs(cmd) >= lim - 1e-12, axis=1)
    assert clipped.sum() >= 20 and np.all(np.abs(cmd) <= lim + 1e-12)
    t = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                  for _, m in d['/cop/measured']])
    P = np.array([m.point.x for _, m in d['/cop/measured']])
    integral = np.array([m.position[1] for _, m in d['/cop_balance_controller/state']])
    recover = []
    for t0, t1, P_d in ((0.5, 2.5, 0.04), (2.5, 5.0, -0.04)):
        seg = (np.arange(len(clipped)) * 0.001 >= t0) & (np.arange(len(clipped)) * 0.001 < t1)
        last_clip = np.nonzero(clipped & seg)[0]
        t_last = last_clip[-1] * 0.001 if len(last_clip) else t0
        inside = (t >= t0) & (t < t1)
        err = np.abs(P[inside] - P_d)
        out_of_band = t[inside][err > 0.002]
        settled = (out_of_band[-1] if len(out_of_band) else t0) - t_last
        recover.append(max(settled, 0.0))
        # Overshoot beyond the target: a wound-up integral would carry the CoP past it.
        assert np.max(np.sign(P_d) * (P[inside] - P_d)) <= 0.002
        # The integral never exceeds its final (holding) value by more than 10 %.
        hold = integral[int(t1 * 1000) - 1]
        assert np.max(np.abs(integral[int(t0 * 1000):int(t1 * 1000)])) <= 1.1 * abs(hold)
    metrics = json.loads((out / 'metrics.json').read_text())
    assert not metrics['fell']
    assert max(recover) <= 1.0
    texts = [st.message for _, m in d['/diagnostics'] for st in m.status]
    assert any('effort_saturated' in x for x in texts)
    report('controller inputs', 'effort and ankle-limit saturation', int(clipped.sum()),
           'integral held while clipped; CoP settles after saturation; WARN', True,
           clipped_samples=int(clipped.sum()),
           settle_after_saturation_s=[round(x, 3) for x in recover])


def _child(parent: int, module: str) -> int:
    """The pid of the process under ``parent`` running ``module`` (python -m)."""
    for task in Path(f'/proc/{parent}/task').iterdir():
        for pid in (task / 'children').read_text().split():
            if module in Path(f'/proc/{pid}/cmdline').read_text().split('\0'):
                return int(pid)
    raise AssertionError(f'no {module} under {parent}')


def test_a_controller_that_stood_still_does_not_judge_the_driver_silent(tmp_path):
    # The controller's own process stops for 0.3 s (SIGSTOP: what the OS or a blocking
    # middleware call does to it) while the driver streams on and holds the last effort, as
    # JointGroupEffortController does. What came meanwhile is not lost sensor data, so no safe
    # mode (zero effort for a biped that stands); it logs how long it stood still. A watchdog
    # that counted the stopped time as silence commanded zero effort on resuming ("streams
    # silent"). The robot's CoP is checked too, though one zero-effort period did not always
    # move it 1 mm.
    driver = DriverProcess('--rate', '500')
    traj_log = tmp_path / 'run' / 'logs' / 'cop_balance_trajectory.log'
    try:
        run = subprocess.Popen([COP_BALANCE, 'run', '--no-sim', '--params-file',
                                str(ROOT / 'config' / 'hardware.yaml'), '--duration', '3',
                                '--out', str(tmp_path / 'run')], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, cwd=ROOT)
        lines, origin = [], None
        for line in run.stdout:          # run's monitor, every 0.5 s once the loop runs
            lines.append(line)
            found = re.search(r'schedule starts at node time ([\d.]+) s',
                              traj_log.read_text() if traj_log.exists() else '')
            if found:
                origin = float(found.group(1))     # wall time: no /clock
                break
        assert origin is not None, ''.join(lines)
        # The paper's schedule: P_d = +40 mm from 0.5 s, -40 mm from 3.5 s. The stop comes at
        # 1.6 s, the robot at rest on the +40 mm plateau (it settles in 0.6 s).
        time.sleep(max(0.0, origin + 1.6 - time.time()))
        controller = _child(run.pid, 'cop_balance_controller.controller_node')
        t0, stop_wall = time.monotonic(), time.time()
        os.kill(controller, signal.SIGSTOP)
        t1 = time.monotonic()
        time.sleep(0.3)
        t2 = time.monotonic()
        os.kill(controller, signal.SIGCONT)
        t3, resumed = time.monotonic(), time.time()
        lines += run.stdout.readlines()
        assert run.wait(timeout=120) == 0, ''.join(lines)
    finally:
        out = driver.stop()
    log = (tmp_path / 'run' / 'logs' / 'cop_balance_controller.log').read_text()
    why = '\n'.join([''.join(lines), out, log])
    stood = [float(x) for x in re.findall(r'stood still for ([\d.]+) s', log)]
    # The watchdog's gap holds the stop, which lasted at least t2 - t1 and at most t3 - t0
    # (this process may be descheduled around its kills), plus up to its 20 ms period and the
    # controller's wake-up on a loaded machine.
    assert any(t2 - t1 <= g <= t3 - t0 + 0.1 for g in stood), (t2 - t1, t3 - t0, stood, why)
    # No safe mode on resuming (the driver never stopped). A stamp of the log line is wall
    # time: one within 0.3 s of the resume would be the false one.
    safe = [float(x) for x in re.findall(r'\[(\d+\.\d+)\] \[cop_balance_controller\]: SAFE MODE',
                                         log)]
    assert not [t for t in safe if abs(t - resumed) < 0.3], why
    # What the robot did, from the recorded load cells: the +40 mm segment holds the stop
    # (its window from 1 s after the change covers it) and stayed on the desired CoP.
    s = load_series(tmp_path / 'run' / 'bag')
    m = compute_metrics(s)
    assert not m['fell'], why
    at = stop_wall - int(s['t0_ns']) * 1e-9
    held, = [g for g in m['segments'] if g['start'] + 1.0 <= at < g['end'] - 0.3]
    assert held['P_d'] == 0.04 and held['settling_time_s'] <= 1.0, (held, why)
    assert held['max_abs_error_after_1s_mm'] < 1.0, (held, why)
    report('controller inputs', 'controller frozen (SIGSTOP 0.3 s), wall-time driver', 1,
           'no safe mode on resuming; WARN with the time it stood still; CoP held', True,
           frozen_s=round(t2 - t1, 3), logged_s=max(stood),
           max_error_mm=round(held['max_abs_error_after_1s_mm'], 4))
