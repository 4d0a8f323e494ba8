"""Fault-injection matrix, controller inputs: the real controller process over DDS, fed by a
driver in this process (tests/fault_tools.py) that breaks one sample or one stream at a time.

Every row asserts the reaction with numbers: the controller's state topic says which samples
were computed and with what tau_phi, /diagnostics carries the counters and the level. Rows go
into the report that bench/fault_report.py prints.
"""

import re
import signal
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from cop_balance_controller.controller_node import ControllerNode
from cop_balance_controller.cop_feedback import jacobian
from cop_balance_msgs_py import JOINT_OFFSET, JOINT_SIGN
from robots import ROBOT
from fault_tools import (all_finite, E_MEASURED, FaultDriver, KD, KF, KP, node_process,
                         Q_POSE, report, spin_for, spin_until, stop, write_report)

# The CoP the distribution reaches (ankle_margin 0.8 of l_f beyond the ankle) less cop_margin.
COP_LIMIT = ROBOT.x_f + 0.8 * ROBOT.l_f - 0.005
# The controller's timing, as the rig sets it [s].
SENSOR_TIMEOUT = 0.1
DIAGNOSTICS_PERIOD = 0.1
WATCHDOG_PERIOD = ControllerNode.WATCHDOG_PERIOD
EPISODE_HOLD = 0.2
#: What a wait for one of the controller's reactions allows beyond the node's own timing:
#: this process and the controller wake up late on a loaded 2-core machine (two busy loops
#: beside the tier: delays of tens to hundreds of ms), and the bound only ends a failing wait.
MARGIN = 10.0


def within(*node_times: float) -> float:
    """The bound of a wait for a reaction that the node's ``node_times`` [s] time."""
    return sum(node_times) + MARGIN


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    rclpy.init(args=['--ros-args', '-p', 'use_sim_time:=false'])
    executor = SingleThreadedExecutor()
    log = tmp_path_factory.mktemp('faults') / 'controller.log'
    # The shipped gains, set (unset, the controller would design its own from the
    # description: 81.895 / 14.595 / 787.58 for this robot).
    proc = node_process('cop_balance_controller.controller_node',
                        f'diagnostics_period:={DIAGNOSTICS_PERIOD}',
                        f'sensor_timeout:={SENSOR_TIMEOUT}', f'episode_hold:={EPISODE_HOLD}',
                        f'kp:={KP}', f'kd:={KD}', f'kf:={KF}', log=log)
    driver = FaultDriver()
    executor.add_node(driver)
    try:
        assert spin_until(executor, driver.matched, 30), log.read_text()
        driver.desired(0.0)
        assert spin_until(executor, lambda: len(driver.state_order) > 50), log.read_text()
        yield executor, driver, log, proc
    finally:
        stop(proc)
        executor.remove_node(driver)
        driver.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
        write_report()
    # Over the whole module: never a non-finite or wrong-length command.
    assert all(len(c) == 4 and all_finite(c) for _, c in driver.commands)


def settle(executor, driver, seconds=0.4):
    """Normal streaming until the controller is balancing again (no active episode); returns
    the constant tau_phi of good samples (see fault_tools: J^T E_MEASURED, not zero)."""
    driver.silent.clear()
    driver.forces = [10.0] * 4
    driver.q_dot = [0.0] * 4
    driver.echo = False
    driver.effort = list(E_MEASURED)
    driver.desired(0.0)
    spin_for(executor, seconds)
    # Every episode ends one episode_hold after its condition; /diagnostics says so within its
    # period (and on the change).
    assert spin_until(executor, lambda: driver.last_diag()[2] == 'balancing',
                      within(EPISODE_HOLD, DIAGNOSTICS_PERIOD)), driver.last_diag()
    normal = [driver.states[s][0] for s in driver.state_order[-10:]]
    # Constant while the CoP error is zero (the integral holds what the history left: 0.009 to
    # above 0.1 N m seen, depending on the timing of the earlier episodes), and not the exact
    # zero a fault's reaction sends.
    assert normal == pytest.approx([normal[-1]] * 10, rel=1e-9) and abs(normal[-1]) > 1e-3
    return normal[-1]


def diag_after(executor, driver, wall):
    """The first /diagnostics message sent at least 0.25 s after ``wall``."""
    assert spin_until(executor, lambda: driver.diags and driver.diags[-1][0] > wall + 0.25)
    return driver.diags[-1]


def measured_tau_phi():
    theta = [sg * q + o for sg, q, o in zip(JOINT_SIGN, Q_POSE, JOINT_OFFSET)]
    J = jacobian(theta, ROBOT.L, ROBOT.l_B)
    return sum(j * sg * e for j, sg, e in zip(J, JOINT_SIGN, E_MEASURED))


VALUE_FAULTS = ['nan_position', 'inf_velocity', 'huge_velocity', 'nan_force', 'huge_force',
                'negative_force']
ASSEMBLY_FAULTS = {'missing_joint': 'rejected_joint_names',
                   'duplicate_name': 'rejected_joint_names',
                   'mismatched_lengths': 'rejected_array_lengths',
                   'stamp_backwards': 'rejected_stale_stamps',
                   'corner_stamp_far': 'dropped_incomplete',
                   'all_stamps_far': 'rejected_stamp_jumps',
                   'truncated_bytes': 'rejected_malformed'}


def inject(executor, driver, fault):
    normal = settle(executor, driver)
    before = driver.last_diag()
    n_states = len(driver.state_order)
    driver.inject(fault)
    assert spin_until(executor, lambda: driver.injected is not None)
    S, wall = driver.injected, time.monotonic()
    # Wait for three good samples after the broken one.
    assert spin_until(executor, lambda: sum(s > S for s in driver.state_order[n_states:]) >= 3
                      or (fault == 'all_stamps_far'
                          and len(driver.state_order) - n_states >= 4))
    after = diag_after(executor, driver, wall)
    levels = [lv for w, lv, _, _ in driver.diags if w >= wall]
    messages = [m for w, _, m, _ in driver.diags if w >= wall]
    return S, before, after, max(levels), messages, normal


@pytest.mark.parametrize('fault', VALUE_FAULTS)
def test_bad_value_gives_zero_effort_and_error(rig, fault):
    executor, driver, *_ = rig
    # A controller that fell behind takes the newest complete sample and skips the older ones
    # (counted as stale, never computed): on a loaded machine the broken sample can be one of
    # them (seen: a KeyError on its stamp). Then it is sent again, at most three times.
    for _ in range(3):
        S, before, after, level, messages, normal = inject(executor, driver, fault)
        if S in driver.states:
            break
        assert driver.counter('skipped_stale_samples', after) > \
            driver.counter('skipped_stale_samples', before), 'not computed and not skipped'
    # The sample is computed with zero effort: tau_phi = J^T 0 = 0 (eq. 34).
    tau_phi, integral, _ = driver.states[S]
    assert tau_phi == 0.0
    # The good samples after it are normal again (one bad sample does not restart).
    later = [driver.states[s][0] for s in driver.state_order if s > S][:3]
    assert later == pytest.approx([normal] * 3, rel=1e-9)
    n = driver.counter('rejected_invalid_values', after) - \
        driver.counter('rejected_invalid_values', before)
    assert n == 1
    assert level == 2 and any('invalid_input' in m for m in messages)
    report('controller inputs', fault, 1, 'zero effort for that sample, ERROR on /diagnostics',
           True, rejected=n)


@pytest.mark.parametrize('fault', sorted(ASSEMBLY_FAULTS))
def test_unusable_sample_is_rejected_without_command(rig, fault):
    executor, driver, *_ = rig
    key = ASSEMBLY_FAULTS[fault]
    n_cmd = len(driver.commands)
    # stamp_backwards: each of the 5 messages is stale when it arrives. A controller that fell
    # 20 ms behind (seen in the doc test's run of this matrix on 2 cores) takes it in one batch
    # with the samples it missed (controller_node._take_waiting), before the newer ones are
    # handed out: then it is not stale yet but skipped (or dropped, if a corner is still on its
    # way) with the older ones, and the stale count of that window mixes in other samples'
    # messages (seen: 0, and 9). Such a window shows in the skipped and dropped counters; the
    # sample is then sent again, at most three times, and the count checked in a window
    # without them. After three disturbed windows only "never computed, and refused" holds.
    for _ in range(3):
        S, before, after, level, messages, normal = inject(executor, driver, fault)
        assert S not in driver.states           # never computed
        n = driver.counter(key, after) - driver.counter(key, before)
        behind = sum(driver.counter(k, after) - driver.counter(k, before)
                     for k in ('skipped_stale_samples', 'dropped_incomplete'))
        if fault != 'stamp_backwards' or behind == 0:
            break
    # corner_stamp_far: the sample at S is incomplete (dropped when the next completes); the
    # lone far corner is evicted later.
    expected = {'rejected_stale_stamps': 5, 'dropped_incomplete': 1}.get(key, 1)
    if key == 'dropped_incomplete':
        assert n >= expected, n
    elif fault == 'stamp_backwards' and behind:
        assert n + behind >= 1, (n, behind)
    else:
        assert n == expected, (n, behind)
    later = [driver.states[s][0] for s in driver.state_order if s > S or fault ==
             'all_stamps_far'][-3:]
    assert later == pytest.approx([normal] * 3, rel=1e-9)
    assert all(all_finite(c) for _, c in driver.commands[n_cmd:])
    if key in ('rejected_joint_names', 'rejected_array_lengths', 'rejected_malformed'):
        assert level == 2
    if key in ('rejected_stale_stamps', 'rejected_stamp_jumps'):
        assert level >= 1 and any('stamps' in m for m in messages)
    report('controller inputs', fault, 1, f'sample rejected, no command; {key} counted', True,
           rejected=n)


def test_a_backward_stamp_in_a_backlog_is_never_computed(rig):
    """The controller frozen (SIGSTOP) while the backward sample and three newer ones are sent:
    woken, it takes what waits in one batch and acts on the newest complete sample, so the
    backward one (not older than anything handed out yet) is skipped or dropped with the older
    ones, or rejected as stale where it arrived after the batch - never computed."""
    executor, driver, _, proc = rig
    normal = settle(executor, driver)
    before = driver.last_diag()
    n_published = len(driver.published)
    proc.send_signal(signal.SIGSTOP)
    try:
        # Five samples (25 ms) unanswered, so the backward stamp (20 ms back) is newer than
        # the last one handed out; then it and three more.
        assert spin_until(executor, lambda: len(driver.published) >= n_published + 5)
        driver.inject('stamp_backwards')
        assert spin_until(executor, lambda: driver.injected is not None
                          and len(driver.published) >= n_published + 9)
    finally:
        proc.send_signal(signal.SIGCONT)
    S, wall = driver.injected, time.monotonic()
    assert spin_until(executor, lambda: sum(s > S for s in driver.state_order) >= 3)
    after = diag_after(executor, driver, wall)
    assert S not in driver.states
    stale, passed_over = (driver.counter(k, after) - driver.counter(k, before) for k in (
        'rejected_stale_stamps', 'skipped_stale_samples'))
    dropped = driver.counter('dropped_incomplete', after) - \
        driver.counter('dropped_incomplete', before)
    # The samples sent while frozen were not all computed: passed over (skipped or dropped)
    # with the backlog, the backward one among them unless its messages came after the batch.
    assert passed_over + dropped >= 1, ('the frozen controller computed every waiting sample',
                                        stale, passed_over, dropped)
    later = [driver.states[s][0] for s in driver.state_order if s > S][-3:]
    assert later == pytest.approx([normal] * 3, rel=1e-9)
    report('controller inputs', 'stamp_backwards, controller 45 ms behind', 1,
           'never computed; skipped with the backlog', True, rejected=stale,
           skipped=passed_over, dropped=dropped)


def test_extra_unknown_joint_is_ignored(rig):
    executor, driver, *_ = rig
    S, before, after, level, messages, normal = inject(executor, driver, 'extra_joint')
    assert driver.states[S][0] == pytest.approx(normal, rel=1e-9)
    # Ignored: no ERROR, nothing said of the joint, no sample rejected. (A WARN in the window
    # was seen once, in the matrix's run inside the doc test on a loaded 2-core machine: the
    # in-process rig's timing, not the joint; its message is shown if it names the joint.)
    assert level < 2 and not any('head_pan' in m or 'invalid' in m for m in messages), messages
    assert driver.counter('rejected_invalid_values', after) == \
        driver.counter('rejected_invalid_values', before)
    report('controller inputs', 'extra_joint', 1, 'ignored, normal command', True)


def test_non_finite_desired_cop_is_ignored(rig):
    executor, driver, *_ = rig
    S, before, after, level, messages, _ = inject(executor, driver, 'desired_nan')
    assert driver.counter('rejected_desired_invalid', after) - \
        driver.counter('rejected_desired_invalid', before) == 1
    P_d_used = [driver.states[s][2] for s in driver.state_order if s >= S][:5]
    assert P_d_used == [0.0] * 5              # the last good P_d is kept
    assert level == 1
    report('controller inputs', 'desired_nan', 1, 'ignored, last P_d kept, WARN', True)


def test_desired_cop_outside_support_polygon_is_clamped(rig):
    executor, driver, *_ = rig
    settle(executor, driver)
    wall = time.monotonic()
    n = len(driver.state_order)
    for x, limit in ((0.5, COP_LIMIT), (-0.3, -COP_LIMIT)):
        driver.desired(x)
        assert spin_until(executor, lambda: driver.state_order[-1:]
                          and driver.states[driver.state_order[-1]][2] == pytest.approx(limit))
    assert spin_until(executor, lambda: any('desired_clamped' in m for w, _, m, _ in
                                            driver.diags if w >= wall))
    messages = [m for w, _, m, _ in driver.diags if w >= wall]
    assert all(abs(driver.states[s][2]) <= COP_LIMIT + 1e-12 for s in driver.state_order[n:])
    report('controller inputs', 'desired outside polygon', 2,
           f'clamped to +/-{COP_LIMIT:.4f} m, WARN', True, messages=len(messages))


def test_low_load_damps_and_restarts_bumplessly(rig):
    executor, driver, *_ = rig
    settle(executor, driver)
    driver.echo = True                   # measured effort = what was commanded
    driver.desired(0.02)                 # an error to integrate: the integral moves
    spin_for(executor, 0.3)
    n0 = len(driver.state_order)
    wall = time.monotonic()
    driver.forces = [1.0] * 4            # 4 N < min_total_force 5 N: robot lifted
    driver.q_dot = [-0.2, 0.0, 0.0, 0.0]  # theta_RA_dot = +0.2 -> phi_dot = 0.1 rad/s

    def damped():
        return [s for s in driver.state_order[n0:] if driver.states[s][0] ==
                pytest.approx(-KD * 0.1, rel=1e-6)]
    # Damping only: tau_phi = -K_d phi_dot = -1.459 N m; the integral frozen meanwhile (over
    # 20 samples computed, however long a loaded machine takes for them).
    assert spin_until(executor, lambda: len(damped()) >= 20, within(20 * 0.005))
    low = damped()
    frozen = {driver.states[s][1] for s in low}
    assert len(frozen) == 1
    n1 = len(driver.state_order)
    driver.forces = [10.0] * 4
    driver.q_dot = [0.0] * 4
    assert spin_until(executor, lambda: len(driver.state_order) > n1 + 20)
    back = [s for s in driver.state_order[n1:] if driver.states[s][0] !=
            pytest.approx(-KD * 0.1, rel=1e-6)]
    first = driver.states[back[0]]
    # Bumpless: the restart chooses the integral so that law (26) reproduces the measured
    # generalized force (the damping torque -K_d phi_dot = -1.459 N m, echoed by the driver);
    # one integration step adds K_f (P_d - P_CoP) dt, with dt the controller's: the stamp gap
    # to the sample it computed before (5 ms at the driver's 200 Hz, more where the timer came
    # late or a sample was dropped): first = -1.380 N m for 5 ms. Restarting from the frozen
    # integral instead would give K_p (0 - phi) + K_f I_frozen.
    i = driver.state_order.index(back[0])
    dt = (back[0] - driver.state_order[i - 1]) * 1e-9
    assert 0.0 < dt <= 0.1                    # the controller's dt is this stamp gap (<= 0.1 s)
    expected = -KD * 0.1 + KF * 0.02 * dt
    assert first[0] == pytest.approx(expected, abs=1e-3)
    jump = -81.89 * 0.01 + KF * next(iter(frozen))
    assert abs(jump - expected) > 0.5
    levels = [lv for w, lv, m, _ in driver.diags if w >= wall and 'low_load' in m]
    assert levels and max(levels) == 1
    report('controller inputs', 'total force below threshold', 1,
           'damping only, integral frozen, WARN; bumpless restart on reload', True,
           low_load_samples=len(low), first_tau_phi_after=round(first[0], 4),
           tau_phi_before=round(-KD * 0.1, 4), frozen_restart_would_give=round(jump, 4))


@pytest.mark.parametrize('stream', ['left_outer', 'joint_states'])
def test_stream_stop_enters_safe_mode_and_recovers(rig, stream):
    executor, driver, *_ = rig
    settle(executor, driver)
    before = driver.last_diag()
    n_cmd = len(driver.commands)
    driver.silent = {stream}
    t_stop = time.monotonic()
    assert spin_until(executor, lambda: any(c == [0.0] * 4 for _, c in
                                            driver.commands[n_cmd:]),
                      within(SENSOR_TIMEOUT, WATCHDOG_PERIOD))
    t_zero = next(w for w, c in driver.commands[n_cmd:] if c == [0.0] * 4)
    reaction = t_zero - t_stop
    safe = []
    assert spin_until(executor, lambda: safe.extend(d for d in driver.diags if 'SAFE MODE' in
                                                    d[2] and stream in d[2]) or safe,
                      within(DIAGNOSTICS_PERIOD))
    assert max(lv for w, lv, m, _ in driver.diags if w >= t_stop) == 2
    spin_for(executor, 0.4)
    zeros = sum(1 for _, c in driver.commands[n_cmd:] if c == [0.0] * 4)
    assert zeros == 1                    # one zero command, nothing while silent
    n = len(driver.state_order)
    driver.silent = set()
    assert spin_until(executor, lambda: len(driver.state_order) > n + 10)
    # Recovery from the state: the driver measures E_MEASURED, so the restart reproduces its
    # generalized force J(theta)^T E (eq. 34, joint signs of the contract), P_d = P_CoP adds no
    # integration: the torque continues from what the joints apply.
    first = driver.states[driver.state_order[n]][0]
    assert first == pytest.approx(measured_tau_phi(), rel=1e-9)
    assert spin_until(executor, lambda: driver.last_diag()[2] == 'balancing',
                      within(EPISODE_HOLD, DIAGNOSTICS_PERIOD)), driver.last_diag()
    # The silence the node judged, by its own clock (its SAFE MODE message): never before the
    # timeout, and after it by at most the watchdog's gap - up to the gap the node still
    # counts as running, max(sensor_timeout / 2, two 20 ms periods) = 50 ms - plus the
    # driver's 5 ms period; a watchdog later than that is the node's own stall, which it
    # counts (and judges the silence from its resume). From this process's view the zero
    # command is never early (the last sample left up to 5 ms before the stop).
    silence = float(re.search(r'no complete sensor sample for ([\d.]+) s', safe[0][2]).group(1))
    stalled = driver.counter('stalls') > driver.counter('stalls', before)
    assert SENSOR_TIMEOUT <= silence, safe[0][2]
    assert silence <= SENSOR_TIMEOUT + max(SENSOR_TIMEOUT / 2, 2 * WATCHDOG_PERIOD) + 0.005 \
        or stalled, safe[0][2]
    assert reaction >= SENSOR_TIMEOUT - 0.01, reaction
    report('controller inputs', f'{stream} stream stops', 1,
           'safe mode: one zero command, ERROR naming the stream; bumpless recovery', True,
           reaction_s=round(reaction, 3), judged_silence_s=silence)


def test_diagnostics_log_once_per_episode(rig):
    executor, driver, log, _ = rig
    settle(executor, driver)
    text0 = log.read_text()
    for _ in range(30):                  # 30 bad samples in a row: one episode
        driver.inject('nan_force')
        assert spin_until(executor, lambda: driver.injected is not None)
    spin_for(executor, 0.5)
    settle(executor, driver)
    new = log.read_text()[len(text0):]
    assert new.count('invalid sensor sample') == 1
    assert new.count('recovered: invalid_input') == 1
    report('controller inputs', '30 bad samples in a row', 30, 'one log line per episode',
           True, log_lines=new.count('invalid sensor sample'))


def test_no_nonfinite_command_was_ever_sent(rig):
    executor, driver, *_ = rig
    settle(executor, driver)
    assert driver.counter('nonfinite_commands') == 0
    assert driver.commands and all(all_finite(c) and len(c) == 4 for _, c in driver.commands)
    report('controller inputs', 'all of the above', len(driver.commands),
           'commands checked finite', True, commands=len(driver.commands),
           nonfinite=sum(not all_finite(c) for _, c in driver.commands))


def test_controller_log_has_no_traceback(rig):
    _, _, log, _ = rig
    assert 'Traceback' not in log.read_text()
