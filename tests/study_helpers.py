"""Task runners for the study tests, importable by pool and Dask worker processes."""

import os

from cop_balance_tools.runs.study import run_task


def crash_or_run(task: dict) -> dict:
    """A worker that dies (as a segfaulting simulator would) on tasks marked ``crash``."""
    if task['values'].get('crash'):
        os._exit(3)
    return run_task({**task, 'values': {k: v for k, v in task['values'].items()
                                        if k != 'crash'}})
