"""cop_balance_msgs_py.realtime: the scheduling settings ros2_control_node applies, what a node
gets and what it says where the system refuses (then it goes on)."""

import os
import subprocess
import sys

from cop_balance_msgs_py import realtime


def test_settings_are_applied_to_the_calling_thread():
    """In a child process (the settings would otherwise apply to the test runner): as root here,
    SCHED_FIFO, the priority and the core are what the kernel then reports."""
    code = ('import os; from cop_balance_msgs_py.realtime import configure; '
            'print(configure(10, False, 0)); '
            'print(os.sched_getscheduler(0) == os.SCHED_FIFO, os.sched_getparam(0).sched_priority,'
            ' sorted(os.sched_getaffinity(0)))')
    p = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    if os.geteuid() != 0:
        assert 'Could not get SCHED_FIFO' in p.stdout    # refused: said, and not raised
        return
    said, got = p.stdout.splitlines()
    assert 'SCHED_FIFO priority 10' in said and 'CPU affinity: core 0' in said
    assert got == 'True 10 [0]'


def test_a_refusal_is_a_warning_not_an_error(monkeypatch):
    def refuse(*_):
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    monkeypatch.setattr(os, 'sched_setaffinity', refuse)
    out = realtime.configure(50, False, 1)
    assert [level for level, _ in out] == ['warning', 'warning']
    assert 'running without real-time priority' in out[1][1]
    assert 'running on any core' in out[0][1]


def test_defaults_change_nothing():
    assert realtime.configure(0, False, -1) == []
    names = {s.name: s.default for s in realtime.PARAMS}
    assert names == {'thread_priority': 0, 'lock_memory': False, 'cpu_affinity': -1}
