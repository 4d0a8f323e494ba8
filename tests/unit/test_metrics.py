"""The metrics (analysis.compute_metrics) against synthetic runs whose settling time, stationary
error and excursion are known in closed form, built as corner forces whose eq. (18) CoP is the
wanted signal: the metrics grade the load cells and the truth, never the controller's estimate.
"""

import math

import numpy as np
import pytest

from cop_balance_controller.plants import PLANTS
from cop_balance_msgs_py.description import cell_cop, load_file
from cop_balance_sim.robots import DEFAULT_ROBOTS
from cop_balance_tools.reports.analysis import (cells_cop, compute_metrics, smooth,
                                                SMOOTHING, TOLERANCE)

ROBOT = load_file(DEFAULT_ROBOTS['double_support'])
DT = 0.001
STEP = 0.04          # [m] the change of P_d at T_CHANGE
T_CHANGE = 1.0
DURATION = 4.0
TAU = 0.15           # [s] time constant of the synthetic first-order response


def forces_for(P: np.ndarray) -> np.ndarray:
    """Corner forces (RO, RI, LI, LO) carrying the weight whose eq. (18) CoP is P: the weight
    split between the outer and the inner pair, each pair by the lever rule."""
    x = np.array(ROBOT.cell_world_x)
    W = ROBOT.weight
    out, inner = 0.6 * W, 0.4 * W
    lo = out * (0.5 + 0.5 * P / x[3])
    li = inner * (0.5 + 0.5 * P / x[2])
    return np.stack([out - lo, inner - li, li, lo], axis=1)


def series(P_cells, P_view=None, P_true=None):
    """A run's series as analysis.load_series gives it: P_d 0 then STEP at T_CHANGE."""
    t = np.arange(int(round(DURATION / DT)) + 1) * DT
    t_des = np.array([0.0, T_CHANGE])
    P_des = np.array([0.0, STEP])
    s = {'robot': ROBOT, 'plant': PLANTS['double_support'],
         't0_ns': np.array(0), 't_des': t_des, 'P_des': P_des,
         't_state': t, 'coordinate': np.zeros_like(t), 'generalized_force': np.zeros_like(t),
         'P_used': np.where(t < T_CHANGE + DT / 2, 0.0, STEP),
         't_force': t, 'F': forces_for(P_cells), 'n_joint_states': np.array(len(t)),
         't_joints': t, 'effort': np.zeros((len(t), 4)), 'diagnostics': {},
         't_cop': t, 'P_cop': P_cells if P_view is None else P_view}
    if P_true is not None:
        s['t_true'], s['P_true'] = t, P_true
    return t, s


def first_order(t, tau=TAU, offset=0.0):
    """P_d's step answered with time constant tau, settling at STEP + offset."""
    return np.where(t < T_CHANGE, 0.0,
                    (STEP + offset) - (STEP + offset) * np.exp(-(t - T_CHANGE) / tau))


def test_cells_cop_is_eq_18_and_description_cell_cop():
    F = forces_for(np.array([-0.05, 0.0, 0.031]))
    assert cells_cop(F, ROBOT.cell_world_x) == pytest.approx([-0.05, 0.0, 0.031], abs=1e-12)
    x_f, l_f = ROBOT.x_f, ROBOT.l_f
    for row in F:          # eq. (18) as printed, term by term
        ro, ri, li, lo = row
        eq18 = (-ro * (x_f + l_f) - ri * (x_f - l_f) + li * (x_f - l_f) + lo * (x_f + l_f)) \
            / row.sum()
        assert cell_cop(row, ROBOT.cell_world_x) == pytest.approx(eq18, abs=1e-12)
    assert math.isnan(cells_cop(np.zeros((1, 4)), ROBOT.cell_world_x)[0])
    assert math.isnan(cell_cop((0.0, 0.0, 0.0, 0.0), ROBOT.cell_world_x))


def test_trailing_mean_of_a_ramp_lags_half_the_window():
    t = np.arange(1000) * DT
    m = smooth(t, t.copy(), 0.02)
    # 20 samples in (t - 20 ms, t]: their mean is t - 9.5 ms.
    assert m[500:] == pytest.approx(t[500:] - 0.0095, abs=1e-12)
    assert np.array_equal(smooth(t, t, 0.0), t)


def test_settling_time_and_tail_error_of_a_first_order_response():
    t, s = series(first_order(t := np.arange(int(DURATION / DT) + 1) * DT, offset=0.0003))
    m = compute_metrics(s, smoothing=0.0)
    # |e| = STEP' exp(-t/tau) - 0.3 mm... with STEP' = STEP + 0.3 mm the error from P_d is
    # |0.3 mm - STEP' exp(-t/tau)|: outside 2 mm until STEP' exp(-t/tau) = 2.3 mm.
    expected = TAU * math.log((STEP + 0.0003) / (TOLERANCE + 0.0003))
    assert m['max_settling_time_s'] == pytest.approx(expected, abs=1.5 * DT)
    assert m['max_tail_mean_abs_error_mm'] == pytest.approx(0.3, abs=1e-6)
    assert m['samples'] == len(t)
    assert m['cop_smoothing_s'] == 0.0


def test_the_last_segment_grades_the_final_sample():
    # The final cell sample belongs to the last segment (it was left out: a CoP that left the
    # band at the very end of a run went unseen). Here it is 5 mm off P_d: the band is left at
    # the final stamp, so the segment settles one period after it (the settling time counts to
    # the end of the last sample outside the band), and the tail mean holds it: 5 mm over the
    # 0.5 s tail's 501 samples.
    t = np.arange(int(DURATION / DT) + 1) * DT
    P = np.where(t < T_CHANGE, 0.0, STEP)
    P[-1] = STEP + 0.005
    _, s = series(P)
    m = compute_metrics(s, smoothing=0.0)
    assert m['max_settling_time_s'] == pytest.approx(DURATION - T_CHANGE + DT, abs=1e-9)
    assert m['max_tail_mean_abs_error_mm'] == pytest.approx(5.0 / 501, rel=1e-6)
    assert m['segments'][-1]['end'] == pytest.approx(DURATION)


def test_smoothing_delays_settling_as_the_trailing_mean_of_the_exponential():
    t = np.arange(int(DURATION / DT) + 1) * DT
    _, s = series(first_order(t))
    m = compute_metrics(s)            # default 20 ms trailing mean
    assert m['cop_smoothing_s'] == SMOOTHING
    # The mean of the N = 20 samples exp(-(t - k dt)/tau), k = 0..N-1, is
    # exp(-t/tau) (1 - r^N) / (N (1 - r)) with r = exp(dt/tau): settled when STEP times that
    # reaches 2 mm (the first few samples after the change mix in the old P_d, not an issue at
    # 2 mm of 40).
    N, r = 20, math.exp(DT / TAU)
    gain = (1 - r ** N) / (N * (1 - r))
    expected = TAU * math.log(STEP * gain / TOLERANCE)
    assert m['max_settling_time_s'] == pytest.approx(expected, abs=1.5 * DT)
    assert m['max_settling_time_s'] > TAU * math.log(STEP / TOLERANCE) + 0.008


def test_wrong_way_swing_is_the_excursion():
    t = np.arange(int(DURATION / DT) + 1) * DT
    # A 5 mm triangle the wrong way in the first 100 ms, then the response (delayed 100 ms).
    dip = 0.005 * np.clip(1 - np.abs(t - T_CHANGE - 0.05) / 0.05, 0, None)
    _, s = series(first_order(t - 0.1) - dip)
    m = compute_metrics(s, smoothing=0.0)
    assert m['max_excursion_mm'] == pytest.approx(5.0, abs=1e-9)
    _, s = series(first_order(t))
    assert compute_metrics(s, smoothing=0.0)['max_excursion_mm'] == 0.0


def test_metrics_grade_the_cells_not_the_controllers_estimate():
    """A controller whose own estimate tracks perfectly while the cells show a CoP that never
    reaches P_d: the metrics fail the run, the estimate is shown apart."""
    t = np.arange(int(DURATION / DT) + 1) * DT
    perfect = np.where(t < T_CHANGE, 0.0, STEP)
    short = first_order(t, offset=-0.003)          # stops 3 mm short
    _, s = series(short, P_view=perfect)
    m = compute_metrics(s, smoothing=0.0)
    assert m['max_tail_mean_abs_error_mm'] == pytest.approx(3.0, abs=1e-6)
    assert not m['all_settled_within_1s']
    assert m['controller_view']['max_tail_mean_abs_error_mm'] == pytest.approx(0.0, abs=1e-9)
    assert m['controller_view']['max_settling_time_s'] <= DT


def test_true_columns_from_the_sims_truth():
    t = np.arange(int(DURATION / DT) + 1) * DT
    cells = first_order(t)
    truth = first_order(t, tau=0.2, offset=0.001)     # the cells read 1 mm off the truth
    _, s = series(cells, P_true=truth)
    m = compute_metrics(s, smoothing=0.0)
    # The tail (2.5-3 s after the change) holds 41 mm exp(-2.5 / 0.2) < 2e-4 mm of the step.
    assert m['true']['max_tail_mean_abs_error_mm'] == pytest.approx(1.0, abs=2e-4)
    expected = 0.2 * math.log((STEP + 0.001) / (TOLERANCE + 0.001))
    assert m['true']['max_settling_time_s'] == pytest.approx(expected, abs=1.5 * DT)
    assert m['max_tail_mean_abs_error_mm'] == pytest.approx(0.0, abs=1e-6)
    _, no_truth = series(cells)
    assert 'true' not in compute_metrics(no_truth)


def test_unloaded_samples_count_as_outside_the_band():
    t = np.arange(int(DURATION / DT) + 1) * DT
    _, s = series(first_order(t))
    lift = (t > 3.0) & (t < 3.01)          # 10 ms with no load at all
    s['F'][lift] = 0.0
    m = compute_metrics(s, smoothing=0.0)
    assert m['max_settling_time_s'] == pytest.approx(3.01 - T_CHANGE, abs=1.5 * DT)
    assert m['fell']


def test_a_run_that_ends_just_after_a_change_has_no_plateau_there():
    # `run --duration` counts from the schedule's start, so a run can stop a few samples after
    # a change of P_d. When the controller computed none of them (it skipped them, or the last
    # one it computed was not recorded) while load cells were, the segment after the change
    # has no phi, and the report says so (None) instead of failing on the mean of nothing (it
    # did: `cop-balance run` ended in a TypeError, its bag complete).
    t, s = series(np.zeros(int(round(DURATION / DT)) + 1))
    s['t_des'], s['P_des'] = np.array([0.0, DURATION - 0.0035]), np.array([0.0, STEP])
    kept = (t <= DURATION - 0.004 + 1e-9) | (t >= DURATION - 1e-9)   # states: none after it
    for k in ('t_state', 'coordinate', 'generalized_force', 'P_used'):
        s[k] = s[k][kept]
    s['t_force'], s['F'] = t[:-1], s['F'][:-1]       # cells: 3 after it, not the last one
    m = compute_metrics(s)
    last = m['segments'][-1]
    assert last['is_change'] and last['phi_tail_mean'] is None
    assert m['phi_left_plateau'] is None and m['phi_asymmetry'] is None


def test_a_robot_that_never_swayed_has_no_asymmetry():
    # Mock hardware behind the genuine controller manager (tests/e2e/test_ros2_control.py):
    # the joints never move, so both phi plateaus are 0 - the report says there is no
    # asymmetry (None) instead of dividing by zero (`cop-balance run` failed there after
    # recording a complete bag).
    t, s = series(np.zeros(int(round(DURATION / DT)) + 1))
    s['t_des'] = np.array([0.0, 1.0, 2.0, 3.0])
    s['P_des'] = np.array([0.0, STEP, -STEP, STEP])
    m = compute_metrics(s)
    assert m['phi_left_plateau'] == 0.0 and m['phi_right_plateau'] == 0.0
    assert m['phi_asymmetry'] is None
