#!/usr/bin/env python3
"""The controller behind a ros2_control stack (figures, not pass/fail): the genuine Jazzy
controller manager (mock_components, its broadcasters and effort controller; built from
../shared/ros2-cpp where it is not installed) and the imitation (tests/ros2_control_driver.py,
the MuJoCo robot) side by side, interleaved, at each update rate.

Each run is ``cop-balance run --no-sim --params-file config/hardware.yaml --duration D`` against
the stack, with the controller's nominal rate set to the update rate. From the bag and the
controller's closing line:

* periods: the update periods between the controller's first and last sample (their stamps'
  span over the period, plus one); joint states: those the controller took (computed, skipped
  as stale, dropped as incomplete) - the periods less the overruns' missed cycles and the
  joint-state broadcaster's skipped messages;
* complete: samples complete by the controller's rule (computed + skipped as stale), a share
  of the joint states; commanded: samples computed (one command each), a share of the
  complete;
* latency: a sample's age when the controller sent its command - node time (the wall clock
  the stacks stamp with) less the joint-state stamp (p50 / p99, the controller's closing line)
  [ms];
* the controller manager's "Overrun detected!" warnings (throttled to one a second) and the
  missed cycles they name.

The controller manager's loop runs at normal priority (thread_priority 0, as in the tests) or,
with --fifo, SCHED_FIFO 50 as ros2_control_node sets where it may.

Usage: .venv/bin/python bench/ros2_control.py [--rates 250 500 1000] [--runs 1] [--duration 10]
       [--fifo]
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
COP_BALANCE = str(Path(sys.executable).parent / 'cop-balance')


def run(kind: str, rate: float, duration: float, fifo: bool) -> dict:
    from cop_balance_tools.bags.bag import read_decoded
    out = Path(tempfile.mkdtemp(prefix=f'cop_r2c_{kind}_'))
    params = out / 'rate.yaml'
    params.write_text(f'cop_balance_controller:\n  ros__parameters:\n'
                      f'    nominal_rate_hz: {rate}\n')
    cmd = [COP_BALANCE, 'run', '--no-sim', '--params-file', str(ROOT / 'config' / 'hardware.yaml'),
           '--params-file', str(params), '--duration', str(duration), '--out', str(out / 'run')]
    if kind == 'genuine':
        from ros2_control_stack import GenuineStack
        with GenuineStack(rate=rate, thread_priority=50 if fifo else 0) as stack:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=ROOT)
            overruns = stack.overruns()
    else:
        from ros2_control_driver import DriverProcess
        driver = DriverProcess('--rate', str(rate))
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=ROOT)
        finally:
            log = driver.stop()
        overruns = [int(x) for x in re.findall(r'missed cycles : (\d+)', log)]
    if proc.returncode != 0:
        raise RuntimeError(proc.stdout[-2000:] + proc.stderr[-2000:])
    ctrl = (out / 'run' / 'logs' / 'cop_balance_controller.log').read_text()
    n, dropped, stale = (int(x) for x in re.search(
        r'(\d+) samples; .*dropped incomplete (\d+), skipped stale (\d+)', ctrl).groups())
    age50, age99 = (int(x) * 1e-3 for x in re.search(
        r'sample age at its command p50 (\d+) us, p99 (\d+) us', ctrl).groups())
    msgs = read_decoded(out / 'run' / 'bag', ['/cop_balance_controller/state'])
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
              for _, m in msgs['/cop_balance_controller/state']]
    periods = int(round((max(stamps) - min(stamps)) * rate * 1e-9)) + 1
    complete = n + stale
    seen = complete + dropped
    return {'kind': kind, 'rate_hz': rate, 'periods': periods, 'joint_states': seen,
            'complete': complete, 'complete_pct': 100.0 * complete / max(seen, 1),
            'commanded': n, 'commanded_pct': 100.0 * n / max(complete, 1),
            'dropped_incomplete': dropped,
            'latency_p50_ms': age50, 'latency_p99_ms': age99,
            'overrun_warnings': len(overruns), 'overrun_missed_cycles': int(sum(overruns))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--rates', type=float, nargs='+', default=[250.0, 500.0, 1000.0])
    ap.add_argument('--runs', type=int, default=1)
    ap.add_argument('--duration', type=float, default=10.0)
    ap.add_argument('--fifo', action='store_true',
                    help='the controller manager\'s loop at SCHED_FIFO 50 (default: normal)')
    args = ap.parse_args()
    print('| stack | rate [Hz] | periods | joint states | complete | commanded | latency p50 / '
          'p99 [ms] | overrun warnings (missed cycles) |')
    print('|---|---|---|---|---|---|---|---|')
    rows = []
    for _ in range(args.runs):
        for rate in args.rates:
            for kind in ('genuine', 'imitation'):          # interleaved, side by side
                r = run(kind, rate, args.duration, args.fifo)
                rows.append(r)
                print(f"| {kind} | {rate:.0f} | {r['periods']} | {r['joint_states']} | "
                      f"{r['complete']} ({r['complete_pct']:.1f} %) | {r['commanded']} "
                      f"({r['commanded_pct']:.1f} %) | {r['latency_p50_ms']:.2f} / "
                      f"{r['latency_p99_ms']:.2f} | {r['overrun_warnings']} "
                      f"({r['overrun_missed_cycles']}) |", flush=True)
    print(json.dumps(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
