"""Section 5's robot experiment through the nodes: the documented commands of
config/section5_open.yaml and config/section5_parallel.yaml (over the real sensors of
config/realistic.yaml), graded by the recorded cells' CoP and the sim's truth; and the linear
model's reason why the parallel stance needs the slower design.

Targets (the paper scenario with real sensors): the cells' CoP settles into +/-2 mm within 1.0 s
after each change with a stationary error <= 0.5 mm, no fall, no edge lifted; the true CoP's
stationary error within 0.5 mm of what the cells' bias and scale imply.
"""

from pathlib import Path
import json

import numpy as np
import pytest

from doc_pages import doc_table, run_documented

from cop_balance_controller.model import cop_step_response, linearize
from cop_balance_controller.plants import PLANTS
from cop_balance_msgs_py.description import load_file

ROOT = Path(__file__).resolve().parents[2]
PLANT = PLANTS['double_support']


@pytest.fixture(scope='module')
def section5_runs():
    """docs/sensors.md's block: both stances through the nodes, as written (out/section5_*)."""
    run_documented('--out out/section5_open')
    return {stance: ROOT / 'out' / f'section5_{stance}' for stance in ('open', 'parallel')}


@pytest.mark.parametrize('stance', ['open', 'parallel'])
def test_section5_robot_balances_with_real_sensors(section5_runs, stance):
    out = section5_runs[stance]
    m = json.loads((out / 'metrics.json').read_text())
    assert m['robot'] == f'section5_{stance}'
    assert m['desired_changes'] == 3 and not m['fell'] and not m['edge_lifted']
    assert m['max_settling_time_s'] <= 1.0 and m['all_settled_within_1s']
    assert m['max_tail_mean_abs_error_mm'] <= 0.5
    t = m['true']
    assert t['max_tail_mean_abs_error_mm'] <= t['bias_implied_offset_mm'] + 0.5
    assert t['max_settling_time_s'] <= 1.0 and t['all_settled_within_1s']
    # The stance is the description's: ankles 24 cm apart open, 16 cm parallel.
    robot = load_file(ROOT / 'config' / 'robots' / f'section5_{stance}.urdf')
    assert 2 * robot.x_f == pytest.approx(0.24 if stance == 'open' else 0.16, abs=1e-6)
    assert robot.total_mass == pytest.approx(5.0) and 2 * robot.l_B == pytest.approx(0.16)
    assert 2 * robot.l_f == pytest.approx(0.06) and robot.hip_height == pytest.approx(
        0.40 * np.cos(robot.theta_A0), abs=1e-6)
    # docs/sensors.md's table row is what this run measures, within the run-to-run spread on 2
    # cores (settling 0.05 s, errors 0.15 mm, edge 0.5 N).
    row, = [r for r in doc_table('stance') if r['stance'].startswith(stance)]
    assert float(row['settle [s]']) == pytest.approx(m['max_settling_time_s'], abs=0.05)
    assert float(row['stationary [mm]']) == pytest.approx(m['max_tail_mean_abs_error_mm'],
                                                          abs=0.15)
    assert float(row['smallest edge [N]']) == pytest.approx(m['min_edge_force_N'], abs=0.5)
    assert float(row['true stationary [mm]']) == pytest.approx(
        t['max_tail_mean_abs_error_mm'], abs=0.15)
    assert float(row['implied [mm]']) == pytest.approx(t['bias_implied_offset_mm'], abs=0.1)
    assert float(row['true settle [s]']) == pytest.approx(t['max_settling_time_s'], abs=0.05)


def wrong_way(stance: str, pole: float) -> float:
    """The linear model's largest wrong-way swing of the CoP after a step of P_d, as a
    fraction of the step, with the gains of a triple pole at -pole."""
    robot = load_file(ROOT / 'config' / 'robots' / f'section5_{stance}.urdf')
    lin = linearize(PLANT.reduced_model(robot), 0.0)
    P = cop_step_response(lin, *PLANT.design(robot, pole), np.linspace(0.0, 1.0, 2001))
    return float(-P.min())


def test_the_parallel_stance_needs_the_slower_design():
    """Free ankles put the CoP between the ankles (+/-x_f: 80 mm parallel, 120 mm open); the
    80 mm steps of the schedule swing it the wrong way first. At -7 1/s the swing (0.40 of the
    step) takes it to 72 mm of the parallel stance's 80; at -6 1/s (0.29) to 63 mm. Both stances
    are controllable (eq. 45)."""
    from cop_balance_controller.model import controllability_determinant
    for stance in ('open', 'parallel'):
        robot = load_file(ROOT / 'config' / 'robots' / f'section5_{stance}.urdf')
        lin = linearize(PLANT.reduced_model(robot), 0.0)
        assert controllability_determinant(lin) > 1.0
    assert wrong_way('parallel', 7.0) == pytest.approx(0.40, abs=0.01)
    assert wrong_way('parallel', 6.0) == pytest.approx(0.29, abs=0.01)
    reach = 0.04 + 0.08 * wrong_way('parallel', 7.0)
    assert 0.07 < reach < 0.08                  # of the stance's x_f = 0.08 m
    assert 0.04 + 0.08 * wrong_way('parallel', 6.0) < 0.065
