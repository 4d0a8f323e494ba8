"""Headless runs and studies (cop_balance_tools.runs.headless, .study): the headless loop against
the nodes, the spec, and studies on a process pool and on a Dask LocalCluster with runs that raise
and workers that die."""

import csv
from pathlib import Path
import subprocess

import pytest

from cop_balance_tools.runs.headless import run_metrics
from cop_balance_tools.runs.study import (load_spec, run_dask, run_local, run_study,
                                          SpecError, tasks_of)

ROOT = Path(__file__).resolve().parents[2]
COP_BALANCE = str(ROOT / '.venv' / 'bin' / 'cop-balance')


def test_headless_run_gives_the_metrics_of_the_nodes(paper):
    # The paper scenario through the four nodes (`make demo`'s run, tests/conftest.py) and
    # headless (same backend, impairments and law): the same metrics within 1 % - the nodes
    # add transport and nothing else.
    nodes = paper[1]
    head = run_metrics([], 10.0)
    for key in ('phi_left_plateau', 'phi_right_plateau',
                'total_force_at_rest_N', 'min_edge_force_N', 'min_foot_load_N',
                'max_excursion_mm', 'effort_rms_Nm'):
        assert head[key] == pytest.approx(nodes[key], rel=0.01), key
    # Settling from the controller's first step with the new P_d: the trajectory node runs
    # outside the lockstep loop, and on 2 cores its message is sometimes a few samples late
    # (seen: settling 6 ms longer than headless, where the loop's one sample is the delay).
    # That delay is the transport's; 50 samples is far above what was seen, and a change that
    # never reached the controller has none (None).
    for a, b in zip(head['segments'], nodes['segments']):
        if not b['is_change']:
            continue
        assert a['desired_delay_s'] == pytest.approx(0.001)
        assert 0.001 - 1e-9 <= b['desired_delay_s'] <= 0.05, b
        assert a['settling_time_s'] - a['desired_delay_s'] == pytest.approx(
            b['settling_time_s'] - b['desired_delay_s'], rel=0.01, abs=2e-3)
    assert head['max_tail_mean_abs_error_mm'] < 0.01 and nodes['max_tail_mean_abs_error_mm'] < 0.01
    assert head['fell'] == nodes['fell'] is False


def test_spec_grid_and_random(tmp_path):
    f = tmp_path / 'grid.yaml'
    f.write_text('duration: 2\ngrid:\n  cop_balance_controller.kp: [1, 2]\n'
                 '  cop_balance_sim.external_force_x: [0, 3, 4]\n')
    tasks = tasks_of(load_spec(f))
    assert len(tasks) == 6 and tasks[5]['values'] == {'cop_balance_controller.kp': 2,
                                                      'cop_balance_sim.external_force_x': 4}
    f.write_text('random: {n: 5, seed: 3, ranges: {cop_balance_controller.kp: [40, 80]}}\n')
    a, b = tasks_of(load_spec(f)), tasks_of(load_spec(f))
    assert [t['values'] for t in a] == [t['values'] for t in b] and len(a) == 5
    assert all(40 <= t['values']['cop_balance_controller.kp'] <= 80 for t in a)
    for bad, reason in (('grid: {kp: [1]}\n', 'NODE.PARAMETER'), ('duration: -1\ngrid: {}\n',
                                                                  'duration'),
                        ('grid: {}\nrandom: {}\n', 'exactly one'), ('gird: {}\n', 'unknown')):
        f.write_text(bad)
        with pytest.raises(SpecError, match=reason):
            load_spec(f)


def _tasks():
    base = {'cop_balance_sim': {'ros__parameters': {'engine': 'mujoco'}}}
    values = [{'cop_balance_controller.kp': 81.89},
              {'cop_balance_controller.kp': -5.0},           # the law refuses it: raises
              {'cop_balance_controller.kp': 81.89, 'crash': True},   # the worker dies
              {'cop_balance_controller.kp': 100.0}]
    return [{'index': i, 'values': v, 'duration': 1.0, 'base': base, 'params_files': []}
            for i, v in enumerate(values)]


def _check_rows(rows):
    assert [r['index'] for r in rows] == [0, 1, 2, 3]
    assert rows[0]['error'] == '' and rows[0]['max_settling_time_s'] is not None
    assert rows[3]['error'] == '' and not rows[3]['fell']
    assert 'kp' in rows[1]['error'] and rows[1]['fell'] is None
    assert rows[2]['error'] and rows[2]['max_settling_time_s'] is None


def test_local_pool_keeps_failed_runs_as_rows():
    from study_helpers import crash_or_run
    _check_rows(run_local(_tasks(), 2, runner=crash_or_run))


def test_study_on_a_dask_local_cluster():
    import dask
    from dask.distributed import Client, LocalCluster
    from study_helpers import crash_or_run
    # A worker's death counts against every task it held: an innocent one that was queued on
    # it is retried elsewhere (allowed-failures 2), the one that kills every worker it runs
    # on is reported after three deaths.
    with dask.config.set({'distributed.scheduler.allowed-failures': 2,
                          'distributed.scheduler.worker-saturation': 1.0}):
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            rows = run_dask(_tasks(), client, runner=crash_or_run)
    _check_rows(rows)
    assert 'KilledWorker' in rows[2]['error']


def test_study_command_writes_results_and_figure(tmp_path):
    spec = tmp_path / 'spec.yaml'
    spec.write_text('duration: 1.5\nbase: {cop_balance_sim: {ros__parameters: {engine: '
                    'mujoco}}}\ngrid:\n  cop_balance_controller.kp: [60.0, 81.89]\n'
                    '  cop_balance_sim.external_force_x: [0.0, 2.4525]\n')
    p = subprocess.run([COP_BALANCE, 'study', str(spec), '-o', str(tmp_path / 'out'),
                        '--workers', '2'], cwd=ROOT, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    assert '4/4 runs' in p.stderr and '4 runs, 0 with an error' in p.stdout
    rows = list(csv.DictReader(open(tmp_path / 'out' / 'results.csv')))
    assert len(rows) == 4 and rows[3]['cop_balance_sim.external_force_x'] == '2.4525'
    assert all(r['error'] == '' for r in rows)
    assert (tmp_path / 'out' / 'summary.png').stat().st_size > 10000


def test_study_of_the_readme_via_run_study(tmp_path):
    # run_study with a spec file, the same entry the command uses, on one worker.
    spec = tmp_path / 's.yaml'
    spec.write_text('duration: 1.0\nrandom: {n: 2, seed: 1, ranges: '
                    '{cop_balance_controller.kd: [12.0, 16.0]}}\n')
    rows = run_study(spec, tmp_path / 'o', workers=1, progress=False)
    assert len(rows) == 2 and all(not r['error'] for r in rows)
