"""Estimation under real sensors: the filter-only design against the sway observer, swept over
load-cell noise, encoder resolution and sensor delay, graded by the CoP of the load cells and by
the sim's true CoP (headless loop: the nodes' backend, impairments and law, no DDS).

    .venv/bin/python bench/estimation.py            # markdown table (about 1 min)
    .venv/bin/python bench/estimation.py --json F   # the rows as JSON too

Every row starts from config/realistic.yaml at the upper levels: cell noise 0.1 N per cell,
the preset's biases and scale errors (one draw within 0.3 N and 2 %), 14-bit encoders with
finite-difference velocity, 2 ms sensor and command delay, 5 ms actuator lag; one level is
changed per row. The designs differ only in the estimation: ``filters`` (6 Hz
low-pass of phi_dot, the encoders' phi) and ``observer`` (SwayObserver, triple pole at
-15 1/s); both keep the preset's gains and its 6 Hz CoP filter.

A row passes (``ok``) when the cells' CoP settles into +/-2 mm within 1.0 s after every change,
its stationary error is <= 0.5 mm and no edge lifts, and the true CoP settles into +/-2 mm of
P_d within 1.0 s too, with a stationary error within 0.5 mm of what the cells' bias and scale
imply (analysis.bias_implied_offset; 0.89 mm for the preset's cells, bench/cell_errors.py:
where the implied offset nears 2 mm no controller that sees only these cells can settle the
true CoP).
"""

import argparse
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

DESIGNS = {
    'filters': {'velocity_filter_hz': 6.0, 'observer_pole': 0.0},
    'observer': {'velocity_filter_hz': 0.0, 'observer_pole': 15.0},
}
UPPER = {'load_cell_noise_std': 0.1}
#: (what varies, its values, the sim parameters of a value, how it is printed)
SWEEPS = (
    ('cell noise [N]', (0.02, 0.05, 0.1, 0.15, 0.2), lambda v: {'load_cell_noise_std': v},
     lambda v: f'{v:g}'),
    ('encoder bits', (10, 12, 14, 16, 18),
     lambda v: {'encoder_resolution': 2 * math.pi / 2 ** v}, lambda v: str(v)),
    ('sensor delay [ms]', (0.0, 2.0, 5.0, 10.0, 15.0), lambda v: {'sensor_delay': v / 1e3},
     lambda v: f'{v:g}'),
)


def passes(m: dict) -> bool:
    t = m['true']
    cells = (m['max_settling_time_s'] <= 1.0 and m['all_settled_within_1s']
             and m['max_tail_mean_abs_error_mm'] <= 0.5 and not m['edge_lifted']
             and not m['fell'])
    true = (t['max_settling_time_s'] <= 1.0 and t['all_settled_within_1s']
            and t['max_tail_mean_abs_error_mm'] <= t['bias_implied_offset_mm'] + 0.5)
    return bool(cells and true)


def run(sim: dict, design: str, duration: float = 10.0) -> dict:
    from cop_balance_tools.runs.headless import run_metrics
    ctrl = dict(DESIGNS[design])
    if 'sensor_delay' in sim:        # the controller's stability check knows the hardware
        ctrl['sensor_delay'] = sim['sensor_delay']
    m = run_metrics([ROOT / 'config' / 'realistic.yaml'], duration,
                    {'cop_balance_sim': {**UPPER, **sim}, 'cop_balance_controller': ctrl})
    t = m['true']
    return {'settle_s': m['max_settling_time_s'], 'steady_mm': m['max_tail_mean_abs_error_mm'],
            'true_settle_s': t['max_settling_time_s'],
            'true_steady_mm': t['max_tail_mean_abs_error_mm'],
            'implied_mm': t['bias_implied_offset_mm'], 'min_edge_N': m['min_edge_force_N'],
            'ok': passes(m)}


def rows(progress=print):
    out = []
    for what, values, sim_of, fmt in SWEEPS:
        for v in values:
            row = {'varied': what, 'value': fmt(v)}
            for design in DESIGNS:
                row[design] = run(sim_of(v), design)
            progress(f'{what} {fmt(v)}: ' + ', '.join(
                f'{d} {"ok" if row[d]["ok"] else "FAILS"}' for d in DESIGNS))
            out.append(row)
    return out


def first_failure(rows_, what: str, design: str) -> str:
    """The first value of a sweep (in the order of harder: more noise, fewer bits, more delay)
    at which the design fails, or 'none'."""
    values = [r for r in rows_ if r['varied'] == what]
    if what == 'encoder bits':
        values = values[::-1]
    bad = [r['value'] for r in values if not r[design]['ok']]
    return bad[0] if bad else 'none'


def table(rows_) -> str:
    cols = ('settle_s', 'steady_mm', 'true_settle_s', 'true_steady_mm', 'implied_mm')
    head = ['varied', 'value'] + [f'{d} {c}' for d in DESIGNS for c in cols + ('ok',)]
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for r in rows_:
        cells = [r['varied'], r['value']]
        for d in DESIGNS:
            cells += [f'{r[d][c]:.3g}' for c in cols] + ['yes' if r[d]['ok'] else '**no**']
        lines.append('| ' + ' | '.join(cells) + ' |')
    lines.append('')
    for what, *_ in SWEEPS:
        lines.append(f'first failure, {what}: ' + ', '.join(
            f'{d} {first_failure(rows_, what, d)}' for d in DESIGNS))
    return '\n'.join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--json', default=None, help='also write the rows to this file')
    args = ap.parse_args()
    r = rows(progress=lambda text: print(text, file=sys.stderr))
    print(table(r))
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=1) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
