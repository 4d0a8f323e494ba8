"""Runtime tuning over the standard parameter services, from separate processes: the controller
node runs as its own process, `cop-balance param ...` (same wire protocol as `ros2 param`) talks
to it from others."""

from pathlib import Path
import subprocess
import sys

import pytest
import yaml

from robots import description_params

ROOT = Path(__file__).resolve().parents[2]
NODE = '/cop_balance_controller'


def _designed():
    """The gains the controller designs for the shipped robot (config/cop_balance.yaml sets
    none): the plant's rule, as plants.default_gains gives them."""
    from cop_balance_controller.plants import PLANTS
    from cop_balance_sim.robots import default_robot
    return dict(zip(('kp', 'kd', 'kf'), PLANTS['double_support'].default_gains(
        default_robot())[1]))


DESIGNED = _designed()


@pytest.fixture
def controller():
    """A fresh controller process per test: no test sees another's parameter changes."""
    proc = subprocess.Popen(
        [sys.executable, '-m', 'cop_balance_controller.controller_node', '--ros-args',
         '--params-file', str(ROOT / 'config' / 'cop_balance.yaml'),
         '--params-file', description_params()],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    yield proc
    proc.terminate()
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode in (0, -15), out


def param(*args):
    return subprocess.run([sys.executable, '-m', 'cop_balance_tools.cli', 'param', *args],
                          capture_output=True, text=True, timeout=60)


def test_list_get_set(controller):
    listed = param('list', NODE)
    assert listed.returncode == 0, listed.stderr
    assert 'kf: K_f of eq. (26), CoP integral gain (unset: designed) [N m/(m s)]' \
        in listed.stdout
    assert 'x_f:' in listed.stdout and '(read-only)' in listed.stdout
    assert param('set', NODE, 'kf', '300').returncode == 0  # an int for a double: coerced
    got = param('get', NODE, 'kf')
    assert got.returncode == 0 and got.stdout.strip() == '300.0'
    assert param('set', NODE, 'kf', '787.5').returncode == 0


@pytest.mark.parametrize('name,value,reason', [
    ('kf', '-1.0', 'kf'),                       # below the declared range
    ('kd', '.nan', 'kd'),                       # not finite
    ('ankle_mode', 'both', 'ankle_mode'),       # not one of the choices
    ('x_f', '0.2', 'x_f'),                      # read-only
    # K_p below -dG/dphi = 11.69 N m/rad: the linearized loop has a pole in the right half plane
    ('kp', '5.0', 'pole'),
])
def test_refusals_name_the_parameter_and_rule(controller, name, value, reason):
    before = param('get', NODE, name).stdout
    result = param('set', NODE, name, value)
    assert result.returncode == 1
    assert reason in result.stderr and 'Traceback' not in result.stderr
    assert param('get', NODE, name).stdout == before


def test_allow_unstable_gains_overrides(controller):
    assert param('set', NODE, 'allow_unstable_gains', 'true').returncode == 0
    assert param('set', NODE, 'kp', '5.0').returncode == 0
    assert param('set', NODE, 'kp', '81.89').returncode == 0
    assert param('set', NODE, 'allow_unstable_gains', 'false').returncode == 0


def test_dump_load_round_trip_and_atomic_batch(controller, tmp_path):
    dump = tmp_path / 'dump.yaml'
    assert param('dump', NODE, '-o', str(dump)).returncode == 0
    values = yaml.safe_load(dump.read_text())['cop_balance_controller']['ros__parameters']
    assert values['kp'] == DESIGNED['kp'] and values['ankle_mode'] == 'distribute'
    # Change kd, then load the dump: kd returns to the dumped value.
    assert param('set', NODE, 'kd', '10.0').returncode == 0
    loaded = param('load', NODE, str(dump))
    assert loaded.returncode == 0, loaded.stderr
    assert param('get', NODE, 'kd').stdout.strip() == str(DESIGNED['kd'])
    # A batch with one invalid value is refused whole: kp stays.
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump({'cop_balance_controller': {'ros__parameters': {
        'kp': 90.0, 'kd': -5.0}}}))
    refused = param('load', NODE, str(bad))
    assert refused.returncode == 1 and 'nothing changed' in refused.stderr
    assert param('get', NODE, 'kp').stdout.strip() == str(DESIGNED['kp'])
    # The dump is also a valid --params-file for a node (standard layout).
    assert set(yaml.safe_load(dump.read_text())) == {'cop_balance_controller'}


def test_unknown_node_is_a_clear_error():
    # Within --timeout (ros2 param's option; default 10 s, the Ctrl-C test below waits in it).
    cop_balance = str(ROOT / '.venv' / 'bin' / 'cop-balance')
    result = subprocess.run([cop_balance, 'param', 'get', '/no_such_node', 'kp', '--timeout',
                             '1.5'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert 'not found' in result.stderr and 'within 1.5 s' in result.stderr, result.stderr
    assert 'Traceback' not in result.stderr
    bad = subprocess.run([cop_balance, 'param', 'get', '/no_such_node', 'kp', '--timeout', '0'],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1 and '--timeout must be > 0' in bad.stderr, bad.stderr


def test_baseline_law_gains_are_tuned_and_checked_like_the_papers():
    # law joint_trajectory: its joint PD gains are the loop's (K = joint_kp |J|^2 must exceed
    # -dG/dphi = 11.69 N m/rad; |J|^2 = 4.94 at phi = 0: joint_kp 1.0 is unstable), the law
    # itself is read-only.
    proc = subprocess.Popen(
        [sys.executable, '-m', 'cop_balance_controller.controller_node', '--ros-args',
         '--params-file', str(ROOT / 'config' / 'cop_balance.yaml'),
         '--params-file', description_params(), '-p', 'law:=joint_trajectory'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        got = param('get', NODE, 'law')
        assert got.returncode == 0 and got.stdout.strip() == 'joint_trajectory', got.stderr
        bad = param('set', NODE, 'joint_kp', '1.0')
        assert bad.returncode == 1 and 'pole' in bad.stderr and 'joint_kp' in bad.stderr
        assert param('set', NODE, 'joint_kp', '40.0').returncode == 0
        assert param('get', NODE, 'joint_kp').stdout.strip() == '40.0'
        ro = param('set', NODE, 'law', 'zmp_stabilizer')
        assert ro.returncode == 1 and 'law' in ro.stderr
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode in (0, -15), out
    assert 'law joint_trajectory' in out


def test_a_name_the_node_does_not_declare_is_a_clear_error(controller, tmp_path):
    # rclpy's parameter service answers no values at all when a name is undeclared (here a
    # KeyError traceback before); get and load name it.
    got = param('get', NODE, 'no_such_gain')
    assert got.returncode == 1 and 'Traceback' not in got.stderr, got.stderr
    assert "has no parameter 'no_such_gain'" in got.stderr
    typo = tmp_path / 'typo.yaml'
    typo.write_text(yaml.safe_dump({'cop_balance_controller': {'ros__parameters': {
        'kp': 90.0, 'kff': 1.0}}}))
    loaded = param('load', NODE, str(typo))
    assert loaded.returncode == 1 and 'Traceback' not in loaded.stderr, loaded.stderr
    assert 'kff' in loaded.stderr
    assert param('get', NODE, 'kp').stdout.strip() == str(DESIGNED['kp'])  # unchanged


def test_ctrl_c_while_it_waits_for_the_node_says_interrupted():
    # Ctrl-C while `param` waits (up to 10 s) for a node's parameter service: exit 130,
    # "interrupted", no traceback. The delays are after the imports (about 0.5-1 s here).
    import signal
    import time
    cmd = [str(ROOT / '.venv' / 'bin' / 'cop-balance'), 'param', 'get', '/no_such_node', 'kp']
    for delay in (2.0, 3.5, 5.0):
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=60)
        assert p.returncode == 130 and 'Traceback' not in out, (delay, out[-1500:])
        assert out.rstrip().endswith('interrupted'), (delay, out[-500:])


def test_a_gain_set_before_the_robot_description_comes_is_kept(tmp_path):
    """A controller waiting for the description (none in its parameters, no sim): its gains are
    declared without a value. get says so (as ros2 param get: 'Parameter not set.'), set gives
    one with the declared type, dump leaves the unset ones out and names them; once the
    description comes, the set K_f is kept and the other two take the defaults (the node's
    rule for a partial set, plants.default_gains only when all three are unset)."""
    import os
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from robots import publish_description
    from ros_tools import spin_until
    proc = subprocess.Popen(
        [sys.executable, '-m', 'cop_balance_controller.controller_node', '--ros-args',
         '--params-file', str(ROOT / 'config' / 'cop_balance.yaml')],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=dict(os.environ))
    try:
        got = param('get', NODE, 'kf')
        assert got.returncode == 0 and got.stdout.strip() == 'Parameter not set.', got
        assert param('set', NODE, 'kf', '600').returncode == 0
        assert param('get', NODE, 'kf').stdout.strip() == '600.0'
        dumped = param('dump', NODE, '-o', str(tmp_path / 'p.yaml'))
        assert dumped.returncode == 0, dumped.stderr
        text = (tmp_path / 'p.yaml').read_text()
        assert text.startswith('# not set: kd, kp\n')
        assert yaml.safe_load(text)['cop_balance_controller']['ros__parameters']['kf'] == 600.0
        rclpy.init()
        try:
            node = Node('description_source')
            ex = SingleThreadedExecutor()
            ex.add_node(node)
            keep = publish_description(node)       # latched, as robot_state_publisher
            assert spin_until(ex, lambda: param('get', NODE, 'kp').stdout.strip() !=
                              'Parameter not set.', timeout=30), 'no description taken'
            del keep
        finally:
            rclpy.try_shutdown()
        values = {k: float(param('get', NODE, k).stdout) for k in ('kp', 'kd', 'kf')}
        from cop_balance_controller.controller_params import PARAMS
        defaults = {s.name: s.default for s in PARAMS}
        assert values == {'kp': defaults['kp'], 'kd': defaults['kd'], 'kf': 600.0}
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=30)
    assert 'not set while the other gains are' in out, out[-2000:]
