"""One run at a time in an output folder (cop_balance_tools/runs/output_lock.py): a living
holder refuses the next run with its pid and command, a dead one (however it ended) blocks
nobody, and a run inside a run takes the lock it holds."""

import json
import signal
import subprocess
import sys

import pytest

from cop_balance_tools.runs.output_lock import hold_output, LOCK_NAME, OutputBusy

HOLDER = '''
import sys, time
from cop_balance_tools.runs.output_lock import hold_output
with hold_output(sys.argv[1]):
    print('holding', flush=True)
    time.sleep(600)
'''


def _holder(out):
    """A process holding ``out`` (it says so once it does)."""
    p = subprocess.Popen([sys.executable, '-c', HOLDER, str(out)], stdout=subprocess.PIPE,
                         text=True)
    assert p.stdout.readline().strip() == 'holding'
    return p


def test_a_living_holder_refuses_the_next_run_by_pid_and_folder(tmp_path):
    out = tmp_path / 'run'
    p = _holder(out)
    try:
        with pytest.raises(OutputBusy) as err:
            with hold_output(out):
                pass
        said = str(err.value)
        assert said.startswith(f'{out} is being written by another run (pid {p.pid}, '), said
        assert '--out' in said
    finally:
        p.kill()
        p.wait()


@pytest.mark.parametrize('how', [signal.SIGKILL, signal.SIGINT])
def test_a_dead_holders_lock_file_blocks_nobody(tmp_path, how):
    out = tmp_path / 'run'
    p = _holder(out)
    p.send_signal(how)
    p.wait()
    assert (out / LOCK_NAME).exists()          # left behind
    with hold_output(out):
        holder = json.loads((out / LOCK_NAME).read_text())
        assert holder['pid'] != p.pid


def test_a_run_inside_a_run_takes_the_lock_it_holds(tmp_path):
    out = tmp_path / 'run'
    with hold_output(out):
        with hold_output(out):          # run_scenario inside cmd_run
            pass
        # still held by this process: another process is refused
        r = subprocess.run([sys.executable, '-c', HOLDER, str(out)], capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 1 and 'OutputBusy' in r.stderr, r.stderr
    p = _holder(out)                    # released at the outer block's end
    p.kill()
    p.wait()
