"""The two physics engines and the headless studies, measured side by side in one run:

* cross-engine agreement (headless; the nodes give the same within 1 %, tests/e2e/test_study.py):
  phi plateaus, settling times and stationary errors of pybullet and MuJoCo for the paper
  scenario, F_x = +/-0.1 M g and the slope;
* pybullet's solver iterations: the smallest count whose results are within 1 % of 200's;
* headless speed on one core: real-time factors of both engines;
* study throughput with 1 and 2 worker processes (the same 8 MuJoCo runs);
* the lockstep rate through the nodes with recording, pybullet then MuJoCo, alternating.

    .venv/bin/python bench/engines.py [--quick]
"""

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from cop_balance_msgs_py.contract import G

ROOT = Path(__file__).resolve().parents[1]


def metrics(sim: dict, duration: float = 10.0) -> dict:
    from cop_balance_tools.runs.headless import run_metrics
    return run_metrics([], duration, {'cop_balance_sim': sim})


def cross_engine() -> list:
    from cop_balance_sim.robots import default_robot
    M = default_robot().M
    rows = []
    for name, sim in (('paper scenario', {}),
                      ('F_x = +0.1 M g', {'external_force_x': 0.1 * M * G}),
                      ('F_x = -0.1 M g', {'external_force_x': -0.1 * M * G}),
                      ('slope +0.05 rad', {'ground_slope': 0.05})):
        m = {e: metrics({**sim, 'engine': e}) for e in ('pybullet', 'mujoco')}
        rows.append((name, m))
    print('| scenario | phi left / right, pybullet [rad] | MuJoCo | difference | settling, '
          'pybullet [s] | MuJoCo | difference | stationary error pybullet / MuJoCo [mm] | '
          'smallest edge load pybullet / MuJoCo [N] |')
    print('|---|---|---|---|---|---|---|---|---|')
    for name, m in rows:
        p, j = m['pybullet'], m['mujoco']
        dphi = max(abs(j[k] / p[k] - 1) for k in ('phi_left_plateau', 'phi_right_plateau'))
        sp = [g['settling_time_s'] for g in p['segments'] if g['is_change']]
        sj = [g['settling_time_s'] for g in j['segments'] if g['is_change']]
        dset = max(abs(b / a - 1) for a, b in zip(sp, sj))
        print(f'| {name} | {p["phi_left_plateau"]:+.5f} / {p["phi_right_plateau"]:+.5f} | '
              f'{j["phi_left_plateau"]:+.5f} / {j["phi_right_plateau"]:+.5f} | '
              f'{dphi * 100:.2f} % | {" / ".join(f"{x:.3f}" for x in sp)} | '
              f'{" / ".join(f"{x:.3f}" for x in sj)} | {dset * 100:.1f} % | '
              f'{p["max_tail_mean_abs_error_mm"]:.4f} / {j["max_tail_mean_abs_error_mm"]:.4f} | '
              f'{p["min_edge_force_N"]:.2f} / {j["min_edge_force_N"]:.2f} |', flush=True)
    return rows


def solver_iterations() -> int:
    keys = ('phi_left_plateau', 'phi_right_plateau', 'max_settling_time_s',
            'total_force_at_rest_N', 'max_excursion_mm')
    ref = metrics({'solver_iterations': 200})
    chosen = None
    print('| pybullet solver iterations | largest difference from 200 | real-time factor |')
    print('|---|---|---|')
    for n in (5, 10, 20, 30, 50, 100):
        m = metrics({'solver_iterations': n})
        diff = max(abs(m[k] / ref[k] - 1) for k in keys)
        print(f'| {n} | {diff * 100:.2f} % | {m["real_time_factor"]:.1f} |', flush=True)
        if chosen is None and diff <= 0.01:
            chosen = n
    print(f'| 200 | - | {ref["real_time_factor"]:.1f} |')
    return chosen


def headless_speed(iterations: int) -> None:
    print('| headless, one process, 10 s | real-time factor (3 runs) |')
    print('|---|---|')
    for label, sim in (('MuJoCo', {'engine': 'mujoco'}),
                       (f'pybullet, {iterations} solver iterations',
                        {'solver_iterations': iterations}),
                       ('pybullet, 100 solver iterations (the default)', {})):
        rt = [metrics(sim)['real_time_factor'] for _ in range(3)]
        print(f'| {label} | {" / ".join(f"{x:.1f}" for x in rt)} |', flush=True)


def study_throughput() -> None:
    from cop_balance_tools.runs.study import run_local, tasks_of
    gains = [60.0 + 5.0 * k for k in range(16)]
    spec = {'duration': 10.0, 'grid': {'cop_balance_controller.kp': gains},
            'base': {'cop_balance_sim': {'ros__parameters': {'engine': 'mujoco'}}}}
    tasks = tasks_of(spec)
    out = {}
    for workers in (1, 2, 1, 2):
        t0 = time.perf_counter()
        rows = run_local(tasks, workers)
        assert not any(r['error'] for r in rows)
        out.setdefault(workers, []).append(len(tasks) / (time.perf_counter() - t0))
    r1, r2 = max(out[1]), max(out[2])
    print(f'study throughput (16 MuJoCo runs of 10 s, worker start included): 1 worker '
          f'{r1:.2f} runs/s, 2 workers '
          f'{r2:.2f} runs/s: {r2 / r1:.2f} x')


def node_rates(pairs: int) -> None:
    from cop_balance_tools.commands.run import run_scenario
    from cop_balance_tools.runs.resolve import resolve
    rates = {'pybullet': [], 'mujoco': []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(pairs):
            for engine in ('pybullet', 'mujoco'):
                d = Path(tmp) / f'{engine}{k}'
                d.mkdir()
                pf = d / 'p.yaml'
                pf.write_text(f'cop_balance_sim:\n  ros__parameters:\n    engine: {engine}\n')
                _, stats = run_scenario(d, d / 'bag', 10.0, resolve([pf]), quiet=True)
                rates[engine].append(stats['real_time_factor'])
    p, j = rates['pybullet'], rates['mujoco']
    print(f'lockstep through the nodes, recording: pybullet {" / ".join(f"{x:.2f}" for x in p)}'
          f' x real time, MuJoCo {" / ".join(f"{x:.2f}" for x in j)}; ratio of the means '
          f'{sum(j) / sum(p):.2f}')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true', help='one pair of node runs')
    args = ap.parse_args()
    print(f'{time.strftime("%Y-%m-%d")}, {os.cpu_count()} cores')
    cross_engine()
    n = solver_iterations()
    print(f'smallest solver iteration count within 1 % of 200: {n}')
    headless_speed(n)
    study_throughput()
    node_rates(1 if args.quick else 3)
    return 0


if __name__ == '__main__':
    sys.exit(main())
