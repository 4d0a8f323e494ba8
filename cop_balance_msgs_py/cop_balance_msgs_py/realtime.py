"""Real-time scheduling of the thread that computes, as ros2_control_node does it (jazzy
controller_manager/src/ros2_control_node.cpp with realtime_tools): SCHED_FIFO at
``thread_priority``, ``lock_memory`` (mlockall of the current and future pages), ``cpu_affinity``
(the core to run on). Where the system does not allow one (no permission, a container without
CAP_SYS_NICE / CAP_IPC_LOCK) it is reported and the node goes on without it, as
ros2_control_node warns and goes on. No rclpy: a node logs what :func:`configure` returns.

PARAMS: the three parameters with ros2_control_node's names; read-only (applied at start).
Defaults differ from ros2_control_node's (priority 50, memory locked on a real-time kernel):
0 / off / none, so a run on a desktop changes nothing unless a parameter file asks
(config/realtime.yaml and config/hardware.yaml do).
"""

import ctypes
import ctypes.util
import os
from typing import List, Tuple

from cop_balance_msgs_py.paramspec import ParamSpec

MCL_CURRENT, MCL_FUTURE = 1, 2     # <sys/mman.h>

PARAMS = (
    ParamSpec('thread_priority', 0, 'SCHED_FIFO priority of the thread that computes (1-99; '
              '0: normal scheduling), as ros2_control_node\'s', '', (0, 99), read_only=True),
    ParamSpec('lock_memory', False, 'lock the process\'s memory (mlockall: no page faults '
              'in the loop), as ros2_control_node\'s', read_only=True),
    ParamSpec('cpu_affinity', -1, 'run on this CPU core (-1: any), as ros2_control_node\'s',
              '', (-1, 1023), read_only=True),
)


def has_realtime_kernel() -> bool:
    """A PREEMPT_RT kernel (realtime_tools::has_realtime_kernel: /sys/kernel/realtime is 1)."""
    try:
        with open('/sys/kernel/realtime') as f:
            return f.read().strip() == '1'
    except OSError:
        return False


def configure(thread_priority: int, lock_memory: bool,
              cpu_affinity: int) -> List[Tuple[str, str]]:
    """Apply the settings to the calling thread (priority, affinity) and process (memory);
    returns (level 'info' | 'warning', message) for each, what was got or why not."""
    out = []
    if cpu_affinity >= 0:
        try:
            os.sched_setaffinity(0, {cpu_affinity})
            out.append(('info', f'CPU affinity: core {cpu_affinity}'))
        except OSError as exc:
            out.append(('warning', f'Unable to set the CPU affinity to core {cpu_affinity}: '
                                   f'{exc.strerror or exc}; running on any core'))
    if lock_memory:
        libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            out.append(('info', 'memory locked (mlockall MCL_CURRENT | MCL_FUTURE)'))
        else:
            err = ctypes.get_errno()
            out.append(('warning', f'Unable to lock the memory: {os.strerror(err)}; running '
                                   'with paging'))
    if thread_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(thread_priority))
            kernel = 'a real-time kernel' if has_realtime_kernel() else \
                'not a real-time kernel: latencies are not bounded'
            out.append(('info', f'SCHED_FIFO priority {thread_priority} ({kernel})'))
        except OSError as exc:
            out.append(('warning', f'Could not get SCHED_FIFO priority {thread_priority} '
                                   f'({exc.strerror or exc}: no permission or a container '
                                   'without CAP_SYS_NICE?); running without real-time '
                                   'priority'))
    return out
