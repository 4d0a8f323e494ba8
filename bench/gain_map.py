"""The shipped study (config/studies/gain_map.yaml): which K_p and K_f hold the robot through
the paper scenario, headless on MuJoCo, against the linear model's prediction. Writes
OUT/results.csv, OUT/summary.png and OUT/gain_map.png (docs/gain_map.png is a copy).

The prediction (eqs. 42-43 with law 26 at the shipped K_d): the robot holds when the loop is
stable and the CoP of its linear response to the scenario's largest step (80 mm, from -40 mm)
stays inside what the joint torques can reach, +/-(x_f + ankle_margin l_f) - beyond it a foot
rolls over its edge.

    .venv/bin/python bench/gain_map.py [--out out/gain_map] [--workers N]
"""

import argparse
from pathlib import Path
import sys

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
KD = 14.59          # the shipped K_d (config/cop_balance.yaml)
T = np.linspace(0.0, 3.0, 3001)


def predicted_holds(kp: float, kf: float, lin, reach: float) -> bool:
    from cop_balance_controller.model import closed_loop_poles, cop_step_response
    if max(closed_loop_poles(lin, kp, KD, kf).real) >= 0.0:
        return False
    P = -0.04 + 0.08 * cop_step_response(lin, kp, KD, kf, T)
    return bool(P.min() > -reach and P.max() < reach)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--out', default=str(ROOT / 'out' / 'gain_map'))
    ap.add_argument('--workers', type=int, default=None)
    args = ap.parse_args()
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from cop_balance_controller.model import linearize
    from cop_balance_controller.plants import DoubleSupport
    from cop_balance_sim.robots import default_robot
    from cop_balance_tools.runs.study import run_study
    robot = default_robot()
    lin = linearize(DoubleSupport.reduced_model(robot), 0.0)
    reach = robot.x_f + 0.8 * robot.l_f        # ankle_margin 0.8 (config/cop_balance.yaml)
    rows = run_study(ROOT / 'config' / 'studies' / 'gain_map.yaml', Path(args.out),
                     workers=args.workers)
    ok = [r for r in rows if not r['error']]
    kp = np.array([r['cop_balance_controller.kp'] for r in ok])
    kf = np.array([r['cop_balance_controller.kf'] for r in ok])
    holds = np.array([not r['fell'] for r in ok])
    pred = np.array([predicted_holds(p, f, lin, reach) for p, f in zip(kp, kf)])
    KP = np.logspace(np.log10(4.0), np.log10(500.0), 70)
    KF = np.linspace(50.0, 3700.0, 70)
    region = np.array([[predicted_holds(p, f, lin, reach) for p in KP] for f in KF])
    fig, ax = plt.subplots(figsize=(7.5, 5))
    ax.contourf(KP, KF, region, levels=[-0.5, 0.5, 1.5], colors=['#f4d0d0', '#d8efd8'])
    ax.contour(KP, KF, region.astype(float), levels=[0.5], colors='k', linewidths=1.2)
    ax.scatter(kp[holds], kf[holds], marker='o', s=60, color='tab:green', edgecolors='k',
               label='simulated: holds')
    ax.scatter(kp[~holds], kf[~holds], marker='x', s=60, color='tab:red',
               label='simulated: falls')
    ax.scatter([81.89], [787.5], marker='*', s=220, color='gold', edgecolors='k',
               label='shipped gains', zorder=5)
    ax.set_xscale('log')
    ax.set_xlabel('K_p [N m/rad]')
    ax.set_ylabel('K_f [N m/(m s)]')
    ax.set_title(f'paper scenario, MuJoCo, K_d = {KD}: linear prediction holds (green) / '
                 'falls (red)', fontsize=9)
    ax.legend(fontsize=8, loc='upper right')
    fig.tight_layout()
    fig.savefig(Path(args.out) / 'gain_map.png', dpi=110)
    agree = int((pred == holds).sum())
    print(f'{len(ok)} runs ({len(rows) - len(ok)} errors): {holds.sum()} hold; the linear '
          f'prediction agrees at {agree} of {len(ok)}')
    for p, f, h in zip(kp, kf, holds):
        if predicted_holds(p, f, lin, reach) != h:
            print(f'  differs at K_p = {p}, K_f = {f}: simulated {"holds" if h else "falls"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
