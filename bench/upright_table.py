"""The theorem of section 2 in simulation: gain sets just inside / outside conditions (5)-(7),
predicted (linearized loop) vs simulated (pybullet) outcome and rate. Prints a Markdown table
(the one in docs/laws.md).

    .venv/bin/python bench/upright_table.py [--duration 8]
"""

import argparse
import sys

from cop_balance_tools.runs.upright_study import table


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--duration', type=float, default=8.0, help='sim time per gain set [s]')
    args = ap.parse_args()
    rows = table(args.duration)
    print('| gain set | K_p | K_d | K_f | (5) | (6) | (7) | predicted | dominant pole | '
          'simulated | measured rate | rate error |')
    print('|---|---|---|---|---|---|---|---|---|---|---|---|')
    ok = True
    for r in rows:
        c = r['conditions']
        dom = r['dominant_pole']
        rate = r['measured_rate']
        err = r['rate_error']
        agree = r['predicted'] == r['simulated'] and err == err and err <= 0.2
        ok &= agree
        print(f"| {r['set']} | {r['kp']:.3f} | {r['kd']:.3f} | {r['kf']:.4f} | "
              + ' | '.join('yes' if c[k] else 'NO' for k in ('5', '6', '7'))
              + f" | {r['predicted']} | {dom.real:+.3f}{dom.imag:+.3f}j | {r['simulated']} | "
              f"{'-' if rate is None else f'{rate:+.3f}'} 1/s | "
              f"{'-' if err != err else f'{err * 100:.1f} %'} |")
    print(f'\nall predicted outcomes reproduced, rates within 20 %: {ok}')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
