"""Where the paper's law stops working with real sensors and actuators: each impairment alone,
swept through the ROS nodes (`cop-balance run`, the paper scenario, 10 s each), and the linear
model's predicted stability limits for delay and actuator lag next to the simulated ones.

    .venv/bin/python bench/robustness.py [--out out/robustness] [--only NAME ...]

For each impairment the levels run in increasing severity until the robot falls; a run
*fails* when it misses the paper's targets (settle to 2 mm within 1.0 s after each change of
P_d, stationary error <= 0.5 mm against the CoP the cells report) or unloads an edge
(<= 0.1 N), and *falls* when the report says so or the loop goes unstable (stationary error
above 5 mm). For the delays and the lag the fall is then bisected to 1 ms, and so is the
stability limit of the loop itself: a 20 mm step of P_d, held (far from the polygon's edges),
unstable when it falls or still errs by more than 2 mm at the end of 10 s - next to the linear
model's limit. Prints a markdown table and writes OUT/robustness.json.
"""

import argparse
import json
import math
from pathlib import Path
import shutil
import sys

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'cop_balance_tools'))

ENC = [2 * math.pi / 2 ** b for b in (16, 14, 12, 10, 8, 6)]
#: name -> (sim parameters of a level, levels, unit, what the level is)
SWEEPS = {
    'load_cell_noise_std': (lambda v: {'load_cell_noise_std': v, 'noise_seed': 1},
                            [0.1, 0.3, 1.0, 3.0, 10.0], 'N', 'noise std per cell'),
    'load_cell_bias': (lambda v: {'load_cell_bias': [v, 0.0, 0.0, 0.0]},
                       [0.3, 1.0, 3.0, 10.0, 30.0], 'N', 'offset of the right outer cell'),
    'load_cell_scale_error': (lambda v: {'load_cell_scale_error': [v, 0.0, 0.0, 0.0]},
                              [0.02, 0.05, 0.1, 0.2, 0.4], '', 'gain error of the right outer '
                              'cell'),
    'load_cell_bandwidth_hz': (lambda v: {'load_cell_bandwidth_hz': v},
                               [200.0, 50.0, 20.0, 10.0, 5.0, 2.0, 1.0], 'Hz',
                               'cell + amplifier bandwidth'),
    'load_cell_resolution': (lambda v: {'load_cell_resolution': v},
                             [0.01, 0.05, 0.2, 0.5, 1.0, 2.0, 5.0], 'N', 'quantization step'),
    'encoder_resolution': (lambda v: {'encoder_resolution': v}, ENC, 'rad',
                           'angle step (velocity from the sim)'),
    'finite_difference': (lambda v: {'encoder_resolution': v,
                                     'velocity_source': 'finite_difference'},
                          [2 * math.pi / 2 ** b for b in (24, 22, 20, 18, 16, 14)], 'rad',
                          'angle step, velocity by finite difference'),
    'sensor_delay': (lambda v: {'sensor_delay': v},
                     [0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06], 's', 'sensor delay'),
    'command_delay': (lambda v: {'command_delay': v},
                      [0.005, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06], 's', 'command delay'),
    'actuator_time_constant': (lambda v: {'actuator_time_constant': v},
                               [0.005, 0.01, 0.02, 0.05, 0.08, 0.1, 0.12, 0.15], 's',
                               'actuator lag'),
}
#: The linear model's limit for these (cop_balance_controller.plants.DoubleSupport.limits).
PREDICTED = {'sensor_delay': 'sensor_delay', 'command_delay': 'sensor_delay',
             'actuator_time_constant': 'actuator_time_constant'}


#: The small step of the stability runs: 20 mm at 0.5 s, held (the loop's linear behaviour,
#: far from the support polygon's edges).
SMALL_STEP = {'schedule_times': [0.0, 0.5], 'schedule_positions': [0.0, 0.02]}


def _run(out: Path, name: str, params: dict, tag: str, trajectory: dict = None):
    """One 10 s run through the nodes with these sim (and trajectory) parameters: its metrics,
    or the exception of a run that did not finish."""
    from cop_balance_tools.reports.analysis import write_report
    from cop_balance_tools.commands.run import run_scenario
    from cop_balance_tools.runs.resolve import resolve
    d = out / f'{name}_{tag}'
    if d.exists():
        shutil.rmtree(d)
    d.mkdir(parents=True)
    pf = d / 'params.yaml'
    doc = {'cop_balance_sim': {'ros__parameters': params}}
    if trajectory:
        doc['cop_balance_trajectory'] = {'ros__parameters': trajectory}
    pf.write_text(yaml.safe_dump(doc))
    try:
        bag, _ = run_scenario(d, d / 'bag', 10.0, resolve([pf]), quiet=True)
        m = write_report(bag, d)
    except (RuntimeError, TimeoutError) as exc:  # a run that did not finish: a fall
        return exc
    shutil.rmtree(d / 'bag')                     # keep the report, not 4 MB per run
    return m


def unstable(out: Path, name: str, value: float) -> bool:
    """The 20 mm step with this delay or lag: unstable when the robot falls or the error over
    the last 0.5 s is still above 2 mm (a stable loop has settled to < 0.01 mm by then)."""
    make = SWEEPS[name][0]
    m = _run(out, name, make(value), f'stability_{value:.4f}', SMALL_STEP)
    if isinstance(m, Exception):
        return True
    return bool(m['fell'] or m['max_tail_mean_abs_error_mm'] > 2.0)


def stability_limit(out: Path, name: str, predicted: float) -> float:
    """The simulated stability limit of the small-step loop, bisected to 1 ms from a bracket
    around the linear model's prediction."""
    lo, hi = 0.5 * predicted, 1.5 * predicted
    if unstable(out, name, lo):
        lo = 0.0
    if not unstable(out, name, hi):
        return math.inf
    while hi - lo > 0.001:
        mid = round(0.5 * (lo + hi), 4)
        u = unstable(out, name, mid)
        print(f'  stability {name} {mid:.4f}: unstable {u}', flush=True)
        lo, hi = (lo, mid) if u else (mid, hi)
    return hi


def run_level(out: Path, name: str, params: dict, tag: str) -> dict:
    """One run of the paper scenario through the nodes with these sim parameters; its
    verdict and metrics."""
    m = _run(out, name, params, tag)
    if isinstance(m, Exception):
        return {'params': params, 'fails': True, 'falls': True, 'error': str(m)[:300]}
    tail = m['max_tail_mean_abs_error_mm']
    falls = bool(m['fell'] or tail > 5.0 or m['desired_changes'] < 3)
    fails = bool(falls or m['max_settling_time_s'] > 1.0 or tail > 0.5 or m['edge_lifted'])
    return {'params': params, 'fails': fails, 'falls': falls,
            'settle_s': m['max_settling_time_s'], 'tail_mm': tail,
            'min_edge_N': m['min_edge_force_N'], 'fell': m['fell']}


def sweep(out: Path, name: str, predicted: dict) -> dict:
    make, levels, unit, what = SWEEPS[name]
    rows, first_fail, first_fall, last_stable, last_good = [], None, None, 0.0, None
    for v in levels:
        r = run_level(out, name, make(v), f'{v:.6g}')
        r['level'] = v
        rows.append(r)
        print(f'{name} {v:.6g} {unit}: fails {r["fails"]}, falls {r["falls"]} '
              f'({r.get("settle_s")}, {r.get("tail_mm")})', flush=True)
        if r['fails'] and first_fail is None:
            first_fail = v
        if not r['fails'] and first_fail is None:
            last_good = v
        if r['falls']:
            first_fall = v
            break
        last_stable = v
    result = {'name': name, 'unit': unit, 'what': what, 'runs': rows, 'first_fail': first_fail,
              'first_fall': first_fall, 'last_good': last_good}
    if name in PREDICTED and first_fall is not None:
        lo, hi = last_stable, first_fall          # bisect the paper scenario's fall
        while hi - lo > 0.001:
            mid = round(0.5 * (lo + hi), 4)
            r = run_level(out, name, make(mid), f'bisect_{mid:.4f}')
            print(f'  bisect {mid:.4f}: falls {r["falls"]}', flush=True)
            lo, hi = (lo, mid) if r['falls'] else (mid, hi)
        result['fall_limit'] = hi
    if name in PREDICTED:
        result['stability_limit'] = stability_limit(out, name, predicted[PREDICTED[name]])
    return result


def predictions() -> dict:
    from cop_balance_controller.plants import Hardware, PLANTS
    from cop_balance_sim.robots import default_robot
    from cop_balance_tools.commands.gains import controller_values
    plant, robot, values = PLANTS['double_support'], default_robot(), controller_values()
    return plant.limits(plant.law_params(values, robot), Hardware.of(values), robot)


def table(results, predicted) -> str:
    lines = ['| impairment (alone) | meets the targets up to | first fails at | falls at '
             '(paper scenario) | linear model\'s limit | simulated limit (20 mm step) |',
             '|---|---|---|---|---|---|']
    for r in results:
        def fmt(v, never='never'):
            if v is None:
                return f'{never} (swept to {r["runs"][-1]["level"]:.4g} {r["unit"]})'
            return f'{v:.4g} {r["unit"]}'
        pred = predicted.get(PREDICTED.get(r['name'], ''), None)
        sim = r.get('stability_limit')
        p_text = '' if pred is None else f'{pred * 1e3:.1f} ms'
        s_text = '' if sim is None else f'{sim * 1e3:.1f} ms'
        if sim is not None and pred is not None:
            s_text += f' ({(sim / pred - 1) * 100:+.0f} %)'
        fall = fmt(r['first_fall'])
        if r.get('fall_limit') is not None:
            fall = f'{r["fall_limit"] * 1e3:.1f} ms (bisected)'
        good = '-' if r['last_good'] is None else f'{r["last_good"]:.4g} {r["unit"]}'
        lines.append(f'| {r["what"]} (`{r["name"]}`) | {good} | {fmt(r["first_fail"])} | '
                     f'{fall} | {p_text} | {s_text} |')
    return '\n'.join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--out', default=str(ROOT / 'out' / 'robustness'))
    ap.add_argument('--only', nargs='+', default=None, choices=list(SWEEPS))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    predicted = predictions()
    results = [sweep(out, n, predicted) for n in (args.only or SWEEPS)]
    (out / 'robustness.json').write_text(json.dumps({'predicted': predicted,
                                                    'results': results}, indent=2))
    print(table(results, predicted))
    return 0


if __name__ == '__main__':
    sys.exit(main())
