#!/usr/bin/env python3
"""What the observers cost the lockstep loop: `cop-balance run` (10 s, 1 kHz, lockstep) with
the recorder and the markers node against the same loop without them (``--no-record``, which
also drops the markers node), in interleaved pairs so that both see the same machine.

For each recorded run it also prints what the observers have to deliver: messages the
middleware reported lost to the recorder, the samples in the bag (unique joint-state stamps,
of 10001) against the controller's state and commands, and the markers' rate in the run's sim
time. And where the time goes: each node process's share of one core (user + system CPU time
read from /proc while the run goes, from 3 s after the sim started to the last reading with
every node still running).

    .venv/bin/python bench/observers.py [--pairs 3] [--duration 10]
"""

import argparse
import json
from pathlib import Path
import re
import statistics
import subprocess
import sys
import tempfile
import time

from proc_cpu import children_cpu

ROOT = Path(__file__).resolve().parents[1]
COP_BALANCE = ROOT / '.venv' / 'bin' / 'cop-balance'


def _cpu_of_children(parent: int) -> dict:
    """{node module: user + system CPU time [s]} of the node processes ``parent`` started."""
    return {args[args.index(b'-m') + 1].decode().rsplit('.', 1)[-1]: cpu
            for args, cpu in children_cpu(parent) if b'-m' in args}


def run(duration: float, record: bool) -> dict:
    """One `cop-balance run`: its rate [x real time], each node's share of a core and,
    recorded, what the bag holds."""
    out = Path(tempfile.mkdtemp(prefix='cop_observers_')) / 'run'
    cmd = [str(COP_BALANCE), 'run', '--out', str(out), '--duration', str(duration)]
    if not record:
        cmd.append('--no-record')
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = last = None
    while proc.poll() is None:
        time.sleep(0.25)
        cpu = _cpu_of_children(proc.pid)
        now = time.monotonic()
        if 'sim_node' in cpu:
            if first is None:
                first = (now + 3.0, None)
            elif first[1] is None and now >= first[0]:
                first = (now, cpu)
            elif first[1] is not None and set(cpu) >= set(first[1]):
                # Only while every node runs: `run` stops them one after the other at the
                # end, and a node already gone has no reading to share out.
                last = (now, cpu)
    stdout, stderr = proc.communicate(timeout=900)
    if proc.returncode != 0:
        raise RuntimeError(stdout[-2000:] + stderr[-2000:])
    result = {'rate': float(re.search(r'\(([\d.]+) x real time', stdout).group(1))}
    if first and first[1] is not None and last is not None:
        window = last[0] - first[0]
        result['core_share'] = {m: round((last[1][m] - first[1].get(m, 0.0)) / window, 3)
                                for m in last[1] if m in first[1]}
    if record:
        from cop_balance_msgs_py import (TOPIC_COMMANDS, TOPIC_CONTROLLER_STATE,
                                         TOPIC_JOINT_STATES, TOPIC_MARKERS)
        from cop_balance_tools.bags.bag import bag_info, read_messages
        counts = {t['topic']: t['count'] for t in bag_info(out / 'bag')['topics']}
        stamps = {bytes(data[4:12]) for _, _, _, data in
                  read_messages(out / 'bag', [TOPIC_JOINT_STATES])}
        log = (out / 'logs' / 'cop_balance_recorder.log').read_text()
        result.update(
            lost=int(re.search(r'(\d+) reported lost', log).group(1)),
            samples=len(stamps), states=counts.get(TOPIC_CONTROLLER_STATE, 0),
            commands=counts.get(TOPIC_COMMANDS, 0),
            markers_hz=counts.get(TOPIC_MARKERS, 0) / duration)
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--pairs', type=int, default=3)
    parser.add_argument('--duration', type=float, default=10.0)
    args = parser.parse_args()
    rows = {'observers': [], 'none': []}
    for k in range(args.pairs):
        # Both orders, so that a drift of the machine does not favour one side.
        for name in (('observers', 'none') if k % 2 == 0 else ('none', 'observers')):
            r = run(args.duration, name == 'observers')
            rows[name].append(r)
            print(f'pair {k + 1}, {name}: {json.dumps(r)}', flush=True)
    with_, without = (statistics.mean(r['rate'] for r in rows[n]) for n in ('observers', 'none'))
    rec = rows['observers']
    # Each pair's own figure too: the machine's speed drifts between pairs (by more than the
    # observers' cost on a shared VM), so the spread says how far one pair can be trusted.
    per_pair = sorted(100 * (1 - o['rate'] / n['rate'])
                      for o, n in zip(rows['observers'], rows['none']))
    print(f'lockstep {args.duration:g} s at 1 kHz, {args.pairs} interleaved pairs: with recorder '
          f'and markers {with_:.2f} x real time, without {without:.2f} x: '
          f'{100 * (1 - with_ / without):.1f} % slower (per pair {per_pair[0]:.1f} to '
          f'{per_pair[-1]:.1f} %; target: within 15 %)')
    print(f'recorded runs: lost {[r["lost"] for r in rec]}, samples in the bag '
          f'{[r["samples"] for r in rec]} (states {[r["states"] for r in rec]}, commands '
          f'{[r["commands"] for r in rec]}), markers {[round(r["markers_hz"], 1) for r in rec]}'
          ' Hz of sim time (target >= 20)')
    for name in rows:
        shares = [r['core_share'] for r in rows[name] if 'core_share' in r]
        if shares:
            mean = {m: statistics.mean(s.get(m, 0.0) for s in shares) for m in shares[0]}
            print(f'{name}: share of one core, mean of {len(shares)} runs: ' + ', '.join(
                f'{m} {v:.2f}' for m, v in sorted(mean.items(), key=lambda kv: -kv[1])) +
                f'; all {sum(mean.values()):.2f} of 2')
    print(json.dumps(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
