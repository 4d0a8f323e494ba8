"""Real-time scheduling of the thread that computes, as ros2_control_node does it (jazzy
controller_manager/src/ros2_control_node.cpp with realtime_tools): SCHED_FIFO at
``thread_priority``, ``lock_memory`` (mlockall of the current and future pages), ``cpu_affinity``
(the core to run on). Where the system does not allow one (no permission, a container without
CAP_SYS_NICE / CAP_IPC_LOCK) it is reported and the node goes on without it, as
ros2_control_node warns and goes on. No rclpy: a node logs what :func:`configure` returns.

Unlike ros2_control_node's loop, which reads its hardware directly, the nodes here are driven
by their DDS messages: a sample reaches the computing thread through the middleware's reception
threads (Fast DDS: one per transport port, named ``dds.shm.<port>`` and ``dds.udp.<port>``, its
threading model). At normal priority those waited behind the other processes on 2 cores, so the
FIFO thread got its messages late and in bunches; with ``thread_priority`` they get the same
SCHED_FIFO priority (not the core: they run wherever one is free). Fast DDS's own way, the
participant's ``builtin_transports_reception_threads`` settings in its XML profile, has to be
known when the participant is created, before a node has read its parameters.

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


def configure(thread_priority: int, lock_memory: bool, cpu_affinity: int,
              reception_threads_too: bool = True) -> List[Tuple[str, str]]:
    """Apply the settings to the calling thread (priority, affinity) and process (memory), and
    the priority to the middleware's reception threads unless ``reception_threads_too`` is
    false (ros2_control_node's loop, which does not wait for DDS messages, leaves them at
    normal priority); returns (level 'info' | 'warning', message) for each, what was got or
    why not."""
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
        else:
            if reception_threads_too:
                out.append(_prioritize_reception_threads(thread_priority))
    return out


#: Thread names of the middleware's reception threads (Fast DDS's threading model); the
#: shared-memory watchdog, ``dds.shm.wdog``, is not one.
RECEPTION_PREFIXES = ('dds.shm.', 'dds.udp.', 'dds.tcp.')
NOT_RECEPTION = ('dds.shm.wdog',)


def reception_threads() -> List[Tuple[int, str]]:
    """(thread id, name) of this process's middleware reception threads."""
    found = []
    for tid in sorted(os.listdir('/proc/self/task'), key=int):
        try:
            with open(f'/proc/self/task/{tid}/comm') as f:
                name = f.read().strip()
        except OSError:          # the thread ended meanwhile
            continue
        if name.startswith(RECEPTION_PREFIXES) and name not in NOT_RECEPTION:
            found.append((int(tid), name))
    return found


def _prioritize_reception_threads(thread_priority: int) -> Tuple[str, str]:
    """SCHED_FIFO at ``thread_priority`` for the reception threads; what was got."""
    got, refused = [], []
    for tid, name in reception_threads():
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(thread_priority))
            got.append(name)
        except OSError as exc:
            refused.append(f'{name} ({exc.strerror or exc})')
    if refused:
        return ('warning', f'Could not get SCHED_FIFO priority {thread_priority} for the '
                           f'middleware reception threads {", ".join(refused)}; they run at '
                           'normal priority')
    if not got:
        return ('warning', 'no middleware reception threads found (Fast DDS names them '
                           'dds.shm.<port>, dds.udp.<port>): the messages reach the '
                           'computing thread at normal priority')
    return ('info', f'SCHED_FIFO priority {thread_priority} for the middleware reception '
                    f'threads too: {", ".join(got)}')
