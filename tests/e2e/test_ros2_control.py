"""The hardware swap against the genuine ros2_control of ROS 2 Jazzy (tests/ros2_control_stack.py
brings it up; tests/genuine.py builds it from ../shared where it is not installed, or skips
loudly): the shipped URDF's mock_components block and config/ros2_control_controllers.yaml as
the genuine controller manager and spawner take them, check-driver against it, the controller
node behind it, and the robot balancing behind it with physics (the sim as its hardware through
the topic-based components).

The controller manager runs its loop at normal priority (thread_priority 0, a shared CI
machine: the stack's README) unless a test says otherwise; it then logs overruns several times
a second on 2 cores, which is part of what the controller meets."""

import json
import re
import subprocess

import numpy as np
import pytest

from cop_balance_msgs_py import CORNER_NAMES, JOINT_NAMES, TOPIC_COMMANDS, TOPIC_JOINT_STATES
from genuine import ROOT, run_ros2
from ros2_control_stack import CONTROLLER_NAMES, GenuineStack

COP_BALANCE = str(ROOT / '.venv' / 'bin' / 'cop-balance')
REACTIVATE = 'ros2 control switch_controllers --activate effort_controller'


def _check_driver(*args):
    return subprocess.run([COP_BALANCE, 'check-driver', *args], capture_output=True, text=True,
                          timeout=180, cwd=ROOT)


def _rows(stdout: str) -> dict:
    return {m.group(2).strip(): m.group(1) for m in
            re.finditer(r'^(PASS|FAIL|WARN)  (.+?)  ', stdout, re.M)}


def test_check_driver_passes_the_genuine_stack_and_the_wrong_length_probe_deactivates():
    # 500 Hz, mock hardware: every row passes (rates from the genuine stamps, samples complete
    # by the controller's rule with the broadcasters stamped before the joint states, the
    # weight from the cells' initial values, frame_ids); the command row with an effort the
    # mock mirrors into its state (its measured efforts are 0: commanding them proves
    # nothing, and the row says so). The wrong-length probe makes the genuine
    # JointGroupEffortController's update fail and the controller manager deactivate it; the
    # re-activation command check-driver prints works as printed.
    with GenuineStack(rate=500.0) as stack:
        assert stack.controllers_state() == {c: 'active' for c in CONTROLLER_NAMES}
        plain = _check_driver('--rate', '500')
        assert plain.returncode == 0, plain.stdout + plain.stderr
        assert _rows(plain.stdout)['measured-effort command applied'] == 'WARN', plain.stdout
        r = _check_driver('--rate', '500', '--probe-effort', '0.5', '--probe-wrong-length')
        why = r.stdout + r.stderr + stack.log()[-3000:]
        assert r.returncode == 0 and '0 failed' in r.stdout, why
        rows = _rows(r.stdout)
        assert set(rows.values()) == {'PASS'}, why
        assert rows['probe-effort command applied'] == 'PASS'
        assert 'nearest joint-state stamp' in r.stdout
        # The genuine broadcasters stamp before the joint states of their update, left outer
        # first, right inner last (what tests/ros2_control_driver.py reproduces).
        row, = [line for line in r.stdout.splitlines() if 'nearest joint-state stamp' in line]
        offsets = {c: int(re.search(rf'{c} ([+-]\d+)', row).group(1)) for c in CORNER_NAMES}
        assert offsets['left_outer'] < offsets['left_inner'] < offsets['right_outer'] < \
            offsets['right_inner'] < 0, row
        assert REACTIVATE in r.stdout
        assert stack.controllers_state()['effort_controller'] == 'inactive', why
        assert 'command size (3) does not match number of interfaces (4)' in stack.log(), why
        # As printed: the genuine ros2 control CLI.
        p = run_ros2(stack.env, *REACTIVATE.split()[1:])
        assert p.returncode == 0, p.stdout + p.stderr
        assert stack.controllers_state()['effort_controller'] == 'active'
        again = _check_driver('--rate', '500', '--probe-effort', '-0.25')
        assert again.returncode == 0, again.stdout + stack.log()[-2000:]


def controller_counts(log) -> dict:
    """The controller's closing line: samples computed, incomplete dropped, stale skipped,
    unmatched cell messages (its last /diagnostics came before its last samples)."""
    found = re.search(r'(\d+) samples; .*dropped incomplete (\d+), skipped stale (\d+), '
                      r'rejected stale stamps (\d+), unmatched cell messages (\d+)',
                      log.read_text())
    assert found, log.read_text()[-2000:]
    keys = ('samples', 'dropped_incomplete', 'skipped_stale_samples', 'rejected_stale_stamps',
            'unmatched_cell_messages')
    return dict(zip(keys, (int(x) for x in found.groups())))


def _series(bag):
    """From a bag: joint-state stamps and efforts, commands (in order), the controller's state
    stamps and their log (receive) times [ns]."""
    from cop_balance_tools.bags.bag import read_decoded
    topics = [TOPIC_JOINT_STATES, TOPIC_COMMANDS, '/cop_balance_controller/state']
    msgs = read_decoded(bag, topics)
    js = [(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
           dict(zip(m.name, m.effort))) for _, m in msgs[TOPIC_JOINT_STATES]]
    commands = [tuple(m.data) for _, m in msgs[TOPIC_COMMANDS]]
    states = [(t, m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)
              for t, m in msgs['/cop_balance_controller/state']]
    return js, commands, states


def _safe_commands(bag) -> int:
    """The zero commands the controller sent entering safe mode, as its last /diagnostics
    in the bag counts them."""
    from cop_balance_tools.bags.bag import read_decoded
    from cop_balance_msgs_py import STATUS_CONTROLLER, TOPIC_DIAGNOSTICS
    counts = [int(v.value) for _, m in read_decoded(bag, [TOPIC_DIAGNOSTICS])[TOPIC_DIAGNOSTICS]
              for status in m.status if status.name == STATUS_CONTROLLER
              for v in status.values if v.key == 'safe_commands']
    assert counts, 'no controller status in the bag'
    return max(counts)


@pytest.mark.parametrize('rate', [500.0])
def test_the_controller_behind_the_genuine_stack_commands_its_samples(tmp_path, rate):
    # `cop-balance run --no-sim --params-file config/hardware.yaml` against the genuine stack
    # (mock hardware): the controller takes the genuine streams, answers (nearly) every
    # complete sample, and its commands reach the hardware's command interface - read back
    # through the effort state mock_components mirrors them into. The figures at 250 / 500 /
    # 1000 Hz beside the imitation are bench/ros2_control.py's (docs/hardware.md).
    with GenuineStack(rate=rate) as stack:
        r = subprocess.run([COP_BALANCE, 'run', '--no-sim', '--params-file',
                            str(ROOT / 'config' / 'hardware.yaml'), '--duration', '5',
                            '--out', str(tmp_path / 'run')], capture_output=True, text=True,
                           timeout=300, cwd=ROOT)
        overruns = stack.overruns()
        why = r.stdout[-3000:] + r.stderr[-3000:] + stack.log()[-2000:]
    assert r.returncode == 0, why
    js, commands, states = _series(tmp_path / 'run' / 'bag')
    counts = controller_counts(tmp_path / 'run' / 'logs' / 'cop_balance_controller.log')
    # Every sample the controller computed is one command and one state (the bag has both),
    # and each entry into safe mode one zero command more (the genuine stack fell silent for
    # 110 ms once on this loaded machine: the controller's own count, on /diagnostics).
    safe = _safe_commands(tmp_path / 'run' / 'bag')
    assert len(states) == counts['samples'] == len(commands) - safe, \
        (len(states), len(commands), safe, counts, why)
    # Complete samples (by the controller's rule, its own count) it did not compute were
    # skipped as stale only: the newest was taken after a late wake-up.
    complete = counts['samples'] + counts['skipped_stale_samples']
    assert counts['samples'] >= 0.95 * complete, (counts, why)
    # The controller manager's updates while the controller ran: a joint state each (its
    # realtime publisher skips one now and then); at least 90 % of them made complete samples
    # (a broadcaster's skipped message leaves one incomplete).
    first, last = states[0][1], states[-1][1]
    updates = sum(first <= t <= last for t, _ in js)
    assert complete >= 0.9 * updates, (counts, updates)
    # The commands reach the hardware: from the first command on, the mirrored effort state
    # of (nearly) every update is one of the commands sent (the newest the effort controller
    # had taken), exactly - the mock copies the doubles.
    sent = set(commands)
    after = [e for t, e in js if t > states[0][1]]
    mirrored = [tuple(e[j] for j in JOINT_NAMES) in sent for e in after]
    assert after and np.mean(mirrored) >= 0.99, (np.mean(mirrored), why)
    print(f'{rate:.0f} Hz: {updates} updates (joint states), {complete} complete samples, '
          f'{counts["samples"]} commanded; overrun warnings {len(overruns)} (missed cycles '
          f'{sum(overruns)})')


def test_the_robot_balances_behind_the_genuine_controller_manager(tmp_path):
    # The sim as the ros2_control hardware (topic-based components; real time, pybullet at
    # 500 Hz) behind the genuine controller manager, its broadcasters and effort controller,
    # and the project's controller behind those: the paper's schedule, scored from the load
    # cells the genuine broadcasters published (the recorded /foot_forces/*). Targets: settle
    # <= 1.0 s, tail mean error <= 0.5 mm, no edge at or below 0.1 N. config/hardware.yaml's
    # ankle_margin 0.6 keeps the edges loaded through the loop's extra delay (measured: min
    # edge 1.3 N; 0.01 N with 0.8).
    with GenuineStack(rate=500.0, hardware='topics', sim_params=['engine:=pybullet']) as stack:
        assert stack.controllers_state() == {c: 'active' for c in CONTROLLER_NAMES}
        r = subprocess.run([COP_BALANCE, 'run', '--no-sim', '--params-file',
                            str(ROOT / 'config' / 'hardware.yaml'), '--duration', '10',
                            '--background-nice', '0', '--out', str(tmp_path / 'run')],
                           capture_output=True, text=True, timeout=300, cwd=ROOT)
        why = '\n'.join([r.stdout[-4000:], r.stderr[-3000:], stack.log()[-2000:],
                         stack.log('sim')[-2000:]])
    assert r.returncode == 0, why
    m = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    assert m['cop_source'].startswith('load cells'), m['cop_source']
    from cop_balance_tools.bags.bag import bag_info
    topics = {t['topic']: t['count'] for t in bag_info(tmp_path / 'run' / 'bag')['topics']}
    # The load cells are the genuine broadcasters' (remapped onto the contract), with their
    # frame_ids; nobody publishes /clock.
    assert all(topics.get(f'/foot_forces/{c}', 0) > 3000 for c in CORNER_NAMES), topics
    assert topics.get('/clock', 0) == 0
    assert not m['fell'] and m['desired_changes'] == 3, why
    for g in [g for g in m['segments'] if g['is_change']]:
        assert g['settling_time_s'] <= 1.0, (g, why)
        assert g['tail_mean_abs_error_mm'] <= 0.5, (g, why)
    assert not m['edge_lifted'], (m['min_edge_force_N'], m['min_edge'], why)
    print(f"behind the genuine controller manager: settle "
          f"{[round(g['settling_time_s'], 3) for g in m['segments'] if g['is_change']]} s, "
          f"tail {m['max_tail_mean_abs_error_mm']:.4f} mm, min edge "
          f"{m['min_edge_force_N']:.2f} N, {m.get('realtime')}")
