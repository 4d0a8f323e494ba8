"""The upright model through the same machinery: `cop-balance run` (sim, controller, trajectory,
recorder as processes), report, replay-check, and parameters over the services."""

import json
from pathlib import Path
import subprocess
import sys

import pytest

from cop_balance_controller.upright import theta_f
from doc_pages import doc_table, markdown_table, run_documented
from robots import description_params, UPRIGHT

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config'

M, g = UPRIGHT.M, 9.81


def cli(*args, timeout=600):
    return subprocess.run([sys.executable, '-m', 'cop_balance_tools.cli', *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)


@pytest.fixture(scope='module')
def upright_block():
    """docs/laws.md's block as written: the run with the force preset (out/upright), its
    replay-check, the gain design and the conditions table (bench/upright_table.py); each
    line's output."""
    outputs = run_documented('--out out/upright --params-file config/upright.yaml')
    return ROOT / 'out' / 'upright', outputs


def output_of(outputs, fragment):
    text, = [text for line, text in outputs.items() if fragment in line]
    return text


def test_run_converges_to_theta_f_through_ros(upright_block):
    out, outputs = upright_block
    text = output_of(outputs, 'cop-balance run')
    m = json.loads((out / 'metrics.json').read_text())
    # config/upright_force.yaml: F_x = 0.1 M g, F_y = 0.2 M g -> theta_f = atan2(-4.4145,
    # 44.145 - 8.829) = -0.12435 rad (eq. 3); F_H = F_T within 0.5 % of the load.
    assert m['plant'] == 'upright' and not m['fell']
    assert m['theta_final'] == pytest.approx(theta_f(M, g, 0.1 * M * g, 0.2 * M * g), abs=1e-3)
    assert abs(m['heel_toe_imbalance_final']) <= 0.005
    # The ground carries (M + m) g - F_y (F_y = 0.2 M g, the preset's).
    assert m['total_force_final_N'] == pytest.approx(UPRIGHT.weight - 0.2 * M * g, rel=0.01)
    assert 'upright model: theta' in text


def test_replay_check_and_report_work_on_the_upright_bag(upright_block):
    out, outputs = upright_block
    assert 'OK' in output_of(outputs, 'cop-balance replay-check')
    r = cli('info', str(out / 'bag'))
    assert r.returncode == 0 and '/foot_forces/heel' in r.stdout and '/foot_forces/toe' in r.stdout
    r = cli('plot', str(out / 'bag'), '-o', str(out / 'again.png'))
    assert r.returncode == 0 and (out / 'again.png').stat().st_size > 10000


def test_conditions_table_predictions_hold_in_simulation(upright_block):
    # The theorem of section 2: the gain sets just inside conditions (5)-(7) converge in
    # pybullet, those just outside diverge, at the linearized loop's rate within 20 %.
    rows = markdown_table(output_of(outputs=upright_block[1], fragment='upright_table.py'),
                          'gain set')
    assert len(rows) == 6
    for r in rows:
        assert r['predicted'] == r['simulated'], r
        assert float(r['rate error'].split()[0]) <= 20.0, r
        met = [r[k] == 'yes' for k in ('(5)', '(6)', '(7)')]
        assert all(met) == r['gain set'].endswith('inside'), r


def test_laws_page_shows_the_conditions_table_the_study_gives(upright_block):
    # docs/laws.md shows bench/upright_table.py's table; pybullet is deterministic here, so
    # its rates are the study's to the printed digits (0.002 1/s: another CPU's last bit).
    printed = markdown_table(output_of(upright_block[1], 'upright_table.py'), 'gain set')
    shown = {r['gain set']: r for r in doc_table('gain set')}
    assert set(shown) == {r['gain set'] for r in printed}
    for r in printed:
        row = shown[r['gain set']]
        for key in ('K_p', 'K_d', 'K_f', '(5)', '(6)', '(7)', 'predicted', 'simulated'):
            assert row[key] == r[key], (key, row, r)
        assert float(row['measured rate'].split()[0]) == pytest.approx(
            float(r['measured rate'].split()[0]), abs=0.002), r['gain set']


def test_run_refuses_a_sim_and_controller_of_different_models(tmp_path):
    f = tmp_path / 'half.yaml'
    f.write_text('cop_balance_sim:\n  ros__parameters:\n    plant: upright\n')
    r = cli('run', '--out', str(tmp_path / 'run'), '--params-file', str(f), timeout=60)
    assert r.returncode == 1 and r.stderr.count('\n') == 1 and 'sim plant' in r.stderr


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
        r = cli('param', 'get', '/cop_balance_controller', 'plant', timeout=60)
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
