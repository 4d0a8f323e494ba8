"""One run at a time writes into an output folder: ``OUT/.cop_balance_run.lock``, an
exclusive ``flock`` the run holds while it writes (node logs, parameter files, bag, figure,
metrics). Two runs with the same ``--out`` overwrote each other's logs and bags (the first
ended in a timeout that named nothing); a second run is refused at once with the folder and
the run that holds it. The kernel drops the lock when its process ends however it ends, so
the lock file a crashed run leaves behind blocks nobody: only a living holder does.
"""

from contextlib import contextmanager
import fcntl
import json
import os
from pathlib import Path
import sys
import time
from typing import Dict, Iterator

LOCK_NAME = '.cop_balance_run.lock'

#: The folders this process holds, and how often (a run inside a run - compare's runs, the
#: report after run's nodes - takes the lock it holds already).
_held: Dict[Path, list] = {}


class OutputBusy(RuntimeError):
    """Another run is writing into the folder."""


@contextmanager
def hold_output(out) -> Iterator[Path]:
    """Create ``out`` and hold its lock for the ``with`` block; raises OutputBusy naming the
    folder and the run that holds it (its pid, command line and start time)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    key = out.resolve()
    if key in _held:
        _held[key][1] += 1
        try:
            yield out
        finally:
            _held[key][1] -= 1
        return
    path = key / LOCK_NAME
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = _read(fd)
        os.close(fd)
        raise OutputBusy(
            f'{out} is being written by another run ({_describe(holder)}); wait for it to '
            'end, or give this run its own folder with --out') from None
    # Ours: who holds it, for the next run that finds it held.
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps({'pid': os.getpid(), 'command': ' '.join(sys.argv),
                              'started': time.strftime('%Y-%m-%d %H:%M:%S')}).encode(), 0)
    _held[key] = [fd, 1]
    try:
        yield out
    finally:
        _held[key][1] -= 1
        if _held[key][1] == 0:
            del _held[key]
            os.close(fd)                 # releases the lock (the file stays, harmless)


def _read(fd: int) -> dict:
    try:
        return json.loads(os.pread(fd, 4096, 0).decode() or '{}')
    except (OSError, ValueError):
        return {}


def _describe(holder: dict) -> str:
    if not holder:
        return 'a run that has not said who it is yet'
    return (f"pid {holder.get('pid')}, started {holder.get('started')}: "
            f"{holder.get('command')}")
