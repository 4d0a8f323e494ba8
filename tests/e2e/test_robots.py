"""Robot descriptions as the single source: generation from dimension files, what is derived,
the errors for unusable descriptions, the grep for old constants, other robots end to end and
two robots in namespaces on one network."""

import json
import math
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest

from cop_balance_controller.model import BipedModel, configuration
from cop_balance_msgs_py import CORNER_NAMES, JOINT_OFFSET, JOINT_SIGN
from cop_balance_msgs_py.description import DescriptionError, load, load_file
from cop_balance_sim.backend import PybulletBackend, SimConfig
from cop_balance_tools.robot_tools.urdf_writer import urdf_from_file

from doc_pages import run_documented
from robots import ROBOT, UPRIGHT, UPRIGHT_URDF, URDF

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / 'config' / 'robots'
COP_BALANCE = str(ROOT / '.venv' / 'bin' / 'cop-balance')
#: dimension file -> the URDF written from it (shipped defaults and config/robots).
GENERATED = {ROBOTS / 'cop_biped.yaml': Path(URDF),
             ROBOTS / 'cop_upright.yaml': Path(UPRIGHT_URDF),
             ROBOTS / 'heavy_biped.yaml': ROBOTS / 'heavy_biped.urdf',
             ROBOTS / 'servo_biped.yaml': ROBOTS / 'servo_biped.urdf',
             ROBOTS / 'section5_open.yaml': ROBOTS / 'section5_open.urdf',
             ROBOTS / 'section5_parallel.yaml': ROBOTS / 'section5_parallel.urdf'}


@pytest.mark.parametrize('dims', list(GENERATED), ids=lambda p: p.stem)
def test_shipped_urdfs_are_written_from_their_dimension_files(dims):
    assert urdf_from_file(dims) == GENERATED[dims].read_text()


def test_robot_urdf_command_reproduces_the_shipped_simulation(tmp_path):
    # docs/robots.md's command on the paper's dimension file; then 1 s of the closed loop (the core
    # on pybullet, a step of P_d at 0.2 s) on the written and on the shipped URDF.
    out = tmp_path / 'robot.urdf'
    subprocess.run([COP_BALANCE, 'robot', 'urdf', str(ROBOTS / 'cop_biped.yaml'), '-o',
                    str(out)], check=True, capture_output=True, cwd=ROOT)
    from robots import controller_params
    from cop_balance_controller.cop_feedback import CopBalanceController

    def run(robot):
        b = PybulletBackend(SimConfig(), robot)
        c = CopBalanceController(controller_params())
        o, log = b.observe(), []
        for k in range(1000):
            r = c.step(0.001, o.q, o.q_dot, o.F, 0.03 if k >= 200 else 0.0)
            o = b.step(r.tau)
            log.append(o.q + o.F)
        b.close()
        return np.array(log)
    np.testing.assert_array_equal(run(load_file(out)), run(ROBOT))


def test_robot_urdf_command_names_the_renamed_key_of_an_old_dimension_file(tmp_path):
    # A dimension file of the earlier format (`model: double_support`) through the documented
    # command: one error line that says which key to use, exit code 1, nothing written.
    old = tmp_path / 'old.yaml'
    old.write_text((ROBOTS / 'cop_biped.yaml').read_text().replace('plant:', 'model:'))
    r = subprocess.run([COP_BALANCE, 'robot', 'urdf', str(old), '-o', str(tmp_path / 'x.urdf')],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 1 and not (tmp_path / 'x.urdf').exists(), r.stdout + r.stderr
    assert r.stderr.strip() == ("error: robot dimensions: unknown keys ['model'] (renamed: use "
                                "'plant' instead of 'model')"), r.stderr


def test_derived_geometry_of_the_shipped_robot():
    # Section 4: x_f = l_B + L sin(theta_A0); the signs and offsets of the contract's mapping
    # theta = sign * q + offset; the posture the description starts in is theta_A0 at both
    # ankles (the model's configuration at phi = 0).
    r = ROBOT
    assert r.x_f == pytest.approx(r.l_B + r.L * math.sin(r.theta_A0), abs=1e-12)
    assert r.joint_sign == JOINT_SIGN
    np.testing.assert_allclose(r.joint_offset, JOINT_OFFSET, atol=1e-12)
    theta0 = np.asarray(JOINT_SIGN) * np.asarray(r.initial_q) + np.asarray(JOINT_OFFSET)
    np.testing.assert_allclose(theta0, configuration(BipedModel.from_description(r), 0.0),
                               atol=1e-9)
    assert r.hip_height == pytest.approx(r.L * math.cos(r.theta_A0), abs=1e-12)
    assert UPRIGHT.I == pytest.approx(UPRIGHT.M * UPRIGHT.L ** 2 + 0.06 * UPRIGHT.M / 4.5)


def test_flipped_axis_changes_the_sign_not_the_posture():
    # The right hip turning about -y: the same physical posture has the opposite q, and the
    # derived sign maps it to the same paper angle.
    text = Path(URDF).read_text()
    a = ROBOT.theta_A0
    flipped = re.sub(r'(<joint name="right_hip".*?<axis xyz=")0 1 0', r'\g<1>0 -1 0', text,
                     flags=re.S)
    flipped = flipped.replace(
        f'<joint name="right_hip">\n      <command_interface name="effort"><param name="min">'
        f'-20</param><param name="max">20</param></command_interface>\n      <state_interface '
        f'name="position"><param name="initial_value">{a:g}',
        f'<joint name="right_hip">\n      <command_interface name="effort"><param name="min">'
        f'-20</param><param name="max">20</param></command_interface>\n      <state_interface '
        f'name="position"><param name="initial_value">{-a:g}')
    r = load(flipped)
    assert r.joint_sign[1] == -JOINT_SIGN[1]
    assert r.initial_q[1] == pytest.approx(-ROBOT.initial_q[1])
    assert r.joint_sign[1] * r.initial_q[1] + r.joint_offset[1] == \
        pytest.approx(ROBOT.joint_sign[1] * ROBOT.initial_q[1] + ROBOT.joint_offset[1])
    assert r.x_f == pytest.approx(ROBOT.x_f)


def _broken(old, new, count=1):
    text = Path(URDF).read_text()
    assert text.count(old) >= count, old
    return text.replace(old, new, count)


BAD = {
    'missing joint': (lambda: re.sub(r'<joint name="left_ankle" type.*?</joint>', '',
                                     Path(URDF).read_text(), flags=re.S),
                      "links ['left_foot'] are attached by no joint"),
    'missing foot link': (lambda: re.sub(r'<link name="left_foot">.*?</link>', '',
                                         Path(URDF).read_text(), flags=re.S),
                          'foot link left_foot missing'),
    'axis': (lambda: _broken('<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>'),
             'axis 1 0 0 is not the sagittal axis'),
    'mass': (lambda: _broken('<mass value="2.5"/>', '<mass value="0"/>'),
             'link pelvis: mass 0 kg must be > 0'),
    'inertia': (lambda: _broken('iyy="0.009633333333"', 'iyy="-0.001"'),
                'inertia iyy -0.001 kg m^2 must be > 0'),
    'hips not level': (lambda: _broken('<origin xyz="0.08 0 0"/>', '<origin xyz="0.08 0 0.01"/>'),
                       'hips not level'),
    'feet not flat': (lambda: _broken('<param name="initial_value">0.05</param>',
                                      '<param name="initial_value">0.08</param>'),
                      'feet not flat'),
    'load cells': (lambda: _broken('<param name="x">-0.03</param>',
                                   '<param name="x">0.03</param>'),
                   'right foot load cells: spacing 0 m must be > 0'),
}


@pytest.mark.parametrize('case', list(BAD))
def test_unusable_description_is_named(case):
    make, message = BAD[case]
    with pytest.raises(DescriptionError, match=re.escape(message)):
        load(make(), 'double_support')


def test_controller_does_not_start_on_a_bad_description(tmp_path):
    # The node gets the description as ros2_control's controllers do (a parameter); it exits
    # with code 2 and one line naming the problem.
    import yaml
    params = tmp_path / 'p.yaml'
    params.write_text(yaml.safe_dump({'cop_balance_controller': {'ros__parameters': {
        'robot_description': BAD['hips not level'][0]()}}}))
    p = subprocess.run([sys.executable, '-m', 'cop_balance_controller.controller_node',
                        '--ros-args', '--params-file', str(params)], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 2
    assert 'error: hips not level' in p.stderr


def _behind_robot_state_publisher(ros, urdf, *args, until_exit=True):
    """The hardware path: the controller process gets the description from the driver's
    /robot_description (latched, as robot_state_publisher offers it). Returns (exit code,
    stdout, stderr, {kp, kd, kf as the node's parameter service answered}); with
    ``until_exit`` False the node is asked for its gains once it logs its closed-loop poles,
    then stopped with Ctrl-C."""
    import signal
    import time
    from rcl_interfaces.srv import GetParameters
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    import rclpy
    node = rclpy.create_node('fake_robot_state_publisher')
    pub = node.create_publisher(String, '/robot_description', QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    pub.publish(String(data=urdf.read_text()))
    client = node.create_client(GetParameters, '/cop_balance_controller/get_parameters')
    ros.add_node(node)
    out_log, err_log = tempfile.TemporaryFile('w+'), tempfile.TemporaryFile('w+')
    gains = {}

    def read(f) -> str:
        f.seek(0)
        return f.read()
    proc = subprocess.Popen([str(ROOT / '.venv' / 'bin' / 'controller_node'), '--ros-args',
                             '-p', 'use_sim_time:=false', *args], stdout=out_log,
                            stderr=err_log, text=True)
    try:
        deadline = time.monotonic() + 60.0
        while proc.poll() is None and time.monotonic() < deadline:
            ros.spin_once(timeout_sec=0.05)
            if not until_exit and 'closed-loop poles' in read(err_log):   # rclpy logs there
                # What `ros2 param get /cop_balance_controller kp` asks the node.
                assert client.wait_for_service(timeout_sec=30)
                future = client.call_async(GetParameters.Request(names=['kp', 'kd', 'kf']))
                while not future.done() and time.monotonic() < deadline:
                    ros.spin_once(timeout_sec=0.05)
                gains = dict(zip(('kp', 'kd', 'kf'),
                                 (v.double_value for v in future.result().values)))
                proc.send_signal(signal.SIGINT)
                break
        proc.wait(timeout=30)
        out, err = read(out_log), read(err_log)
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_client(client)
        node.destroy_node()
    return proc.returncode, out, err, gains


def test_controller_refuses_unstable_gains_for_a_described_robot_in_one_line(ros, tmp_path):
    """Another robot's description, for which the gains a parameter file sets explicitly (the
    paper robot's) are unstable: the node exits with code 2 and the one line that says so -
    no traceback, and not rclpy's FATAL callback exception with the code's location around
    it."""
    f = tmp_path / 'paper_gains.yaml'
    f.write_text('cop_balance_controller:\n  ros__parameters:\n'
                 '    kp: 81.89\n    kd: 14.59\n    kf: 787.5\n')
    code, out, err, _ = _behind_robot_state_publisher(
        ros, ROBOTS / 'heavy_biped.urdf', '--params-file',
        str(ROOT / 'config' / 'cop_balance.yaml'), '--params-file', str(f))
    assert code == 2, out + err
    for noise in ('Traceback', 'FATAL', 'Error occurred at', 'Exception in'):
        assert noise not in err + out, err
    said = [line for line in (out + err).splitlines() if 'unstable' in line]
    assert len(said) == 1 and said[0].startswith('error: gains kp=81.89 kd=14.59 kf=787.5 '
                                                 'make the linearized loop unstable'), err


@pytest.mark.parametrize('files', [(), ('config/cop_balance.yaml',)],
                         ids=['no_file', 'shipped_file'])
def test_controller_designs_the_gains_of_a_described_robot_the_parameters_leave_unset(
        ros, files):
    """No parameter sets K_p, K_d, K_f - none at all, or only the shipped
    config/cop_balance.yaml, which a hardware run always loads: the controller designs them
    from the description it gets, as `cop-balance run --robot` does (the plant's triple-pole
    rule), logs them with the loop's poles and margins, its parameter service answers with
    them (what `ros2 param get` shows), and it runs; Ctrl-C ends it with code 0."""
    from cop_balance_controller.plants import PLANTS
    from cop_balance_msgs_py.description import load_file
    robot = load_file(ROBOTS / 'heavy_biped.urdf')
    plant = PLANTS[robot.plant]
    expected = [float(f'{k:.6g}') for k in plant.design(robot, plant.default_pole(robot))]
    args = [a for f in files for a in ('--params-file', str(ROOT / f))]
    code, out, err, gains = _behind_robot_state_publisher(ros, ROBOTS / 'heavy_biped.urdf',
                                                          *args, until_exit=False)
    assert code == 0, out + err
    out = err                                 # rclpy's log lines
    said = re.search(r'designed for heavy_biped from its description, a triple pole at '
                     r'-([\d.]+) 1/s .*: kp=([\d.]+) kd=([\d.]+) kf=([\d.]+)', out)
    assert said, out
    assert float(said.group(1)) == pytest.approx(plant.default_pole(robot), rel=1e-3)
    assert [float(x) for x in said.groups()[1:]] == pytest.approx(expected, rel=1e-6)
    assert [gains[k] for k in ('kp', 'kd', 'kf')] == pytest.approx(expected, rel=1e-9)
    # The loop check ran on them (poles and margins logged), stable.
    poles = re.search(r'kp=[\d.]+ kd=[\d.]+ kf=[\d.]+: closed-loop poles (.*) at phi', out)
    assert poles and 'phase margin' in out and 'delay margin' in out, out
    assert all(float(re.match(r'(-?[\d.]+)', z.strip()).group(1)) < 0
               for z in poles.group(1).split(', ')), poles.group(1)
    assert 'Traceback' not in err + out, err


def test_no_robot_dimension_outside_the_descriptions():
    # The shipped robots' numbers (x_f, L, l_B, the weights, the upright I and M) may appear
    # only in the URDFs and the dimension files.
    pattern = re.compile(r'0\.0969929|0\.096993|49\.05\b|(?<![\d.])0\.34(?![\d])|0\.465\b|'
                         r'(?<![\d.])4\.5 kg|l_B = 0\.08|x_f = 0\.09')
    files = [p for d in ('cop_balance_controller', 'cop_balance_sim', 'cop_balance_msgs_py',
                         'cop_balance_tools', 'tests', 'bench') for p in (ROOT / d).rglob('*.py')
             if 'build' not in p.parts and p.name != 'test_robots.py']
    files += [p for p in (ROOT / 'config').glob('*.yaml')]
    hits = [f'{p.relative_to(ROOT)}:{n}: {line.strip()}' for p in files
            for n, line in enumerate(p.read_text().splitlines(), 1) if pattern.search(line)]
    assert not hits, '\n'.join(hits)


def _run(*args, timeout=600):
    return subprocess.run([COP_BALANCE, *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=timeout)


def test_run_against_a_driver_of_another_robot_designs_its_gains(tmp_path):
    """docs/hardware.md's `cop-balance run --no-sim` against a real-time driver that offers
    another robot's description on /robot_description (the sim in real time as a driver runs,
    with the 25 kg heavy biped): no file of the user's sets gains, so the controller designs
    them for that robot, logs them with the loop's poles and margins, and balances it. (With
    the paper robot's gains in config/cop_balance.yaml it refused: 'pole 1.984+3.439j'.)"""
    import signal
    robot = load_file(ROBOTS / 'heavy_biped.urdf')
    driver = subprocess.Popen(
        [str(ROOT / '.venv' / 'bin' / 'sim_node'), '--ros-args', '--params-file',
         str(ROOT / 'config' / 'cop_balance.yaml'), '--params-file',
         str(ROOT / 'config' / 'realtime.yaml'), '-p',
         f'robot_description_file:={ROBOTS / "heavy_biped.urdf"}'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    try:
        r = _run('run', '--no-sim', '--duration', '4', '--out', str(tmp_path / 'run'),
                 timeout=300)
    finally:
        driver.send_signal(signal.SIGINT)
        sim_out, _ = driver.communicate(timeout=60)
    log = (tmp_path / 'run' / 'logs' / 'cop_balance_controller.log').read_text()
    why = '\n'.join([r.stdout, r.stderr, log, sim_out[-3000:]])
    assert r.returncode == 0, why
    assert 'designed for heavy_biped from its description' in log, why
    assert re.search(r'closed-loop poles -[\d.]+[+-][\d.]+j.* phase margin', log), why
    m = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    assert m['robot'] == 'heavy_biped' and not m['fell'], why
    # The recorded load cells carry the heavy robot's weight (its description's 25 kg).
    assert m['total_force_at_rest_N'] == pytest.approx(robot.weight, rel=0.01), why
    # Its first step of P_d (+40 mm at 0.5 s) settles within the paper's 1 s, scaled by
    # sqrt(L / L_paper) as for the heavy biped's own run below.
    first = [g for g in m['segments'] if g['is_change']][0]
    assert first['settling_time_s'] <= 1.0 * math.sqrt(robot.L / ROBOT.L), (first, why)


def test_another_robot_meets_its_scaled_targets():
    # docs/robots.md's block: the servo biped written from its dimensions and checked, then the
    # heavy biped through the four nodes from its description alone, gains designed and
    # schedule scaled by `run --robot`. Targets: the paper's, settling scaled by
    # sqrt(L / L_paper). (The servo biped runs in the two-robot test below.)
    outputs = run_documented('--out out/heavy_biped')
    name = 'heavy_biped'
    robot = load_file(ROBOTS / f'{name}.urdf')
    text = ''.join(outputs.values())
    assert f'gains designed for {name}' in text and f'schedule for {name}' in text
    m = json.loads((ROOT / 'out' / name / 'metrics.json').read_text())
    assert m['robot'] == name and m['desired_changes'] == 3 and not m['fell']
    assert m['max_settling_time_s'] <= 1.0 * math.sqrt(robot.L / ROBOT.L)
    assert m['max_tail_mean_abs_error_mm'] <= 0.5
    assert m['total_force_at_rest_N'] == pytest.approx(robot.weight, rel=0.01)
    assert load_file(ROOT / 'out' / 'servo_biped.urdf').name == 'servo_biped'


def test_a_second_system_in_one_namespace_is_refused_before_its_controller_starts(tmp_path):
    # A controller started by hand (as `ros2 run` starts one) in this domain and namespace:
    # `run` refuses before its own controller is up (it would answer the other system's
    # samples; two runs in one domain mixed their streams and ended in "no /robot_description
    # recorded"), names what it found and how to keep two systems apart.
    import os
    import signal
    from cop_balance_tools.runs.launcher import ros_environment
    other = subprocess.Popen([str(ROOT / '.venv' / 'bin' / 'controller_node'), '--ros-args',
                              '--params-file', 'config/cop_balance.yaml'], cwd=ROOT,
                             env=ros_environment(os.environ), stderr=subprocess.PIPE, text=True)
    try:
        # Its node is up once it says what it waits for (the sim's description).
        assert 'waiting for the robot description' in other.stderr.readline()
        p = subprocess.run([COP_BALANCE, 'run', '--duration', '1', '--quiet', '--out',
                            str(tmp_path / 'run')], cwd=ROOT, capture_output=True, text=True,
                           timeout=120)
        assert p.returncode == 1, p.stdout + p.stderr
        assert 'another cop_balance system is up' in p.stderr, p.stderr
        assert 'namespace /: the graph shows 1 cop_balance_controller this run did not ' \
            'start' in p.stderr and '--namespace' in p.stderr, p.stderr
        assert not (tmp_path / 'run' / 'logs' / 'cop_balance_controller.log').exists()
        assert not (tmp_path / 'run' / 'logs' / 'cop_balance_sim.log').exists()
    finally:
        other.send_signal(signal.SIGINT)
        assert other.wait(timeout=30) == 0


def test_a_second_run_into_the_same_folder_is_refused_and_the_first_is_unharmed(tmp_path):
    # Two runs in their own namespaces but one output folder (both without --out write
    # out/run/): the second wrote into the first's logs and bag, and the first ended after
    # 60 s in "timed out waiting for controller, trajectory, recorder and markers" with an
    # empty bag. The first run holds OUT; the second is refused at once, naming the folder and
    # the first run; the first completes its bag.
    out = tmp_path / 'run'
    first = subprocess.Popen([COP_BALANCE, 'run', '--namespace', 'r1', '--duration', '2',
                              '--quiet', '--out', str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
    try:
        lock = out / '.cop_balance_run.lock'
        deadline = time.monotonic() + 60
        while not (lock.exists() and lock.read_text()) and time.monotonic() < deadline:
            time.sleep(0.05)                 # it holds OUT once it has said who it is
        t0 = time.monotonic()
        second = subprocess.run([COP_BALANCE, 'run', '--namespace', 'r2', '--duration', '2',
                                 '--quiet', '--out', str(out)], cwd=ROOT, capture_output=True,
                                text=True, timeout=120)
        refused_in = time.monotonic() - t0
        first_out, _ = first.communicate(timeout=300)
    finally:
        if first.poll() is None:
            first.kill()
    assert second.returncode == 1, second.stdout + second.stderr
    said = second.stderr.strip().splitlines()[-1]
    assert said.startswith(f'error: {out} is being written by another run (pid {first.pid}, ') \
        and '--namespace r1' in said and '--out' in said, second.stderr
    assert refused_in < 10.0, refused_in          # at once: CLI start-up, no node started
    assert first.returncode == 0, first_out
    m = json.loads((out / 'metrics.json').read_text())
    assert m['samples'] == 2001 and not m['fell'], first_out     # 2 s at 1 kHz, complete
    # The logs are the first run's only (r1's namespaced parameter files).
    assert all('/r1/' in f.read_text() for f in (out / 'logs').glob('ns_*_cop_balance.yaml'))


def test_two_robots_in_namespaces_on_one_network():
    # docs/robots.md's block: two complete runs at once in one ROS domain, the paper's robot
    # and the servo biped on its scaled schedule; each bag holds only its namespace's topics,
    # with its own robot's joint states and weight. The recorders run at the loops' priority
    # (--background-nice 0): two lockstep loops take both cores, and a recorder at nice 10
    # behind them fell more than the history depth behind (a CI bag held 3692 of 4001 joint
    # states).
    import tempfile
    from cop_balance_tools.bags.bag import bag_info, read_decoded
    temp = Path(tempfile.gettempdir())
    temp_before = set(temp.glob('cop_balance_ns_*'))
    outs = run_documented('--namespace /robot1 --out out/robot1')
    outs = {'/robot1': ''.join(outs.values()), '/robot2': ''.join(outs.values())}
    tmp_path = ROOT / 'out'
    servo = load_file(ROBOTS / 'servo_biped.urdf')
    # The parameter files with their sections moved into the namespace are in the run's
    # logs, not left in temporary directories.
    assert set(temp.glob('cop_balance_ns_*')) == temp_before
    moved = list((tmp_path / 'robot1' / 'logs').glob('ns_*_cop_balance.yaml'))
    assert len(moved) == 1 and '/robot1/cop_balance_controller' in moved[0].read_text()
    for ns, out, robot in (('/robot1', 'robot1', ROBOT), ('/robot2', 'robot2', servo)):
        info = bag_info(tmp_path / out / 'bag')
        topics = {t['topic']: t['count'] for t in info['topics']}
        assert all(t.startswith(ns + '/') for t in topics), topics
        m = json.loads((tmp_path / out / 'metrics.json').read_text())
        n = m['samples']      # 10001: the paper scenario's 10 s at 1 kHz
        assert n == 10001
        # A lockstep sim that waited resend_period for a command sends the
        # pending sample again (two loops share 2 cores: it happens), which the bag holds too.
        resent = int(re.search(r'(\d+) samples resent',
                               (tmp_path / out / 'logs' / 'cop_balance_sim.log').read_text())[1])
        js = f'{ns}/joint_states'
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                  for _, m in read_decoded(tmp_path / out / 'bag', [js])[js]]
        recorder_log = (tmp_path / out / 'logs' / 'cop_balance_recorder.log').read_text()
        assert len(set(stamps)) == n and len(stamps) == n + resent, \
            (len(stamps), resent, outs[ns], recorder_log)
        assert topics[f'{ns}/robot_description'] == 1
        # Every sample's controller outputs are in the bag (the controller computes each
        # sample once and rejects a resent one; replay-check needs all of them): the run's
        # output and the recorder's log say why not.
        logs = tmp_path / out / 'logs'
        why = outs[ns] + (logs / 'cop_balance_recorder.log').read_text()[-3000:]
        for t in ('cop_balance_controller/state', 'effort_controller/commands', 'cop/measured'):
            assert topics[f'{ns}/{t}'] == n, (t, topics[f'{ns}/{t}'], why)
        for c in CORNER_NAMES:
            assert topics[f'{ns}/foot_forces/{c}'] == len(stamps), (c, why)
        assert m['robot'] == robot.name and not m['fell']
        assert m['total_force_at_rest_N'] == pytest.approx(robot.weight, rel=0.01)
        assert m['max_settling_time_s'] <= 1.0 * math.sqrt(robot.L / ROBOT.L)
        assert m['max_tail_mean_abs_error_mm'] <= 0.5
    # Each ran its own schedule: the paper's +/-0.04 m, the servo biped's scaled to its
    # support polygon, +/-0.315 (x_f + l_f) (docs/robots.md).
    for out, robot, P in (('robot1', ROBOT, 0.04),
                          ('robot2', servo, 0.315 * (servo.x_f + servo.l_f))):
        m = json.loads((tmp_path / out / 'metrics.json').read_text())
        assert m['desired_changes'] == 3
        assert sorted({round(abs(g['P_d']), 6) for g in m['segments']} - {0.0}) == \
            [pytest.approx(P, abs=1e-6)], (out, m['segments'])
    # replay-check reads the namespaced bag and its description; the gains designed for the
    # robot are in the run's robot_params.yaml.
    p = _run('replay-check', str(tmp_path / 'robot2' / 'bag'), '--params-file',
             str(tmp_path / 'robot2' / 'robot_params.yaml'))
    assert p.returncode == 0, p.stdout + p.stderr


COUNTER = """
import json, signal, sys, time
import rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from geometry_msgs.msg import PointStamped
rclpy.init()
node = Node('counter', namespace='/r4')
n = [0]
# KEEP_ALL (as tests/count_subscriber.py): a KEEP_LAST 5000 reader that falls behind a --rate 5
# replay overwrites what it has not taken yet (9204 of 10001 on a loaded machine) - the
# reader's own history, not a message play lost; KEEP_ALL makes play's writer wait instead.
node.create_subscription(PointStamped, 'cop/measured', lambda m: n.__setitem__(0, n[0] + 1),
                         QoSProfile(history=HistoryPolicy.KEEP_ALL,
                                    reliability=ReliabilityPolicy.RELIABLE), raw=True)
print('ready', flush=True)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end and n[0] < int(sys.argv[2]):
    rclpy.spin_once(node, timeout_sec=0.05)
print(json.dumps(n[0]), flush=True)
"""


def test_namespaced_names_for_check_driver_param_and_play(tmp_path):
    # A sim in /r3 (real time, streaming at once, as hardware): check-driver and param find it
    # by its namespaced names. play republishes the sample bag's robot topics into /r4.
    # The real-time preset's sections moved into /r3 (as run --namespace moves them).
    from cop_balance_tools.runs.launcher import in_namespace, ros_environment
    env = ros_environment()
    preset = in_namespace(ROOT / 'config' / 'realtime.yaml', '/r3', tmp_path)
    sim = subprocess.Popen([sys.executable, '-m', 'cop_balance_sim.sim_node', '--ros-args',
                            '-r', '__ns:=/r3', '--params-file', str(preset), '-p',
                            'min_subscribers:=0'], env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.STDOUT)
    try:
        p = _run('check-driver', '--namespace', '/r3', '--duration', '1', timeout=120)
        assert 'topic /r3/joint_states' in p.stdout, p.stdout + p.stderr
        assert p.returncode == 0, p.stdout + p.stderr
        p = _run('param', 'get', '/r3/cop_balance_sim', 'rate_hz', timeout=60)
        assert p.returncode == 0 and p.stdout.strip() == '1000.0', p.stdout + p.stderr
        assert sim.poll() is None
    finally:
        sim.terminate()
        sim.wait(timeout=30)
    counter = subprocess.Popen([sys.executable, '-c', COUNTER, '90', '10001'], env=env,
                               stdout=subprocess.PIPE, text=True)
    try:
        assert counter.stdout.readline().strip() == 'ready'
        p = _run('play', str(ROOT / 'bags' / 'paper_fx0'), '--rate', '5', '--namespace', '/r4',
                 '--topics', '/cop/measured', '--wait-subscribers', '1', timeout=120)
        assert p.returncode == 0, p.stdout + p.stderr
    finally:
        out = counter.communicate(timeout=120)[0].strip().splitlines()
    assert int(out[-1]) == 10001
