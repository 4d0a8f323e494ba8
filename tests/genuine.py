"""The genuine C++ parts a ROS 2 user runs beside the project, for the tests that meet them:
ros2_control (controller_manager, the broadcasters, the effort controller, mock_components, the
spawner, ``ros2 control``; and ros-controls' topic-based hardware components) and rosbag2
(``ros2 bag``, rosbag2_py).

Where the part is already installed (a full ROS 2 install: ``ros2_control_node`` resp.
``ros2 bag`` found), the tests use it as it is. Otherwise it is built from ../shared with its own
``install.sh`` (each README gives the time; the build is cached per machine, so a second call is
a no-op of a few seconds) and the environment its install prints is taken. Where neither exists
(a user's clone has no ../shared) the test skips, with a warning that names what was NOT
tested.
"""

import os
from pathlib import Path
import shutil
import subprocess
from typing import Dict
import warnings

import pytest

from ros2_cli import ensure_ros2, ROOT, VENV_BIN

SHARED = ROOT.parent / 'shared'

#: part -> (its install.sh under ../shared, what shows it is installed, what it is)
PARTS = {
    'ros2_control': ('ros2-cpp/install.sh', 'controller_manager',
                     'the genuine ros2_control (controller_manager, broadcasters, spawner)'),
    'ros2_control_topics': ('ros2-cpp/extra/install.sh', 'cm_topic_hardware_component',
                            'ros-controls\' topic-based hardware components'),
    'rosbag2': ('rosbag2/install.sh', 'rosbag2_py', 'the genuine rosbag2 (ros2 bag)'),
}

_cache: Dict[str, Dict[str, str]] = {}


def _installed(package: str, env: Dict[str, str]) -> bool:
    """The ament package is found in ``env`` (a full ROS install, or a sourced prefix)."""
    p = subprocess.run([str(VENV_BIN / 'ros2'), 'pkg', 'prefix', package], env=env,
                       capture_output=True, text=True, timeout=120)
    return p.returncode == 0


def environment(part: str) -> Dict[str, str]:
    """The environment in which ``part`` (PARTS) runs: this one where it is installed, else
    the one its ../shared install.sh prints to source (building it the first time on a
    machine). Skips the test, loudly, where neither is there."""
    if part in _cache:
        return dict(_cache[part])
    script, package, what = PARTS[part]
    ensure_ros2()
    env = dict(os.environ)
    env['PATH'] = f'{VENV_BIN}{os.pathsep}{env.get("PATH", "")}'
    if not _installed(package, env):
        install = SHARED / script
        if not install.is_file():
            warnings.warn(f'{what} was NOT tested: not installed here, and no ../shared/{script} '
                          'to build it from')
            pytest.skip(f'{what} is not installed and ../shared/{script} is missing')
        # Its last line on stdout is the line to source (the build is cached per machine).
        p = subprocess.run([str(install), str(VENV_BIN.parent)], cwd=ROOT,
                           capture_output=True, text=True, timeout=3600)
        assert p.returncode == 0, f'{install} failed:\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}'
        line = p.stdout.strip().splitlines()[-1]
        assert line.startswith('. '), f'{install} printed no line to source: {line!r}'
        dump = subprocess.run(['bash', '-c', f'. {VENV_BIN}/activate && {line} && env -0'],
                              cwd=ROOT, capture_output=True, timeout=120, env=env)
        assert dump.returncode == 0, dump.stderr.decode()[-2000:]
        env = dict(kv.split('=', 1) for kv in dump.stdout.decode().split('\0') if '=' in kv)
        assert _installed(package, env), f'{what}: {package} not found after {line}'
        env['COP_BALANCE_GENUINE_SETUP'] = line
    _cache[part] = env
    return dict(env)


def available(part: str):
    """:func:`setup_line` of ``part``, or None (with the warning) where it cannot be had: for a
    test that runs several things and leaves out only what needs the part."""
    try:
        return setup_line(part)
    except pytest.skip.Exception:
        return None


def setup_line(part: str) -> str:
    """The shell line that sets ``part``'s environment up ('' where it is installed already),
    for a bash session of the documented commands."""
    return environment(part).get('COP_BALANCE_GENUINE_SETUP', '')


SECURE_VENV = ROOT / '.venv-secure'


def other_venv_env(base=None) -> Dict[str, str]:
    """This environment for a process of another venv: without the library path and the flag
    that the PyPI ROS wheels' start-up set in this process (a child inherits them, and the
    other venv's Python then loads this venv's Fast DDS and rmw - a secured node fails with
    "This Fast DDS version doesn't have the security libraries")."""
    env = dict(os.environ if base is None else base)
    for key in ('LD_LIBRARY_PATH', '_ROS_WHEELS_BOOTSTRAP_COMPLETE'):
        env.pop(key, None)
    return env


def secure_venv() -> Path:
    """A venv of its own for the secured tests (ros2-security's install.sh replaces Fast DDS
    and the rmw inside the venv it is given): the project's pinned requirements and packages,
    the ros2 tools, then Fast DDS with DDS-Security and sros2 from ../shared/ros2-security
    (about 13 min the first time on a machine, a swap of 13 s after; a few minutes for the
    venv). Returns the venv; skips loudly where neither an installed sros2 nor
    ../shared/ros2-security is there."""
    script = SHARED / 'ros2-security' / 'install.sh'
    stamp = SECURE_VENV / '.cop_balance-secure-stamp'
    if stamp.is_file() and any(SECURE_VENV.glob('.ros2-security-*')):
        return SECURE_VENV
    if not script.is_file():
        warnings.warn('SROS2 (a Fast DDS with DDS-Security, sros2) was NOT tested: no '
                      '../shared/ros2-security to build it from')
        pytest.skip('no ../shared/ros2-security to build the secured venv from')
    import sys

    def sh(*cmd, timeout=3600):
        p = subprocess.run([str(c) for c in cmd], cwd=ROOT, capture_output=True, text=True,
                           timeout=timeout, env=other_venv_env())
        assert p.returncode == 0, f'{cmd}:\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}'
    py = SECURE_VENV / 'bin' / 'python'
    if not py.exists():
        sh(sys.executable, '-m', 'venv', SECURE_VENV)
    sh(py, '-m', 'pip', 'install', '--quiet', '--disable-pip-version-check', '-c',
       'constraints.txt', '-r', 'requirements.txt')
    packages = ('cop_balance_msgs_py', 'cop_balance_sim', 'cop_balance_controller',
                'cop_balance_tools')
    sh(py, '-m', 'pip', 'install', '--quiet', '--disable-pip-version-check', '--no-deps',
       '--no-build-isolation', *sum((['-e', f'./{p}'] for p in packages), []))
    for pkg in packages:       # the console scripts, as the Makefile links them
        for exe in (SECURE_VENV / 'lib' / pkg).glob('*'):
            link = SECURE_VENV / 'bin' / exe.name
            if exe.is_file() and not link.exists():
                link.symlink_to(Path('..') / 'lib' / pkg / exe.name)
    sh(SHARED / 'ros2-tools' / 'install.sh', SECURE_VENV)
    sh(script, SECURE_VENV)
    stamp.write_text('ready\n')
    return SECURE_VENV


def workspace_setup() -> str:
    """The shell line that puts this checkout's colcon workspace on a full-ROS shell, as the
    manual's first full-ROS block does (``colcon build && . install/setup.sh``): built here
    when it is not (about 20 s), so that ``ros2 run cop_balance_...`` finds the packages."""
    ensure_ros2()
    if not (ROOT / 'install' / 'setup.sh').is_file():
        p = subprocess.run(['bash', '-c', f'. {VENV_BIN}/activate && colcon build'], cwd=ROOT,
                           capture_output=True, text=True, timeout=900)
        assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return f'. {VENV_BIN}/activate && . {ROOT}/install/setup.sh'


def which(program: str, env: Dict[str, str]) -> str:
    found = shutil.which(program, path=env.get('PATH'))
    assert found, f'{program} not on the PATH of the genuine environment'
    return found


def run_ros2(env: Dict[str, str], *args: str, timeout: float = 120.0, **kwargs):
    """``ros2 ARGS`` (the genuine CLI) in ``env``, from the repository root."""
    return subprocess.run([which('ros2', env), *args], env=env, cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout, **kwargs)


__all__ = ['available', 'environment', 'other_venv_env', 'secure_venv', 'setup_line',
           'workspace_setup', 'run_ros2', 'which', 'ROOT', 'SHARED', 'Path']
