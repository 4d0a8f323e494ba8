"""The upright model through the same machinery: `cop-balance run` (sim, controller, trajectory,
recorder as processes), report, replay-check, and parameters over the services."""

import json
from pathlib import Path
import subprocess
import sys

import pytest

from cop_balance_controller.upright import theta_f
from robots import description_params, UPRIGHT

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'

M, g = UPRIGHT.M, 9.81


def cli(*args, timeout=600):
    return subprocess.run([sys.executable, '-m', 'cop_balance_tools.cli', *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)


@pytest.fixture(scope='module')
def upright_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('upright') / 'run'
    r = cli('run', '--out', str(out), '--duration', '6', '--params-file',
            str(CONFIG / 'upright.yaml'), '--params-file', str(CONFIG / 'upright_force.yaml'))
    assert r.returncode == 0, r.stdout + r.stderr
    return out, r.stdout


def test_run_converges_to_theta_f_through_ros(upright_run):
    out, text = upright_run
    m = json.loads((out / 'metrics.json').read_text())
    # config/upright_force.yaml: F_x = 0.1 M g, F_y = 0.2 M g -> theta_f = atan2(-4.4145,
    # 44.145 - 8.829) = -0.12435 rad (eq. 3); F_H = F_T within 0.5 % of the load.
    assert m['model'] == 'upright' and not m['fell']
    assert m['theta_final'] == pytest.approx(theta_f(M, g, 0.1 * M * g, 0.2 * M * g), abs=1e-3)
    assert abs(m['heel_toe_imbalance_final']) <= 0.005
    # The ground carries (M + m) g - F_y (F_y = 0.2 M g, the preset's).
    assert m['total_force_final_N'] == pytest.approx(UPRIGHT.weight - 0.2 * M * g, rel=0.01)
    assert 'upright model: theta' in text


def test_replay_check_and_report_work_on_the_upright_bag(upright_run):
    out, _ = upright_run
    r = cli('replay-check', str(out / 'bag'), '--params-file', str(CONFIG / 'upright.yaml'),
            '--params-file', str(CONFIG / 'upright_force.yaml'))
    assert r.returncode == 0 and 'OK' in r.stdout, r.stdout + r.stderr
    r = cli('info', str(out / 'bag'))
    assert r.returncode == 0 and '/foot_forces/heel' in r.stdout and '/foot_forces/toe' in r.stdout
    r = cli('plot', str(out / 'bag'), '-o', str(out / 'again.png'))
    assert r.returncode == 0 and (out / 'again.png').stat().st_size > 10000


def test_run_refuses_a_sim_and_controller_of_different_models(tmp_path):
    f = tmp_path / 'half.yaml'
    f.write_text('cop_balance_sim:\n  ros__parameters:\n    model: upright\n')
    r = cli('run', '--out', str(tmp_path / 'run'), '--params-file', str(f), timeout=60)
    assert r.returncode == 1 and r.stderr.count('\n') == 1 and 'sim model' in r.stderr


def test_upright_parameters_over_the_services(tmp_path):
    # An upright controller process; `cop-balance param` over the standard services: a gain
    # set that violates (7) (K_p = 13.0 < its boundary 15.72 N m/rad at the shipped K_d, K_f)
    # is refused with the unstable pole, a stable one accepted.
    log = open(tmp_path / 'ctrl.log', 'w')
    proc = subprocess.Popen([sys.executable, '-m', 'cop_balance_controller.controller_node',
                             '--ros-args', '--params-file', str(CONFIG / 'cop_balance.yaml'),
                             '--params-file', str(CONFIG / 'upright.yaml'),
                             '--params-file', description_params('upright')],
                            stdout=log, stderr=subprocess.STDOUT)
    try:
        r = cli('param', 'get', '/cop_balance_controller', 'model', timeout=60)
        assert r.returncode == 0 and 'upright' in r.stdout, r.stdout + r.stderr
        r = cli('param', 'set', '/cop_balance_controller', 'kp', '13.0', timeout=60)
        assert r.returncode != 0 and 'unstable' in r.stdout + r.stderr, r.stdout + r.stderr
        r = cli('param', 'set', '/cop_balance_controller', 'kp', '40.0', timeout=60)
        assert r.returncode == 0, r.stdout + r.stderr
        r = cli('param', 'get', '/cop_balance_controller', 'kp', timeout=60)
        assert '40.0' in r.stdout
    finally:
        proc.terminate()
        proc.wait(30)
        log.close()
    text = (tmp_path / 'ctrl.log').read_text()
    assert 'theorem conditions (5) holds, (6) holds, (7) holds' in text
