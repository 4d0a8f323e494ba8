#!/usr/bin/env python3
"""Real-time mode figures (not pass/fail): `cop-balance run` with the sim in real time
(config/realtime.yaml), the whole graph on this machine.

1. Five consecutive 10 s runs at 1 kHz with recording: fell, settling time, tail error, deadline
   misses and command latency (the sim's accounting: from the publication of a sample to the
   step that applies the command answering it), the controller's skipped stale samples.
2. The rates 250, 500, 1000 and 2000 Hz, with and without recording (5 s each): miss rate and
   latency, i.e. how the cost grows with the rate and the highest rate held without misses.

Usage: .venv/bin/python bench/realtime.py [--runs 5] [--duration 10] [--rates 250 500 1000 2000]
"""

import argparse
import json
from pathlib import Path
import re
import subprocess
import sys
import tempfile

ROOT = Path(__file__).resolve().parents[1]
COP_BALANCE = str(Path(sys.executable).parent / 'cop-balance')
TIMING = re.compile(r'realtime: (\d+) deadline misses in (\d+) commanded steps \(([\d.]+) %\), '
                    r'command latency p50 ([\d.na]+) ms, p99 ([\d.na]+) ms, max ([\d.na]+) ms')


def run(duration: float, rate_hz: float, record: bool) -> dict:
    out = Path(tempfile.mkdtemp(prefix='cop_rt_'))
    params = out / 'rate.yaml'
    params.write_text(f'cop_balance_sim:\n  ros__parameters:\n    rate_hz: {rate_hz}\n'
                      f'cop_balance_controller:\n  ros__parameters:\n'
                      f'    nominal_rate_hz: {rate_hz}\n')
    cmd = [COP_BALANCE, 'run', '--out', str(out / 'run'), '--duration', str(duration),
           '--params-file', str(ROOT / 'config' / 'realtime.yaml'), '--params-file',
           str(params)] + ([] if record else ['--no-record'])
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=ROOT)
    if proc.returncode != 0:
        raise RuntimeError(proc.stdout[-2000:] + proc.stderr[-2000:])
    log = (out / 'run' / 'logs' / 'cop_balance_sim.log').read_text()
    misses, steps, pct, p50, p99, mx = TIMING.search(log).groups()
    row = {'rate_hz': rate_hz, 'record': record, 'deadline_misses': int(misses),
           'commanded_steps': int(steps), 'miss_pct': float(pct), 'latency_p50_ms': float(p50),
           'latency_p99_ms': float(p99), 'latency_max_ms': float(mx)}
    if record:
        m = json.loads((out / 'run' / 'metrics.json').read_text())
        row.update(fell=m['fell'], settle_s=m['max_settling_time_s'],
                   tail_mm=m['max_tail_mean_abs_error_mm'],
                   skipped_stale=m.get('controller_samples', {}).get('skipped_stale_samples'))
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--runs', type=int, default=5)
    ap.add_argument('--duration', type=float, default=10.0)
    ap.add_argument('--rates', type=float, nargs='+', default=[250.0, 500.0, 1000.0, 2000.0])
    args = ap.parse_args()
    rows = []
    print('| run | fell | settle [s] | tail [mm] | misses | miss rate | latency p50 / p99 / max '
          '[ms] | stale skipped |')
    print('|---|---|---|---|---|---|---|---|')
    for k in range(args.runs):
        r = run(args.duration, 1000.0, True)
        rows.append(r)
        print(f"| {k + 1} | {r['fell']} | {r['settle_s']:.3f} | {r['tail_mm']:.4f} | "
              f"{r['deadline_misses']} of {r['commanded_steps']} | {r['miss_pct']:.2f} % | "
              f"{r['latency_p50_ms']:.3f} / {r['latency_p99_ms']:.3f} / "
              f"{r['latency_max_ms']:.3f} | {r['skipped_stale']} |", flush=True)
    ok = sum(1 for r in rows if not r['fell'] and r['settle_s'] <= 1.0 and r['tail_mm'] <= 0.5)
    print(f'{ok} of {len(rows)} runs met the targets (no fall, settle <= 1.0 s, tail <= 0.5 mm)')
    print()
    print('| rate [Hz] | recording | miss rate | latency p50 / p99 / max [ms] |')
    print('|---|---|---|---|')
    for rate in args.rates:
        for record in (True, False):
            r = run(min(args.duration, 5.0), rate, record)
            rows.append(r)
            print(f"| {rate:g} | {'yes' if record else 'no'} | {r['miss_pct']:.2f} % "
                  f"({r['deadline_misses']} of {r['commanded_steps']}) | "
                  f"{r['latency_p50_ms']:.3f} / {r['latency_p99_ms']:.3f} / "
                  f"{r['latency_max_ms']:.3f} |", flush=True)
    print(json.dumps(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
