"""The real-time settings on a real Fast DDS participant (cop_balance_msgs_py.realtime): the
middleware's reception threads, which hand a node its messages, get the computing thread's
SCHED_FIFO priority."""

import ast
import json
import os
import subprocess
import sys


def test_the_middleware_reception_threads_get_the_priority_too():
    """A child process with a real rclpy node (Fast DDS 2.14.5 of the wheels: the reception
    threads are named dds.shm.<port> and dds.udp.<port>, as its threading model says): with a
    priority, they run SCHED_FIFO at it as well; the shared-memory watchdog, the event thread
    and Python's threads are left alone. Without a priority nothing changes."""
    code = '''if True:
        import os, rclpy
        from rclpy.node import Node
        from cop_balance_msgs_py.realtime import configure, reception_threads
        rclpy.init()
        node = Node('realtime_probe')
        before = {tid: os.sched_getscheduler(tid) for tid, _ in reception_threads()}
        print(configure(10, False, -1))
        names = {}
        for tid in os.listdir('/proc/self/task'):
            with open(f'/proc/self/task/{tid}/comm') as f:
                names[int(tid)] = f.read().strip()
        fifo = sorted(n for t, n in names.items()
                      if os.sched_getscheduler(t) == os.SCHED_FIFO and t != os.getpid())
        print(sorted(names.values()))
        print(fifo)
        print(set(before.values()) == {os.SCHED_OTHER})
        node.destroy_node()
        rclpy.shutdown()
    '''
    p = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    said, names, fifo, were_normal = p.stdout.splitlines()
    if os.geteuid() != 0:
        assert 'Could not get SCHED_FIFO' in said
        return
    assert were_normal == 'True'
    fifo = ast.literal_eval(fifo)
    assert fifo and all(n.startswith(('dds.shm.', 'dds.udp.')) for n in fifo), (fifo, names)
    assert 'dds.shm.wdog' not in fifo and 'dds.shm.wdog' in names
    assert any(n.startswith('dds.shm.') for n in fifo)
    assert any(n.startswith('dds.udp.') for n in fifo)
    assert 'for the middleware reception threads too' in said


def test_a_loop_that_does_not_wait_for_dds_leaves_them_alone():
    """ros2_control_node's loop (the test driver's): FIFO for the calling thread only."""
    code = '''if True:
        import json, os, rclpy
        from rclpy.node import Node
        from cop_balance_msgs_py.realtime import configure, reception_threads
        rclpy.init()
        node = Node('realtime_probe')
        print(configure(10, False, -1, reception_threads_too=False))
        threads = reception_threads()
        print(json.dumps([len(threads), sorted({os.sched_getscheduler(t) for t, _ in threads}),
                          os.sched_getscheduler(0) == os.SCHED_FIFO]))
        node.destroy_node()
        rclpy.shutdown()
    '''
    p = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    said, got = p.stdout.splitlines()
    assert 'reception' not in said
    n, policies, fifo = json.loads(got)
    assert n > 0 and policies == [os.SCHED_OTHER]
    assert fifo == (os.geteuid() == 0)
