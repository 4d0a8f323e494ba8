"""check-driver against the real sim (passes) and against deliberately broken drivers (each
fault caught, the failing row naming the problem)."""

from pathlib import Path
import subprocess
import sys
import time

import pytest

HERE = Path(__file__).resolve().parents[1]      # tests/: the helper scripts
ROOT = HERE.parent


def check(rate, *extra):
    return subprocess.run([sys.executable, '-m', 'cop_balance_tools.cli', 'check-driver',
                           '--duration', '2', '--rate', str(rate), *extra],
                          capture_output=True, text=True, timeout=120)


def start(cmd):
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    time.sleep(0)  # check-driver itself waits for the publishers on the graph
    return proc


def stop(proc):
    proc.terminate()
    try:
        proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()


def test_sim_in_realtime_mode_passes():
    # As docs/hardware.md runs it: the real-time preset (SCHED_FIFO on core 1, as ros2_control_node
    # schedules its loop), the sim's executable.
    sim = start([str(ROOT / '.venv' / 'bin' / 'sim_node'), '--ros-args', '--params-file',
                 str(ROOT / 'config' / 'cop_balance.yaml'), '--params-file',
                 str(ROOT / 'config' / 'realtime.yaml')])
    try:
        r = check(1000)
    finally:
        stop(sim)
    assert r.returncode == 0, r.stdout + r.stderr
    assert '0 failed' in r.stdout


@pytest.mark.parametrize('fault,row,words', [
    ('none', None, None),
    ('wrong_joint_name', 'joint names', "missing ['right_hip']"),
    ('missing_corner', 'topic /foot_forces/left_outer', 'no publisher'),
    ('stale_stamps', 'stream /joint_states', 'not increasing'),
    ('jumping_stamps', 'stream /joint_states', 'stamp jumps'),
    ('kilonewton', 'total vertical force', 'kN'),
    ('accepts_wrong_length', 'wrong-length command not applied', 'applied'),
    ('best_effort', 'topic /joint_states', 'BEST_EFFORT'),
])
def test_broken_drivers_are_caught(fault, row, words):
    driver = start([sys.executable, str(HERE / 'fake_driver.py'), '--rate', '200',
                    '--fault', fault])
    try:
        r = check(200, *(['--probe-wrong-length'] if fault == 'accepts_wrong_length' else []))
    finally:
        stop(driver)
    if fault == 'none':
        assert r.returncode == 0, r.stdout + r.stderr
        return
    assert r.returncode == 1, r.stdout + r.stderr
    failing = [line for line in r.stdout.splitlines() if line.startswith('FAIL')]
    assert any(row in line and words in line for line in failing), r.stdout
