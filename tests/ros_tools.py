"""Spinning helpers shared by the in-process ROS tests."""

import time


def spin_until(executor, predicate, timeout=15.0):
    """Spin until ``predicate()``; False if ``timeout`` s pass first."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=0.005)
    return True


def spin_for(executor, seconds):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.005)
