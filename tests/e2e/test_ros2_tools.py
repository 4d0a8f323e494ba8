"""The genuine ROS 2 tools (upstream jazzy ros2cli and launch) against the nodes: what a user
of a full ROS 2 install runs. Where ``ros2`` is not on PATH they are installed into this venv
from ../shared/ros2-tools (its install.sh, about 75 s the first time); where neither exists the
tests skip and say that the tools were NOT tested. The packages are built with colcon and used
through ``. install/setup.sh``, as the manual's full-ROS blocks do."""

import os
from pathlib import Path
import subprocess
import sys

import pytest
import yaml

from helpers import running_argvs
from ros2_cli import ensure_ros2, ROOT, VENV_BIN


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """A colcon install of the four packages, with the genuine ros2 tools in the venv."""
    ensure_ros2()
    ws = tmp_path_factory.mktemp('ws')
    p = subprocess.run([sys.executable, '-m', 'colcon', 'build', '--base-paths', str(ROOT),
                        '--build-base', str(ws / 'build'), '--install-base',
                        str(ws / 'install')], cwd=ws, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    yield ws
    # ros2 param starts the ros2cli daemon (its own process, left running as it is for a
    # user); the suite stops the one it started.
    in_workspace(ws, 'ros2 daemon stop', timeout=60)


def in_workspace(ws: Path, command: str, timeout: float, **kw):
    """``command`` in bash after the venv's and the workspace's set-up, as a user runs it."""
    script = f'. {VENV_BIN}/activate && . {ws}/install/setup.sh && {command}'
    return subprocess.run(['bash', '-c', script], cwd=ws, capture_output=True, text=True,
                          timeout=timeout, **kw)


def test_ros2_launch_runs_the_scenario_to_its_end(workspace, tmp_path):
    """The shipped launch file ends when the scenario does (the sim exits at max_sim_time and
    the launch shuts down with it), and the recorder closes a complete bag."""
    bag = tmp_path / 'bag'
    p = in_workspace(workspace, f'ros2 launch cop_balance_tools cop_balance.launch.py '
                     f'bag:={bag} duration:=3.0', timeout=240)
    out = p.stdout + p.stderr
    assert p.returncode == 0, out[-4000:]
    assert 'Publisher already registered' not in out       # no two nodes of one name
    assert 'reached max_sim_time 3.0 s' in out and 'exiting' in out
    # The sim started behind the wait_matched gate (without it: 2769 of 3001 commands).
    assert 'controller and recorder matched after' in out
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    # Lockstep 3 s at 1 kHz: samples at 0, 1 ms, ..., 3 s, each with its four forces, the
    # truth and one command (the controller answers every sample).
    n = 3001
    corners = ('right_outer', 'right_inner', 'left_inner', 'left_outer')
    streams = ['/joint_states', '/sim/true_cop', '/effort_controller/commands',
               *(f'/foot_forces/{c}' for c in corners)]
    assert {t: counts[t] for t in streams} == {t: n for t in streams}, out[-3000:]
    assert counts['/robot_description'] == 1


def _node_cmdlines(marker: str) -> dict:
    """{node name: argv} of the running processes whose command line contains ``marker`` and
    a node-name remap (what ros2 launch executed)."""
    found = {}
    for argv in running_argvs().values():
        names = [a.split(':=', 1)[1] for a in argv if a.startswith('__node:=')]
        if names and any(marker in a for a in argv):
            found[names[0]] = argv
    return found


def test_ros2_launch_until_ctrl_c_hands_each_node_what_run_hands_it(workspace, tmp_path):
    """duration:=0 runs until Ctrl-C; every node is started with config/cop_balance.yaml once
    (then the params_file); each node's parameters, as `ros2 param dump` shows them, are what
    `cop-balance run` hands it for the same files and robot (its node_files: for another robot
    the gains and schedule designed for it); Ctrl-C ends the launch and the recorder closes
    its bag with metadata."""
    import signal
    import time
    from cop_balance_msgs_py import NODE_CONTROLLER, NODE_SIM, NODE_TRAJECTORY
    from cop_balance_tools.commands.run import node_files
    from cop_balance_tools.runs.resolve import file_params, resolve
    bag = tmp_path / 'bag'
    extra = tmp_path / 'extra.yaml'
    extra.write_text(yaml.safe_dump({'cop_balance_controller': {'ros__parameters': {
        'cop_margin': 0.006}}}))
    robot = ROOT / 'config' / 'robots' / 'heavy_biped.urdf'
    script = (f'. {VENV_BIN}/activate && . {workspace}/install/setup.sh && exec ros2 launch '
              f'cop_balance_tools cop_balance.launch.py bag:={bag} duration:=0 '
              f'params_file:={extra} robot:={robot}')
    proc = subprocess.Popen(['bash', '-c', script], cwd=workspace, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 90.0
        nodes = {}
        # The five of the scenario (the sim once the wait_matched gate has exited; the gate
        # gets the files too where it is still seen).
        scenario = {'cop_balance_recorder', 'cop_balance_markers', 'cop_balance_controller',
                    'cop_balance_trajectory', 'cop_balance_sim'}
        while not scenario <= set(nodes) and time.monotonic() < deadline and \
                proc.poll() is None:
            time.sleep(0.5)
            nodes = _node_cmdlines(str(workspace))
        assert scenario <= set(nodes), (nodes, proc.poll())
        for name, argv in nodes.items():
            files = [argv[k + 1] for k, a in enumerate(argv) if a == '--params-file']
            defaults = [f for f in files if f.endswith('/cop_balance.yaml')]
            assert len(defaults) == 1, (name, files)
            assert files.index(defaults[0]) < files.index(str(extra)), (name, files)
        run_files = node_files(resolve([extra], robot), tmp_path)
        for node in (NODE_SIM, NODE_CONTROLLER, NODE_TRAJECTORY):
            # ros2cli asks its daemon's graph, and a daemon started just now may not have
            # discovered the node yet ("Node not found" while it runs): ask again, as a user
            # would, for up to 30 s.
            deadline = time.monotonic() + 30.0
            while True:
                p = in_workspace(workspace, f'ros2 param dump /{node}', timeout=120)
                if p.returncode == 0 or 'Node not found' not in p.stderr or \
                        time.monotonic() > deadline:
                    break
                time.sleep(1.0)
            assert p.returncode == 0, p.stdout + p.stderr
            got = yaml.safe_load(p.stdout)[f'/{node}']['ros__parameters']
            want = file_params(run_files, node)
            assert 'kp' in want or node != NODE_CONTROLLER       # designed for the robot
            assert {k: got.get(k) for k in want} == want, node
        assert proc.poll() is None          # it runs: no end of its own with duration 0
        assert proc.poll() is None
        proc.send_signal(signal.SIGINT)     # Ctrl-C
        out, _ = proc.communicate(timeout=90)
        left = _node_cmdlines(str(workspace))
        assert not left, (sorted(left), out[-4000:])   # every node ended with the launch
    finally:
        # A failed check leaves no node behind: the launch's whole group goes.
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert proc.returncode == 0, out[-4000:]
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts['/joint_states'] > 100           # it ran (lockstep: as fast as the load allows)


def test_ros2_run_param_node_and_topic_against_the_controller(workspace, tmp_path):
    """ros2 run starts the controller; ros2 param refuses what its spec refuses (a gain out of
    range, a read-only parameter) with the reason, applies a valid value, describes, dumps and
    loads; ros2 node and ros2 topic see its name and the contract topics."""
    import time
    from cop_balance_tools.runs.launcher import description_params
    desc = description_params(tmp_path, (ROOT / 'cop_balance_sim' / 'cop_balance_sim' / 'urdf'
                                         / 'cop_biped.urdf').read_text())
    script = (f'. {VENV_BIN}/activate && . {workspace}/install/setup.sh && exec ros2 run '
              f'cop_balance_controller controller_node --ros-args -p use_sim_time:=false '
              f'--params-file {desc}')
    node = subprocess.Popen(['bash', '-c', script], cwd=workspace, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)

    def ros2(args, timeout=60):
        return in_workspace(workspace, f'ros2 {args}', timeout=timeout)
    try:
        # Each --no-daemon call is a new participant that discovers the graph anew: wait for
        # what each query needs (the node's name, then its endpoints), not only the first.
        def until(args, *texts):
            deadline = time.monotonic() + 60
            while True:
                p = ros2(args)
                if all(t in p.stdout for t in texts) or time.monotonic() > deadline:
                    return p
                time.sleep(0.5)
        p = until('node list --no-daemon', '/cop_balance_controller')
        assert '/cop_balance_controller' in p.stdout, p.stdout + p.stderr
        info = until('node info /cop_balance_controller --no-daemon',
                     '/effort_controller/commands')
        assert '/effort_controller/commands' in info.stdout, info.stdout + info.stderr
        # A new participant again: it may list only /parameter_events and /rosout before it
        # has discovered the node's publishers (seen in CI), so wait for all of them.
        wanted = ('/effort_controller/commands', '/cop/measured',
                  '/cop_balance_controller/state', '/diagnostics')
        topics = until('topic list --no-daemon', *wanted).stdout
        for t in wanted:
            assert t in topics, topics
        bad = ros2('param set /cop_balance_controller kf -1.0')
        assert 'Setting parameter failed' in bad.stdout + bad.stderr, bad.stdout + bad.stderr
        ro = ros2('param set /cop_balance_controller law joint_trajectory')
        assert 'read-only' in (ro.stdout + ro.stderr).lower(), ro.stdout + ro.stderr
        ok = ros2('param set /cop_balance_controller kf 600.0')
        assert 'Set parameter successful' in ok.stdout, ok.stdout + ok.stderr
        assert '600.0' in ros2('param get /cop_balance_controller kf').stdout
        described = ros2('param describe /cop_balance_controller kf').stdout
        assert 'N m/(m s)' in described and '20000' in described, described
        dumped = ros2('param dump /cop_balance_controller').stdout
        assert yaml.safe_load(dumped)['/cop_balance_controller']['ros__parameters']['kf'] \
            == 600.0
        mine = tmp_path / 'mine.yaml'
        mine.write_text(yaml.safe_dump({'/cop_balance_controller': {'ros__parameters': {
            'kf': 650.0}}}))
        loaded = ros2(f'param load /cop_balance_controller {mine}')
        assert 'Set parameter kf successful' in loaded.stdout, loaded.stdout + loaded.stderr
        assert '650.0' in ros2('param get /cop_balance_controller kf').stdout
    finally:
        import signal
        os.killpg(node.pid, signal.SIGINT)     # Ctrl-C reaches the terminal's process group
        try:
            out, _ = node.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(node.pid, signal.SIGKILL)
            out, _ = node.communicate()
    assert node.returncode == 0, out[-3000:]


def test_ros2_run_of_each_executable_and_ros2_topic_on_the_streams(workspace, tmp_path):
    """The scenario started by hand with ``ros2 run`` of every executable the packages install
    (``ros2 pkg executables``), as a user would in terminals: recorder, markers node, controller
    and trajectory, the wait_matched gate (exits 0 once controller and recorder have matched),
    then the sim (lockstep, 5 s); ``ros2 topic echo --once`` and ``ros2 topic hz`` on the
    contract streams while it runs; the CLI through ``ros2 run`` reports the bag."""
    import re
    import signal
    from cop_balance_tools.runs.launcher import description_params
    listed = in_workspace(workspace, 'ros2 pkg executables', timeout=60).stdout.split('\n')
    executables = sorted(line.strip() for line in listed if line.startswith('cop_balance'))
    assert executables == sorted([
        'cop_balance_controller controller_node', 'cop_balance_controller trajectory_node',
        'cop_balance_sim sim_node', 'cop_balance_tools cop-balance',
        'cop_balance_tools markers_node', 'cop_balance_tools recorder_node',
        'cop_balance_tools wait_matched']), listed
    config = ROOT / 'config' / 'cop_balance.yaml'
    desc = description_params(tmp_path, (ROOT / 'cop_balance_sim' / 'cop_balance_sim' / 'urdf'
                                         / 'cop_biped.urdf').read_text())
    bag = tmp_path / 'bag'
    started = []

    def start(command):
        script = f'. {VENV_BIN}/activate && . {workspace}/install/setup.sh && exec {command}'
        log = open(tmp_path / f'{len(started)}.log', 'w+')
        proc = subprocess.Popen(['bash', '-c', script], cwd=workspace, stdout=log,
                                stderr=subprocess.STDOUT, text=True, start_new_session=True)
        started.append((command, proc, log))
        return proc

    def output(proc):
        log = next(lg for _, p, lg in started if p is proc)
        log.flush()
        log.seek(0)
        return log.read()
    args = f'--ros-args --params-file {config}'
    try:
        nodes = [start(f'ros2 run cop_balance_tools recorder_node {args} -p bag_path:={bag}'),
                 start(f'ros2 run cop_balance_tools markers_node {args} --params-file {desc}'),
                 start(f'ros2 run cop_balance_controller controller_node {args} '
                       f'--params-file {desc}'),
                 start(f'ros2 run cop_balance_controller trajectory_node {args}')]
        gate = in_workspace(workspace, f'ros2 run cop_balance_tools wait_matched {args}',
                            timeout=120)
        assert gate.returncode == 0, gate.stdout + gate.stderr
        # The observers subscribe before the sim streams (they wait for its publishers).
        echo_js = start('ros2 topic echo --once /joint_states')
        echo_ft = start('ros2 topic echo --once /foot_forces/left_inner')
        hz = start('timeout -s INT 20 ros2 topic hz /foot_forces/right_outer')
        sim = start(f'ros2 run cop_balance_sim sim_node {args} -p max_sim_time:=5.0 '
                    '-p exit_at_end:=true -p min_subscribers:=3 -p min_clock_subscribers:=3 '
                    '-p min_truth_subscribers:=1')
        assert sim.wait(timeout=180) == 0, output(sim)[-3000:]
        for proc in (echo_js, echo_ft, hz):
            proc.wait(timeout=60)
        js = yaml.safe_load(output(echo_js).split('---')[0])
        assert js['name'] == ['right_ankle', 'right_hip', 'left_hip', 'left_ankle'], js
        assert len(js['position']) == len(js['velocity']) == len(js['effort']) == 4
        ft = yaml.safe_load(output(echo_ft).split('---')[0])
        assert ft['header']['frame_id'] == 'left_inner_load_cell', ft
        assert 5.0 < ft['wrench']['force']['z'] < 20.0, ft   # a quarter of 49 N, about
        # ros2 topic hz measures arrival times of the lockstep stream: about 1 kHz times the
        # loop's real-time factor (0.3-1.1 x on this machine) - a rate, not a fixed number.
        rates = [float(r) for r in re.findall(r'average rate: ([\d.]+)', output(hz))]
        assert rates and max(rates) > 100.0, output(hz)[-2000:]
        # Ctrl-C in each terminal, one after the other (at the same instant, two nodes can
        # meet Fast DDS's teardown livelock, docs/faults.md).
        for proc in reversed(nodes):
            os.killpg(proc.pid, signal.SIGINT)
            assert proc.wait(timeout=60) == 0, output(proc)[-3000:]
    finally:
        for command, proc, log in started:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
            log.close()
    report = in_workspace(workspace, f'ros2 run cop_balance_tools cop-balance report {bag}',
                          timeout=120)
    assert report.returncode == 0, report.stdout + report.stderr
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts['/joint_states'] == counts['/effort_controller/commands'] == 5001, counts
