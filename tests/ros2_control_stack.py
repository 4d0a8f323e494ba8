"""The genuine ros2_control stack of ROS 2 Jazzy as the tests bring it up (tests/genuine.py
finds or builds it): ``ros2_control_node`` with config/ros2_control_controllers.yaml at a given
update rate, the robot's URDF on /robot_description (latched, as robot_state_publisher offers
it: Jazzy's controller manager reads it from that topic only), and the six controllers loaded
and activated by the genuine spawner with the broadcasters' ``~/wrench`` moved onto the
contract topics - the lines docs/hardware.md shows.

Hardware: ``mock`` (the shipped URDF: mock_components/GenericSystem) or ``topics`` (the URDF of
``cop-balance robot ros2-control --hardware topics``: the sim node, started here in real time
with ``hardware_interface ros2_control_topics``, is the hardware; it publishes the
description itself).
"""

import os
from pathlib import Path
import re
import signal
import subprocess
import tempfile
import time
from typing import Dict, List, Optional

import yaml

from cop_balance_msgs_py import CORNER_NAMES
from genuine import environment, ROOT, run_ros2, which

CONTROLLERS = ROOT / 'config' / 'ros2_control_controllers.yaml'
SPAWN = [['joint_state_broadcaster'], ['effort_controller']] + [
    [f'{c}_broadcaster', '--controller-ros-args', f'-r ~/wrench:=/foot_forces/{c}']
    for c in CORNER_NAMES]
CONTROLLER_NAMES = [s[0] for s in SPAWN]

# Latched as robot_state_publisher does; it ends with the test process too (a test killed
# without its cleanup left one publishing for hours).
DESCRIBE = '''
import os, sys, rclpy
from std_msgs.msg import String
from cop_balance_msgs_py.qos import DESCRIPTION_QOS
parent = os.getppid()
rclpy.init()
node = rclpy.create_node('robot_state_publisher')
pub = node.create_publisher(String, '/robot_description', DESCRIPTION_QOS)
pub.publish(String(data=open(sys.argv[1]).read()))
print('published', flush=True)
try:
    while rclpy.ok() and os.getppid() == parent:
        rclpy.spin_once(node, timeout_sec=0.5)
except BaseException:
    pass
'''


def _group_stop(proc: subprocess.Popen, timeout: float = 20.0) -> Optional[int]:
    """SIGINT to the process group (a terminal's Ctrl-C), then SIGKILL."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGINT)
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        except ProcessLookupError:
            pass
    return proc.returncode


class GenuineStack:
    """ros2_control_node + description + the six controllers (module docstring). Use as a
    ``with`` block; ``log()`` is the controller manager's output so far."""

    def __init__(self, rate: float = 500.0, hardware: str = 'mock',
                 urdf: Optional[Path] = None, thread_priority: int = 0,
                 sim_params: List[str] = ()) -> None:
        self.rate = rate
        self.hardware = hardware
        self.env = environment('ros2_control_topics' if hardware == 'topics'
                               else 'ros2_control')
        # The C++ nodes run without the project's Fast DDS XML profile (the stack's README:
        # a profile is untested with them, two tinyxml2 builds share the process).
        for var in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE'):
            self.env.pop(var, None)
        self.env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        self.dir = Path(tempfile.mkdtemp(prefix='cop_balance_cm_'))
        doc = yaml.safe_load(CONTROLLERS.read_text())
        doc['controller_manager']['ros__parameters']['update_rate'] = int(rate)
        # 0 (outside 1..99): the loop stays at normal priority, with a warning - what a shared
        # CI machine wants (the stack's README); 50: SCHED_FIFO, as on a robot.
        doc['controller_manager']['ros__parameters']['thread_priority'] = thread_priority
        self.controllers = self.dir / 'controllers.yaml'
        self.controllers.write_text(yaml.safe_dump(doc))
        self.urdf = Path(urdf) if urdf else None
        self.sim_params = list(sim_params)
        self.procs: Dict[str, subprocess.Popen] = {}
        self.logs: Dict[str, Path] = {}

    def _start(self, name: str, cmd: List[str], env=None) -> subprocess.Popen:
        log = self.dir / f'{name}.log'
        self.logs[name] = log
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env or self.env, stdout=open(log, 'w'),
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True)
        self.procs[name] = proc
        return proc

    def __enter__(self) -> 'GenuineStack':
        try:
            self.start()
        except BaseException:
            self.stop()
            raise
        return self

    def start(self) -> None:
        from cop_balance_tools.runs.launcher import ros_environment
        if self.hardware == 'topics':
            urdf = self.dir / 'robot_topics.urdf'
            base = self.urdf or ROOT / 'cop_balance_sim' / 'cop_balance_sim' / 'urdf' / \
                'cop_biped.urdf'
            subprocess.run([str(ROOT / '.venv' / 'bin' / 'cop-balance'), 'robot', 'ros2-control',
                            str(base), '--hardware', 'topics', '-o', str(urdf)], check=True,
                           capture_output=True, cwd=ROOT)
            # The sim as the hardware, in real time at the update rate; its own process
            # environment (the project's profile), with the ros2_control prefix on its path
            # for pal_statistics_msgs.
            self._start('sim', [str(ROOT / '.venv' / 'bin' / 'sim_node'), '--ros-args',
                                '--params-file', str(ROOT / 'config' / 'cop_balance.yaml'),
                                '--params-file', str(ROOT / 'config' / 'realtime.yaml'),
                                '-p', 'hardware_interface:=ros2_control_topics',
                                '-p', f'robot_description_file:={urdf}',
                                '-p', f'rate_hz:={float(self.rate)}', '-p', 'min_subscribers:=0',
                                *sum((['-p', p] for p in self.sim_params), [])],
                        env=ros_environment(self.env))
            self.wait_log('sim', 'streaming at')
        else:
            urdf = self.urdf or ROOT / 'cop_balance_sim' / 'cop_balance_sim' / 'urdf' / \
                'cop_biped.urdf'
            self._start('description', [str(ROOT / '.venv' / 'bin' / 'python'), '-c', DESCRIBE,
                                        str(urdf)], env=ros_environment(self.env))
            self.wait_log('description', 'published')
        self._start('controller_manager', [which('ros2', self.env), 'run', 'controller_manager',
                                           'ros2_control_node', '--ros-args', '--params-file',
                                           str(self.controllers)])
        for args in SPAWN:
            p = run_ros2(self.env, 'run', 'controller_manager', 'spawner', *args,
                         '--controller-manager-timeout', '60', timeout=180)
            assert p.returncode == 0, f'spawner {args} failed:\n{p.stdout}{p.stderr}\n' \
                f'{self.log()[-3000:]}'

    def wait_log(self, name: str, text: str, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while text not in self.logs[name].read_text(errors='replace'):
            assert self.procs[name].poll() is None, \
                f'{name} exited: {self.logs[name].read_text()[-3000:]}'
            assert time.monotonic() < deadline, f'{name}: no "{text}" in {timeout} s'
            time.sleep(0.05)

    def log(self, name: str = 'controller_manager') -> str:
        path = self.logs.get(name)
        return path.read_text(errors='replace') if path and path.exists() else ''

    def controllers_state(self) -> Dict[str, str]:
        """``ros2 control list_controllers``: {controller: state}."""
        p = run_ros2(self.env, 'control', 'list_controllers')
        assert p.returncode == 0, p.stdout + p.stderr
        return {m.group(1): m.group(2) for m in
                re.finditer(r'^(\S+)\s+\S+\s+(active|inactive|unconfigured)', p.stdout, re.M)}

    def overruns(self) -> List[int]:
        """The missed cycles of each "Overrun detected!" the controller manager logged (it
        throttles that warning to one a second)."""
        return [int(x) for x in re.findall(r'Overrun detected!.*missed cycles : (\d+)',
                                           self.log())]

    def stop(self) -> Dict[str, Optional[int]]:
        codes = {}
        for name in ('controller_manager', 'sim', 'description'):
            if name in self.procs:
                codes[name] = _group_stop(self.procs[name])
        return codes

    def __exit__(self, *exc) -> None:
        self.stop()
