#!/usr/bin/env python3
"""The project's recorder against the genuine rosbag2 recorder (figures, not pass/fail): the
same lockstep `cop-balance run` (the paper scenario, 1 kHz) recorded by the one, then by the
other (``--recorder rosbag2``: ``ros2 bag record`` behind the same start gate), in interleaved
pairs so that both see the same machine. rosbag2 from ../shared/rosbag2 where ``ros2 bag`` is
not installed.

For each run: the loop's rate [x real time]; the recorder's share of one core (its process's
user + system CPU time over the run's wall time, read from /proc at the end of the run); what
its bag lacks - per 1 kHz topic, samples of the 10001 the sim published (unique stamps), and
the controller's states and commands against the samples it computed; the bag's size.

    .venv/bin/python bench/recorders.py [--pairs 5] [--duration 10]
"""

import argparse
import json
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

from proc_cpu import children_cpu

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests'))
STREAMS = ('/joint_states', '/foot_forces/right_outer', '/foot_forces/right_inner',
           '/foot_forces/left_inner', '/foot_forces/left_outer', '/clock', '/sim/true_cop',
           '/cop_balance_controller/state', '/effort_controller/commands', '/cop/measured')


def _recorder_cpu(parent: int) -> float:
    """User + system CPU time [s] of the recorder process under ``parent`` (either kind)."""
    for args, cpu in children_cpu(parent):
        if b'cop_balance_tools.nodes.recorder_node' in args or b'record' in args:
            return cpu
    return float('nan')


def run(kind: str, duration: float, env) -> dict:
    from cop_balance_msgs_py.cdr import header_stamp_ns
    from cop_balance_tools.bags.bag import bag_info, read_messages
    out = Path(tempfile.mkdtemp(prefix=f'cop_rec_{kind}_')) / 'run'
    cmd = [str(ROOT / '.venv' / 'bin' / 'cop-balance'), 'run', '--out', str(out), '--duration',
           str(duration), '--quiet', '--recorder', kind]
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env)
    cpu = float('nan')
    while proc.poll() is None:
        time.sleep(0.2)
        seen = _recorder_cpu(proc.pid)
        if seen == seen:                       # the last reading before it stopped
            cpu = seen
    wall = time.monotonic() - t0
    text = proc.stdout.read()
    if proc.returncode != 0:
        raise RuntimeError(text[-3000:])
    m = json.loads((out / 'metrics.json').read_text())
    bag = out / 'bag'
    stamps = {}
    for k, (topic, _, _, data) in enumerate(read_messages(bag, STREAMS)):
        # Each starts with its stamp (a header's, or the Clock's time); the commands have
        # none (one per computed sample: counted).
        key = k if topic == '/effort_controller/commands' else header_stamp_ns(data)
        stamps.setdefault(topic, set()).add(key)
    expected = int(round(duration * 1000)) + 1
    lost = {t: expected - len(stamps.get(t, ())) for t in STREAMS}
    size = sum(f.stat().st_size for f in bag.iterdir())
    return {'kind': kind, 'rate': m['loop']['real_time_factor'],
            'recorder_core_share': cpu / wall, 'lost': lost,
            'messages': bag_info(bag)['messages'], 'bag_MB': size / 2**20}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--pairs', type=int, default=5)
    ap.add_argument('--duration', type=float, default=10.0)
    args = ap.parse_args()
    from genuine import environment
    env = environment('rosbag2')
    rows = []
    print('| pair | recorder | loop rate | recorder share of a core | samples missing per '
          'stream (of the sim\'s) | messages | bag |')
    print('|---|---|---|---|---|---|---|')
    for k in range(args.pairs):
        for kind in ('project', 'rosbag2'):
            r = run(kind, args.duration, env)
            rows.append(r)
            missing = ', '.join(f'{t.rsplit("/", 1)[-1]} {n}' for t, n in r['lost'].items()
                                if n)
            print(f"| {k + 1} | {kind} | {r['rate']:.2f} x | {r['recorder_core_share']:.2f} | "
                  f"{missing or 'none'} | {r['messages']} | {r['bag_MB']:.1f} MB |", flush=True)
    for kind in ('project', 'rosbag2'):
        mine = [r for r in rows if r['kind'] == kind]
        print(f'{kind}: loop rate median {statistics.median(r["rate"] for r in mine):.2f} x, '
              f'recorder share median '
              f'{statistics.median(r["recorder_core_share"] for r in mine):.2f}, missing '
              f'{sum(sum(r["lost"].values()) for r in mine)} messages in {len(mine)} runs')
    print(json.dumps(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
