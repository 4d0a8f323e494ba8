"""Parameter studies: many headless runs (:mod:`cop_balance_tools.runs.headless`) over a grid or a
random sample of parameters, on a local process pool or a Dask distributed cluster.

A SPEC (YAML)::

    duration: 6.0
    base: {cop_balance_sim: {ros__parameters: {engine: mujoco}}}     # like a params file
    grid:                                                            # every combination
      cop_balance_controller.kp: [40.0, 80.0, 160.0]
      cop_balance_sim.external_force_x: [-4.9, 0.0, 4.9]
    # or: random: {n: 200, seed: 1, ranges: {cop_balance_controller.kp: [40.0, 160.0]}}

Every run is a task ``{'index', 'values': {'node.param': value}, 'duration', 'base',
'params_files'}``; :func:`run_task` turns it into a row (the varied values, the report's
scalar metrics, ``error``): a run that raises is a row with its error, and so is a task whose
worker died (locally the worker is replaced; Dask retries on other workers as its
``allowed-failures`` says, then reports it).
"""

import itertools
import random
import time
from pathlib import Path
from typing import Callable, Dict, List, Sequence

import yaml

from cop_balance_tools.runs.progress import Progress

#: The report's metrics in a study row (analysis.compute_metrics: of the load cells' CoP, the
#: true_ ones of the sim's true CoP), then the run's speed.
METRICS = ('max_settling_time_s', 'max_tail_mean_abs_error_mm',
           'max_abs_error_after_settling_mm', 'max_excursion_mm', 'true_max_settling_time_s',
           'true_max_tail_mean_abs_error_mm', 'fell', 'edge_lifted',
           'min_edge_force_N', 'effort_rms_Nm', 'phi_left_plateau', 'phi_right_plateau',
           'total_force_at_rest_N', 'real_time_factor')


class SpecError(ValueError):
    pass


def load_spec(path) -> dict:
    spec = yaml.safe_load(Path(path).read_text()) or {}
    if not isinstance(spec, dict):
        raise SpecError(f'{path}: a study spec is a mapping (duration, base, grid | random)')
    unknown = set(spec) - {'duration', 'base', 'grid', 'random', 'params_files'}
    if unknown:
        raise SpecError(f'{path}: unknown keys {sorted(unknown)}')
    if ('grid' in spec) == ('random' in spec):
        raise SpecError(f'{path}: give exactly one of grid and random')
    duration = spec.get('duration', 10.0)
    if not isinstance(duration, (int, float)) or not duration > 0:
        raise SpecError(f'{path}: duration must be > 0 s, got {duration!r}')
    for key in (spec.get('grid') or spec['random'].get('ranges') or {}):
        if key.count('.') != 1:
            raise SpecError(f'{path}: {key!r} is not NODE.PARAMETER')
    return spec


def tasks_of(spec: dict) -> List[dict]:
    """One task per run of the spec (grid: every combination in order; random: uniform
    samples of the ranges, seeded)."""
    common = {'duration': float(spec.get('duration', 10.0)), 'base': spec.get('base') or {},
              'params_files': list(spec.get('params_files') or [])}
    if 'grid' in spec:
        keys = list(spec['grid'])
        combos = [dict(zip(keys, c)) for c in itertools.product(*(spec['grid'][k]
                                                                  for k in keys))]
    else:
        r = spec['random']
        rng = random.Random(r.get('seed', 0))
        ranges = r['ranges']
        combos = [{k: rng.uniform(*ranges[k]) for k in ranges} for _ in range(int(r['n']))]
    return [{'index': i, 'values': v, **common} for i, v in enumerate(combos)]


def overrides_of(task: dict) -> Dict[str, dict]:
    """{node: {parameter: value}}: the spec's base, then the task's values."""
    out: Dict[str, dict] = {}
    for node, section in (task['base'] or {}).items():
        out.setdefault(node, {}).update((section or {}).get('ros__parameters') or {})
    for key, value in task['values'].items():
        node, name = key.split('.')
        out.setdefault(node, {})[name] = value
    return out


def run_task(task: dict) -> dict:
    """The row of one task (never raises: an error is the row's ``error``)."""
    from cop_balance_tools.runs.headless import run_metrics
    row = {'index': task['index'], **task['values']}
    try:
        m = run_metrics(task['params_files'], task['duration'], overrides_of(task))
        m.update({'true_' + k: v for k, v in m.get('true', {}).items()})
        row.update({k: m.get(k) for k in METRICS}, error='')
    except Exception as exc:                      # the run's own error, as data
        row.update({k: None for k in METRICS}, error=f'{type(exc).__name__}: {exc}')
    return row


def run_local(tasks: Sequence[dict], workers: int, runner: Callable = run_task,
              progress: Progress = None) -> List[dict]:
    """The rows of the tasks on ``workers`` worker processes. Each worker is a pool of its
    own, so a worker that dies (a crashing simulator) costs only the task it ran - a row
    with that error - and is replaced."""
    from collections import deque
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool
    import multiprocessing
    ctx = multiprocessing.get_context('spawn')

    def new_pool():
        return ProcessPoolExecutor(max_workers=1, mp_context=ctx)
    queue, running, rows = deque(tasks), {}, {}
    idle = [new_pool() for _ in range(max(1, min(workers, len(tasks))))]
    try:
        while queue or running:
            while idle and queue:
                pool, t = idle.pop(), queue.popleft()
                running[pool.submit(runner, t)] = (t, pool)
            done, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for f in done:
                t, pool = running.pop(f)
                try:
                    row = f.result()
                except BrokenProcessPool:
                    pool.shutdown(wait=False)
                    pool = new_pool()
                    row = _error_row(t, 'the worker process died running it')
                idle.append(pool)
                rows[t['index']] = row
                if progress:
                    progress.update(row)
    finally:
        for pool in idle + [p for _, p in running.values()]:
            pool.shutdown(wait=False, cancel_futures=True)
    return [rows[t['index']] for t in tasks]


def run_dask(tasks: Sequence[dict], address, runner: Callable = run_task,
             progress: Progress = None) -> List[dict]:
    """The rows of the tasks on a Dask distributed cluster (``address``: a scheduler address
    or a ``Client``). A task whose workers died (Dask's KilledWorker) is a row with that
    error."""
    from dask.distributed import as_completed, Client
    client = address if isinstance(address, Client) else Client(address)
    try:
        futures = {client.submit(runner, t, pure=False, key=f'cop-balance-run-{t["index"]}-'
                                 f'{time.time_ns()}'): t for t in tasks}
        rows = {}
        for f in as_completed(list(futures)):
            t = futures[f]
            try:
                row = f.result()
            except Exception as exc:              # KilledWorker, lost connection, ...
                row = _error_row(t, f'{type(exc).__name__}: {exc}')
            rows[t['index']] = row
            if progress:
                progress.update(row)
    finally:
        if client is not address:
            client.close()
    return [rows[t['index']] for t in tasks]


def _error_row(task: dict, error: str) -> dict:
    return {'index': task['index'], **task['values'], **{k: None for k in METRICS},
            'error': error}


def write_csv(rows: Sequence[dict], path: Path, varied: Sequence[str]) -> None:
    import csv
    columns = ['index', *varied, *METRICS, 'error']
    with open(path, 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow({c: r.get(c) for c in columns})


def summary_figure(rows: Sequence[dict], varied: Sequence[str], path: Path) -> None:
    """The stationary error, settling time and falls over the first two varied parameters
    (one: curves; random samples: scatter)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    ok = [r for r in rows if not r.get('error')]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    x_key = varied[0]
    y_key = varied[1] if len(varied) > 1 else None
    for ax, metric, label in ((axes[0], 'max_tail_mean_abs_error_mm', 'stationary error [mm]'),
                              (axes[1], 'max_settling_time_s', 'settling time [s]')):
        x = np.array([r[x_key] for r in ok], float)
        v = np.array([np.nan if r[metric] is None else r[metric] for r in ok], float)
        fell = np.array([bool(r['fell']) for r in ok])
        if y_key is None:
            order = np.argsort(x)
            ax.plot(x[order], v[order], 'o-')
            ax.set_xlabel(x_key)
            ax.set_ylabel(label)
        else:
            y = np.array([r[y_key] for r in ok], float)
            shown = np.log10(np.maximum(v, 1e-6)) if 'error' in metric else v
            sc = ax.scatter(x, y, c=shown, s=90, cmap='viridis', marker='s')
            fig.colorbar(sc, ax=ax, label=('log10 ' if 'error' in metric else '') + label)
            ax.scatter(x[fell], y[fell], marker='x', color='r', s=90, label='fell')
            if fell.any():
                ax.legend(loc='upper right', fontsize=8)
            ax.set_xlabel(x_key)
            ax.set_ylabel(y_key)
        ax.grid(alpha=0.3)
        ax.set_title(label)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_study(spec_path, out: Path, workers: int = None, scheduler=None,
              progress: bool = True) -> List[dict]:
    """Run a spec; write OUT/results.csv and OUT/summary.png; return the rows."""
    import os
    spec = load_spec(spec_path)
    tasks = tasks_of(spec)
    if not tasks:
        raise SpecError(f'{spec_path}: no runs')
    varied = list(tasks[0]['values'])
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    bar = Progress(len(tasks)) if progress else None
    if scheduler:
        rows = run_dask(tasks, scheduler, progress=bar)
    else:
        rows = run_local(tasks, workers or os.cpu_count() or 1, progress=bar)
    write_csv(rows, out / 'results.csv', varied)
    summary_figure(rows, varied, out / 'summary.png')
    return rows
