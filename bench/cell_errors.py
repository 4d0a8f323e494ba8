"""The load cells' errors of config/realistic.yaml: which bias and scale pattern, and what it
implies for the true CoP.

A controller that sees only its cells holds *their* CoP at P_d; the true CoP then sits off by
what the cells' biases and scale errors imply (analysis.bias_implied_offset). This draws
patterns uniformly within the preset's levels (bias +/-0.3 N and scale error +/-2 % per cell,
seeded), scores each against the forces of one headless run of the preset without cell errors,
and prints the distribution, the worst aligned pattern, and the median draw (rounded to
0.01 N and 0.1 %): the preset's pattern, a typical robot rather than the worst one.

    .venv/bin/python bench/cell_errors.py [--draws 1000] [--seed 1]
"""

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

BIAS = 0.3      # [N] per cell, the preset's upper level
SCALE = 0.02    # per cell, the preset's upper level


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--draws', type=int, default=1000)
    ap.add_argument('--seed', type=int, default=1)
    args = ap.parse_args()
    from cop_balance_tools.reports.analysis import bias_implied_offset, compute_metrics
    from cop_balance_tools.runs.headless import parameter_values, run
    values = parameter_values([ROOT / 'config' / 'realistic.yaml'], {'cop_balance_sim': {
        'load_cell_bias': [0.0] * 4, 'load_cell_scale_error': [0.0] * 4}})
    s = run(values, 10.0)
    segments = compute_metrics(s)['segments']

    def implied(bias, scale) -> float:
        return bias_implied_offset(s, segments, bias, scale)

    rng = np.random.default_rng(args.seed)
    draws = [(rng.uniform(-BIAS, BIAS, 4), rng.uniform(-SCALE, SCALE, 4))
             for _ in range(args.draws)]
    offsets = np.array([implied(b, k) for b, k in draws])
    worst = max(((implied(np.array(b) * BIAS, np.array(k) * SCALE), b, k) for b, k in
                 itertools.product(itertools.product((-1, 1), repeat=4), repeat=2)),
                key=lambda w: w[0])
    median = int(np.argsort(offsets)[len(offsets) // 2])
    bias = np.round(draws[median][0], 2)
    scale = np.round(draws[median][1], 3)
    shipped = parameter_values([ROOT / 'config' / 'realistic.yaml'])['cop_balance_sim']
    print(f'{args.draws} uniform draws (seed {args.seed}) within bias +/-{BIAS} N, scale '
          f'+/-{SCALE * 100:g} % per cell: implied true-CoP offset [mm] '
          + ', '.join(f'p{p} {np.percentile(offsets, p):.2f}' for p in (5, 25, 50, 75, 95))
          + f', max {offsets.max():.2f}')
    print(f'worst aligned pattern: bias {[BIAS * b for b in worst[1]]} N, scale '
          f'{[SCALE * k for k in worst[2]]}: {worst[0]:.2f} mm')
    print(f'median draw (rounded): load_cell_bias: {bias.tolist()}, load_cell_scale_error: '
          f'{scale.tolist()}: {implied(bias, scale):.2f} mm')
    print(f"config/realistic.yaml: load_cell_bias: {shipped['load_cell_bias']}, "
          f"load_cell_scale_error: {shipped['load_cell_scale_error']}: "
          f"{implied(shipped['load_cell_bias'], shipped['load_cell_scale_error']):.2f} mm")
    return 0


if __name__ == '__main__':
    sys.exit(main())
