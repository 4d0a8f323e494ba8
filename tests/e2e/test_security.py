"""Who may command the robot: SROS2 (runs/security.py), in a venv of its own with Fast DDS built
with DDS-Security (tests/genuine.py's secure_venv, from ../shared/ros2-security; skipped loudly
where it cannot be had).

The rogue commander (tests/rogue_commander.py: zero efforts at 500 Hz on the command topic):
(a) in an unsecured run it takes over (the controller names it, the robot is pushed off its
CoP); (b) with an enclave of the run's keystore whose policy does not allow the command topic
its writer is refused; (c) with a certificate of another CA it is never let in. In (b) and (c)
the secured run meets the paper's targets, the robot does not fall, the controller's
other-commander diagnostic stays quiet, and the bag is complete. A secured ``cop-balance param``
get and set reach the controller, unsecured ones do not. The policy the keystore gets is the
graph of an unsecured run."""

import json
from pathlib import Path
import re
import signal
import subprocess
import sys

import pytest

from genuine import other_venv_env, ROOT, secure_venv

ROGUE = Path(__file__).resolve().parents[1] / 'rogue_commander.py'


@pytest.fixture(scope='module')
def venv():
    return secure_venv()


def _env(**extra):
    """The environment of a process in the secured venv (genuine.other_venv_env), unsecured
    unless ``extra`` secures it."""
    from cop_balance_tools.runs.launcher import ros_environment
    env = ros_environment(other_venv_env())
    for k in [k for k in env if k.startswith('ROS_SECURITY')]:
        del env[k]
    env.update(extra)
    return env


def _secured(keystore, enclave):
    return {'ROS_SECURITY_KEYSTORE': str(keystore), 'ROS_SECURITY_ENABLE': 'true',
            'ROS_SECURITY_STRATEGY': 'Enforce', 'ROS_SECURITY_ENCLAVE_OVERRIDE': enclave}


def _rogue(python, env):
    p = subprocess.Popen([str(python), str(ROGUE)], env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    said = []
    for line in p.stdout:                    # rcl's security lines come first
        said.append(line)
        if line.strip() == 'ready':
            return p
    p.kill()
    p.wait()
    raise AssertionError('the rogue did not start: ' + ''.join(said))


def _stop(p) -> str:
    """SIGINT, its closing line; killed (never left running) when it does not end."""
    p.send_signal(signal.SIGINT)
    try:
        return p.communicate(timeout=60)[0]
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def _keystore_api(venv, code: str, *args) -> None:
    """sros2's API in the secured venv (the main venv has no sros2)."""
    p = subprocess.run([str(venv / 'bin' / 'python'), '-c', code, *map(str, args)],
                       env=_env(AMENT_PREFIX_PATH=str(venv)), capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr


ROGUE_POLICY = '''<?xml version="1.0" encoding="UTF-8"?>
<policy version="0.2.0"><enclaves><enclave path="/cop_balance/rogue"><profiles>
<profile ns="/" node="rogue_commander">
<topics publish="ALLOW"><topic>rosout</topic><topic>/rogue/chatter</topic></topics>
<topics publish="ALLOW" subscribe="ALLOW"><topic>/parameter_events</topic></topics>
<topics subscribe="ALLOW"><topic>/effort_controller/commands</topic></topics>
<services reply="ALLOW" request="ALLOW"><service>~/describe_parameters</service>
<service>~/get_parameter_types</service><service>~/get_parameters</service>
<service>~/list_parameters</service><service>~/set_parameters</service>
<service>~/set_parameters_atomically</service><service>~/get_type_description</service>
</services></profile></profiles></enclave></enclaves></policy>
'''

ENCLAVE = '''
import sys, pathlib
from sros2 import keystore as ks
store, name = pathlib.Path(sys.argv[1]), sys.argv[2]
if not ks.is_valid_keystore(store):
    store.mkdir(parents=True, exist_ok=True)
    ks.create_keystore(store)
if name not in ks.get_enclaves(store):
    ks.create_enclave(store, name)
if len(sys.argv) > 3:
    ks.create_permission(store, name, pathlib.Path(sys.argv[3]))
'''


def _run(venv, keystore, out, duration='10', extra=()):
    cmd = [str(venv / 'bin' / 'cop-balance'), 'run', '--duration', duration, '--quiet', '--out',
           str(out), *extra] + (['--secure', str(keystore)] if keystore else [])
    return subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True,
                          timeout=600)


def _targets(out: Path, why: str) -> dict:
    m = json.loads((out / 'metrics.json').read_text())
    assert not m['fell'] and m['desired_changes'] == 3, why
    assert m['max_settling_time_s'] <= 1.0 and m['max_tail_mean_abs_error_mm'] <= 0.5, why
    assert m['samples'] == 10001, (m['samples'], why)          # the bag is complete
    return m


def test_the_keystores_policy_is_the_graph_of_a_run(ros, tmp_path):
    """Every publisher and subscription each node of an unsecured run shows in the graph is
    allowed by its enclave's policy (runs/security.endpoints), so a secured run loses no
    endpoint; and the controller alone may publish the commands, the sim alone the streams."""
    import rclpy
    from cop_balance_msgs_py import SENSOR_TOPICS, TOPIC_COMMANDS
    from cop_balance_tools.runs.security import endpoints
    run = subprocess.Popen([str(ROOT / '.venv' / 'bin' / 'cop-balance'), 'run', '--duration',
                            '3', '--quiet', '--out', str(tmp_path / 'run')], cwd=ROOT,
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    node = rclpy.create_node('policy_probe')
    seen = {}
    try:
        while run.poll() is None:
            ros.spin_once(timeout_sec=0.1)
            for name, ns in node.get_node_names_and_namespaces():
                if not name.startswith(('cop_balance_', '_cop_balance_')):
                    continue
                pubs = {t for t, _ in node.get_publisher_names_and_types_by_node(name, ns)}
                subs = {t for t, _ in node.get_subscriber_names_and_types_by_node(name, ns)}
                old = seen.setdefault(name, (set(), set()))
                old[0].update(pubs)
                old[1].update(subs)
    finally:
        out = run.communicate(timeout=120)[0]
        node.destroy_node()
    assert run.returncode == 0, out[-3000:]
    table = endpoints()
    owner = {n: node for node, e in table.items() for n in e['nodes']}
    for name, (pubs, subs) in seen.items():
        assert name in owner, f'{name} has no enclave in the policy'
        e = table[owner[name]]
        allowed = {'/rosout' if t == 'rosout' else t for t in e['publish']}
        assert pubs <= allowed, (name, sorted(pubs - allowed))
        if '*' not in e['subscribe']:
            assert subs <= set(e['subscribe']), (name, sorted(subs - set(e['subscribe'])))
    assert {n for n, e in table.items() if TOPIC_COMMANDS in e['publish']} == \
        {'cop_balance_controller'}
    assert {n for n, e in table.items() if set(SENSOR_TOPICS) & set(e['publish'])} == \
        {'cop_balance_sim'}


def test_a_rogue_commander_takes_over_an_unsecured_run(tmp_path):
    # (a) No security: the rogue's zero efforts reach the sim beside the controller's; the
    # controller names it (other_commander, ERROR) and the robot does not hold the schedule.
    rogue = _rogue(sys.executable, _env())
    try:
        r = _run(ROOT / '.venv', None, tmp_path / 'run')
    finally:
        said = _stop(rogue)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    log = (tmp_path / 'run' / 'logs' / 'cop_balance_controller.log').read_text()
    # (Named, or not yet where the graph had not named its node at the first look.)
    assert 'another publisher on /effort_controller/commands' in log, log[-2000:]
    m = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    assert m['fell'] or m['max_tail_mean_abs_error_mm'] > 0.5 or \
        m['max_settling_time_s'] > 1.0, m
    assert re.search(r'matched at most [1-9]', said), said


@pytest.mark.parametrize('case', ['policy_without_the_command_topic', 'another_ca'])
def test_a_secured_run_keeps_the_rogue_out(venv, tmp_path, case):
    keystore = tmp_path / 'keystore'
    out = tmp_path / 'run'
    # The run's keystore first (its own --secure creates it; here before the rogue's enclave).
    r = _run(venv, keystore, tmp_path / 'warmup', duration='1')
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    if case == 'policy_without_the_command_topic':
        policy = tmp_path / 'rogue.policy.xml'
        policy.write_text(ROGUE_POLICY)
        _keystore_api(venv, ENCLAVE, keystore, '/cop_balance/rogue', policy)
        rogue_env = _secured(keystore, '/cop_balance/rogue')
    else:
        other = tmp_path / 'other_keystore'      # another CA; create_enclave: any topic
        _keystore_api(venv, ENCLAVE, other, '/cop_balance/rogue')
        rogue_env = _secured(other, '/cop_balance/rogue')
    rogue = _rogue(venv / 'bin' / 'python', _env(**rogue_env))
    try:
        r = _run(venv, keystore, out)
    finally:
        said = _stop(rogue)
    why = r.stdout[-2000:] + r.stderr[-2000:] + said
    assert r.returncode == 0, why
    _targets(out, why)
    log = (out / 'logs' / 'cop_balance_controller.log').read_text()
    assert 'another publisher on' not in log and 'rogue_commander' not in log, \
        log[-2000:]
    assert 'matched at most 0 readers' in said, said
    if case == 'policy_without_the_command_topic':
        assert 'writer refused' in said and 'not found in allow rule' in said, said


def test_param_reaches_a_secured_controller_only_secured(venv, tmp_path):
    keystore = tmp_path / 'keystore'
    from cop_balance_tools.runs.launcher import description_params
    env = _env(AMENT_PREFIX_PATH=str(venv))
    # The keystore as a run makes it, then a secured controller on its own (its enclave).
    _keystore_api(venv, 'import sys; from cop_balance_tools.runs.security import prepare; '
                  'prepare(sys.argv[1])', keystore)
    urdf = ROOT / 'cop_balance_sim' / 'cop_balance_sim' / 'urdf' / 'cop_biped.urdf'
    description = description_params(tmp_path, urdf.read_text())
    ctrl = subprocess.Popen([str(venv / 'bin' / 'controller_node'), '--ros-args',
                             '--params-file', str(ROOT / 'config' / 'cop_balance.yaml'),
                             '--params-file', str(description), '--enclave',
                             '/cop_balance/controller'], env={
                                 **env, **_secured(keystore, '/cop_balance/controller')},
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    cop = str(venv / 'bin' / 'cop-balance')

    def param(*args, secured=True, timeout='30'):
        return subprocess.run([cop, 'param', *args, '--timeout', timeout], capture_output=True,
                              text=True, timeout=120, env={
                                  **env, **(_secured(keystore, '/cop_balance/tools')
                                            if secured else {})})
    try:
        designed = param('get', '/cop_balance_controller', 'kp')
        # 1 % above the designed kp: still stable for the paper robot (its triple pole moves
        # by well under 1 1/s), so the controller takes it.
        kp = round(float(designed.stdout) * 1.01, 4) if designed.returncode == 0 else 0.0
        secured_set = param('set', '/cop_balance_controller', 'kp', str(kp))
        secured_get = param('get', '/cop_balance_controller', 'kp')
        plain_get = param('get', '/cop_balance_controller', 'kp', secured=False, timeout='5')
        plain_set = param('set', '/cop_balance_controller', 'kp', '1.0', secured=False,
                          timeout='5')
        after = param('get', '/cop_balance_controller', 'kp')
    finally:
        ctrl.send_signal(signal.SIGINT)
        out = ctrl.communicate(timeout=60)[0]
    said = '\n'.join(p.stdout + p.stderr for p in (
        designed, secured_set, secured_get, plain_get, plain_set, after)) + out[-2000:]
    assert designed.returncode == 0 and float(designed.stdout) > 0, said
    assert secured_set.returncode == 0 and float(secured_get.stdout) == kp, said
    for plain in (plain_get, plain_set):        # the unsecured tool finds no node at all
        assert plain.returncode == 1 and 'not found' in plain.stderr, said
    assert float(after.stdout) == kp, said      # and the unsecured set changed nothing
