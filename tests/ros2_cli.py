"""The genuine ROS 2 tools (upstream jazzy ros2cli, launch, colcon) for the tests: where
``ros2`` is not on PATH they are installed into this venv from ../shared/ros2-tools (its
install.sh, about 75 s the first time); where neither exists the caller skips, with a warning
that says the tools were NOT tested."""

import os
from pathlib import Path
import shutil
import subprocess
import sys
import warnings

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOLS = ROOT.parent / 'shared' / 'ros2-tools'
VENV_BIN = Path(sys.executable).parent


def have_ros2() -> bool:
    return shutil.which('ros2', path=f'{VENV_BIN}{os.pathsep}{os.environ.get("PATH", "")}') \
        is not None


def ensure_ros2() -> None:
    """The genuine ros2 CLI in this venv (installed here if need be), or skip the test."""
    if have_ros2():
        return
    if not (TOOLS / 'install.sh').is_file():
        warnings.warn('the genuine ros2 CLI and launch were NOT tested: no ros2 on PATH '
                      'and no ../shared/ros2-tools')
        pytest.skip('no ros2 on PATH and no ../shared/ros2-tools to install it from')
    p = subprocess.run([str(TOOLS / 'install.sh'), str(VENV_BIN.parent)], cwd=ROOT,
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
