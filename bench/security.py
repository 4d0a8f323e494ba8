#!/usr/bin/env python3
"""What SROS2 costs the loop (figures, not pass/fail): `cop-balance run` unsecured, secured with
the authenticate governance (authentication and access control) and secured with encrypt
(sros2's default: data, metadata and discovery encrypted), interleaved, in the secured venv
(tests/genuine.py's secure_venv: Fast DDS with DDS-Security, built from ../shared/ros2-security
where it is missing; unsecured runs there use the same libraries with security off).

1. Lockstep, the paper scenario: the loop's rate [x real time], the samples in the bag (of the
   10001 the sim published) and the messages the middleware reported lost to the recorder.
2. Real time at 1 kHz (config/realtime.yaml): deadline misses and command latency p50 / p99
   (the sim's accounting), samples in the bag, fell.

    .venv/bin/python bench/security.py [--rounds 3] [--duration 10]
"""

import argparse
import json
from pathlib import Path
import re
import subprocess
import sys
import tempfile

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests'))
TIMING = re.compile(r'realtime: (\d+) deadline misses in (\d+) commanded steps \(([\d.]+) %\), '
                    r'command latency p50 ([\d.na]+) ms, p99 ([\d.na]+) ms')
KINDS = ('unsecured', 'authenticate', 'encrypt')


def run(venv: Path, kind: str, realtime: bool, duration: float, keystore: Path) -> dict:
    from cop_balance_tools.runs.launcher import ros_environment
    out = Path(tempfile.mkdtemp(prefix=f'cop_sec_{kind}_')) / 'run'
    cmd = [str(venv / 'bin' / 'cop-balance'), 'run', '--out', str(out), '--duration',
           str(duration), '--quiet']
    if realtime:
        cmd += ['--params-file', str(ROOT / 'config' / 'realtime.yaml')]
    if kind != 'unsecured':
        cmd += ['--secure', str(keystore), '--governance', kind]
    from genuine import other_venv_env
    env = ros_environment(other_venv_env())
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=ROOT, env=env)
    if p.returncode != 0:
        raise RuntimeError(p.stdout[-2000:] + p.stderr[-2000:])
    m = json.loads((out / 'metrics.json').read_text())
    row = {'kind': kind, 'realtime': realtime, 'rate': m['loop'].get('real_time_factor'),
           'samples': m['samples'], 'lost': m['loop'].get('recorder_lost'), 'fell': m['fell'],
           'settle_s': m['max_settling_time_s']}
    if realtime:
        found = TIMING.search((out / 'logs' / 'cop_balance_sim.log').read_text())
        misses, steps, pct, p50, p99 = found.groups()
        row.update(miss_pct=float(pct), latency_p50_ms=float(p50), latency_p99_ms=float(p99))
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--rounds', type=int, default=3)
    ap.add_argument('--duration', type=float, default=10.0)
    args = ap.parse_args()
    from genuine import secure_venv
    venv = secure_venv()
    keystore = Path(tempfile.mkdtemp(prefix='cop_sec_keystore_')) / 'keystore'
    rows = []
    print('| round | mode | security | loop rate | samples | lost | misses | latency p50 / p99 '
          '| settle | fell |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    for k in range(args.rounds):
        for realtime in (False, True):
            for kind in KINDS:
                r = run(venv, kind, realtime, args.duration, keystore)
                rows.append(r)
                rt = (f"{r['miss_pct']:.2f} % | {r['latency_p50_ms']:.2f} / "
                      f"{r['latency_p99_ms']:.2f} ms") if realtime else '| '
                rate = f"{r['rate']:.2f} x" if r['rate'] else '-'
                print(f"| {k + 1} | {'real time 1 kHz' if realtime else 'lockstep'} | {kind} | "
                      f"{rate} | {r['samples']} | {r['lost']} | {rt} | "
                      f"{r['settle_s']:.3f} s | {r['fell']} |", flush=True)
    print(json.dumps(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
