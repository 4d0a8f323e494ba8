"""Run the fault-injection matrix and print its summary.

The matrix is tests/node/test_faults.py, tests/e2e/test_faults_*.py and
tests/node/test_isolation.py (real node processes over DDS);
the summary says what was tried, how many times, the reaction, and the measured numbers.
`make test` runs the matrix through this script, as docs/faults.md shows it (tests/conftest.py,
FaultMatrixOnce), not a second time on its own.

    .venv/bin/python bench/fault_report.py [--json out/faults.json]

Exit code: 0 when every row passed, 1 otherwise.
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile

ROOT = Path(__file__).resolve().parents[1]
FILES = ['tests/node/test_faults.py', 'tests/e2e/test_faults_sim.py',
         'tests/e2e/test_faults_recording.py', 'tests/node/test_isolation.py']
KEYS = ('section', 'row', 'tried', 'reaction', 'passed', 'test')


def failures(junit: Path):
    """(test id, first line of the failure) of every failed or erroring test."""
    import xml.etree.ElementTree as ET
    if not junit.exists():
        return []
    out = []
    for case in ET.parse(junit).getroot().iter('testcase'):
        for bad in list(case.findall('failure')) + list(case.findall('error')):
            name = f"{case.get('classname', '').replace('.', '/')}.py::{case.get('name')}"
            out.append((name, (bad.get('message') or '').splitlines()[0][:160]))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--json', default=None, help='also keep the rows in this JSON file')
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'faults.json'
        env = dict(os.environ, COP_BALANCE_FAULT_REPORT=str(path))
        junit = Path(tmp) / 'junit.xml'
        r = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                            f'--junitxml={junit}', *FILES], cwd=ROOT, env=env,
                           capture_output=True, text=True)
        rows = json.loads(path.read_text()) if path.exists() else []
        failed = failures(junit)
    summary = [ln for ln in r.stdout.splitlines() if ' passed' in ln or ' failed' in ln]
    section = None
    for row in rows:
        if row['section'] != section:
            section = row['section']
            print(f'\n## {section}')
            print(f"      {'fault':44} {'tried':>6}  reaction / numbers")
        numbers = ', '.join(f'{k}={v}' for k, v in row.items() if k not in KEYS)
        print(f"PASS  {row['row']:44} {row['tried']:>6}  {row['reaction']}"
              + (f' [{numbers}]' if numbers else ''))
    if failed:
        print('\n## failed (no row written: the test stopped at its assertion)')
        for name, message in failed:
            print(f'FAIL  {name}: {message}')
    inputs = [x for x in rows if x['section'] == 'controller inputs']
    tried = sum(x['tried'] for x in inputs if x['row'] != 'all of the above')
    nonfinite = sum(x.get('nonfinite', 0) for x in rows)
    lost = {x['row']: x.get('lost_ms', x.get('lost')) for x in rows
            if 'lost_ms' in x or 'lost' in x}
    print(f'\nbad controller inputs tried: {tried} in {len(inputs) - 1} kinds; '
          f'non-finite commands: {nonfinite}')
    print('losses in the crash and burst tests: '
          + ', '.join(f'{k}: {v}' + (' ms' if 'SIGKILL' in k else ' messages')
                      for k, v in lost.items()))
    print(f"rows: {len(rows)} passed, {len(failed)} failed; pytest: "
          f"{summary[-1] if summary else r.stdout[-2000:]}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rows, indent=1))
    if r.returncode != 0:
        print(r.stdout[-5000:], file=sys.stderr)
    return 0 if r.returncode == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
