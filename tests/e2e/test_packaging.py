"""The four packages are proper ament_python packages: colcon builds them and the node
executables land in lib/<pkg>/ where `ros2 run` looks for them. They are layered by what a
deployment needs (package.xml dependencies and the import graph, checked here): the contract
(cop_balance_msgs_py) at the bottom, the controller (numpy core + its nodes) and the sim above
it and independent of each other, the tools (bring-up, recorder, bags, reports) on top."""

import os
from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {
    'cop_balance_msgs_py': [],
    'cop_balance_sim': ['sim_node'],
    'cop_balance_controller': ['controller_node', 'trajectory_node'],
    'cop_balance_tools': ['recorder_node', 'markers_node', 'wait_matched', 'cop-balance'],
}


@pytest.mark.parametrize('pkg', sorted(PACKAGES))
def test_package_layout(pkg):
    root = ET.parse(ROOT / pkg / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == pkg
    assert root.findtext('export/build_type') == 'ament_python'
    assert (ROOT / pkg / 'resource' / pkg).is_file()
    assert f'script_dir=$base/lib/{pkg}' in (ROOT / pkg / 'setup.cfg').read_text()


def test_colcon_build_installs_executables(tmp_path):
    env = dict(os.environ)
    proc = subprocess.run(
        [sys.executable, '-m', 'colcon', 'build', '--base-paths', str(ROOT),
         '--build-base', str(tmp_path / 'build'), '--install-base', str(tmp_path / 'install')],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    for pkg, exes in PACKAGES.items():
        for exe in exes:
            path = tmp_path / 'install' / pkg / 'lib' / pkg / exe
            assert path.is_file() and os.access(path, os.X_OK), path
        marker = tmp_path / 'install' / pkg / 'share' / 'ament_index' / 'resource_index' / \
            'packages' / pkg
        assert marker.is_file()
    share = tmp_path / 'install' / 'cop_balance_tools' / 'share' / 'cop_balance_tools'
    assert (share / 'config' / 'cop_balance.yaml').is_file()
    assert (share / 'launch' / 'cop_balance.launch.py').is_file()
    urdf = list((tmp_path / 'install' / 'cop_balance_sim').rglob('cop_biped.urdf'))
    assert urdf
    # The nodes' Fast DDS profile is package data of the contract package.
    assert list((tmp_path / 'install' / 'cop_balance_msgs_py').rglob('fastdds.xml'))


def test_launch_file_starts_the_installed_nodes():
    # The launch file read (tests/e2e/test_ros2_tools.py runs it with the genuine ros2 launch):
    # every Node it starts is an executable its package installs, under the contract's node
    # name (the contract's constant, not a second spelling of it).
    import ast
    import cop_balance_msgs_py
    from cop_balance_msgs_py import NODE_NAMES, NODE_WAIT_MATCHED
    src = (ROOT / 'cop_balance_tools' / 'launch' / 'cop_balance.launch.py').read_text()

    def value(node):
        if isinstance(node, ast.Name) and node.id.startswith('NODE_'):
            return getattr(cop_balance_msgs_py, node.id)
        return node.value if isinstance(node, ast.Constant) else None
    nodes = [{k.arg: value(k.value) for k in call.keywords}
             for call in ast.walk(ast.parse(src))
             if isinstance(call, ast.Call) and getattr(call.func, 'id', '') == 'Node']
    assert all(isinstance(n['name'], str) and n['name'] for n in nodes), nodes
    assert sorted(n['name'] for n in nodes) == sorted(NODE_NAMES + (NODE_WAIT_MATCHED,))
    for n in nodes:
        assert n['executable'] in PACKAGES[n['package']], n


# What each package may import besides the standard library (the import graph's arrows).
ROS = {'rclpy', 'rcl_interfaces', 'sensor_msgs', 'geometry_msgs', 'std_msgs', 'diagnostic_msgs',
       'rosgraph_msgs', 'builtin_interfaces', 'visualization_msgs'}
ALLOWED = {
    'cop_balance_msgs_py': ROS,
    'cop_balance_controller': ROS | {'numpy', 'cop_balance_msgs_py'},
    'cop_balance_sim': ROS | {'numpy', 'pybullet', 'mujoco', 'cop_balance_msgs_py'},
    'cop_balance_tools': ROS | {'numpy', 'yaml', 'matplotlib', 'PIL', 'dask', 'rosbags', 'mcap',
                                'cop_balance_msgs_py', 'cop_balance_controller',
                                'cop_balance_sim', 'ament_index_python', 'launch',
                                'launch_ros'},
}
#: Of the genuine parts built from ../shared, imported only where used (inside a function,
#: with a clear error without them): ros2_control's topic-based components' messages, sros2.
OPTIONAL = {'cop_balance_sim': {'pal_statistics_msgs'}, 'cop_balance_tools': {'sros2'}}
#: The controller's functional core and the contract's constants and codec import no ROS.
NO_ROS = [('cop_balance_controller', m) for m in (
    'cop_feedback', 'law', 'model', 'upright', 'plants', 'baselines', 'sampling', 'trajectory',
    'controller_params', 'episodes')] + [('cop_balance_msgs_py', m)
                                         for m in ('contract', 'paramspec', 'cdr')]


def _imports(path: Path, module_level: bool = False) -> set:
    """Top-level package names a module imports (with ``module_level``, only those imported
    when it is imported: not the ones deferred into a function)."""
    import ast
    tree = ast.parse(path.read_text())
    nodes = tree.body if module_level else list(ast.walk(tree))
    names = {a.name.split('.')[0] for n in nodes if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module.split('.')[0] for n in nodes
              if isinstance(n, ast.ImportFrom) and n.module and n.level == 0}
    return names - set(sys.stdlib_module_names)


@pytest.mark.parametrize('pkg', sorted(ALLOWED))
def test_import_graph_follows_the_layers(pkg):
    paths = [p for p in (ROOT / pkg).rglob('*.py') if p.name != 'setup.py']
    assert paths
    optional = OPTIONAL.get(pkg, set())
    for path in paths:
        extra = _imports(path) - ALLOWED[pkg] - optional - {pkg}
        assert not extra, f'{path.relative_to(ROOT)} imports {sorted(extra)}'
        eager = _imports(path, module_level=True) & optional
        assert not eager, f'{path.relative_to(ROOT)} imports {sorted(eager)} when imported'
    for package, module in NO_ROS:
        if package == pkg:
            ros = _imports(ROOT / package / package / f'{module}.py', module_level=True) & ROS
            assert not ros, f'{package}.{module} imports {sorted(ros)}'


def test_package_xml_dependencies_follow_the_layers():
    def deps(pkg):
        root = ET.parse(ROOT / pkg / 'package.xml').getroot()
        return {e.text for e in root.iter('exec_depend')}
    ctrl = deps('cop_balance_controller')
    assert not ctrl & {'cop_balance_sim', 'cop_balance_tools', 'python3-pybullet-pip',
                       'python3-matplotlib', 'python3-rosbags-pip', 'python3-yaml', 'launch',
                       'launch_ros'}, ctrl
    assert 'cop_balance_controller' not in deps('cop_balance_sim')
    assert {'cop_balance_controller', 'cop_balance_sim'} <= deps('cop_balance_tools')


# The controller node with every package a robot deployment does not need made unimportable
# (yaml stays: rclpy itself needs it).
BLOCKED = """
import importlib.abc, sys
BLOCK = {'pybullet', 'matplotlib', 'rosbags', 'mcap', 'mcap_ros2', 'cop_balance_sim',
         'cop_balance_tools', 'launch', 'launch_ros'}
class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in BLOCK:
            raise ImportError(f'{name} is not installed on the robot')
sys.meta_path.insert(0, Blocker())
from cop_balance_controller.controller_node import main
sys.exit(main(['controller_node', '--ros-args', '-p', 'use_sim_time:=false',
               '--params-file', sys.argv[1]]))
"""


def test_controller_node_runs_without_the_simulator_and_the_tools(tmp_path):
    # On the robot the description comes as a parameter (or from robot_state_publisher).
    import signal
    from robots import URDF
    params = tmp_path / 'robot.yaml'
    params.write_text(yaml.safe_dump({'cop_balance_controller': {'ros__parameters': {
        'robot_description': Path(URDF).read_text()}}}))
    proc = subprocess.Popen([sys.executable, '-c', BLOCKED, str(params)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if 'closed-loop poles' in line:      # parameters applied, gains checked: it runs
            break
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    text = ''.join(lines) + out
    assert proc.returncode == 0 and 'closed-loop poles' in text and 'Traceback' not in text, text


ENGINE_FREE = """
import sys
from cop_balance_sim import engines, interface, sim_params
assert issubclass(engines.backend_class({'engine': 'mujoco', 'plant': 'double_support'}),
                  interface.SimBackend)
print(sorted(m for m in ('rclpy', 'pybullet') if m in sys.modules))
"""


def test_backend_interface_registry_and_sim_parameters_import_no_ros_and_no_other_engine():
    # The interface, the registry and the sim's parameters are pure Python: asking the
    # registry for the MuJoCo backend imports neither rclpy nor pybullet.
    p = subprocess.run([sys.executable, '-c', ENGINE_FREE], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 0 and p.stdout.strip() == '[]', p.stdout + p.stderr
    from cop_balance_sim.engines import backend_class, ENGINES
    from cop_balance_sim.interface import SimBackend
    for engine, models in ENGINES.items():
        for model in models:
            cls = backend_class({'engine': engine, 'plant': model})
            assert issubclass(cls, SimBackend) and not getattr(cls, '__abstractmethods__')
    with pytest.raises(ValueError, match='engine mujoco has no upright model'):
        backend_class({'engine': 'mujoco', 'plant': 'upright'})


def test_shipped_parameter_file_sets_only_what_the_deployment_changes():
    # config/cop_balance.yaml is no second copy of the defaults: each value it sets is a
    # declared parameter of its node that differs from the declared default, one the node
    # designs when unset (the paper's gains), or rclpy's use_sim_time.
    from cop_balance_tools.reports.paramdoc import node_specs
    specs = {node: {s.name: s for s in declared} for node, declared in node_specs()}
    cfg = yaml.safe_load((ROOT / 'config' / 'cop_balance.yaml').read_text())
    for node, section in cfg.items():
        for name, value in section['ros__parameters'].items():
            if name == 'use_sim_time':
                continue
            spec = specs[node].get(name)
            assert spec is not None, f'{node}: {name} is not declared'
            assert spec.designed or value != spec.default, f'{node}: {name} is the default'


def test_ros2_control_template_matches_contract():
    from cop_balance_msgs_py import CORNER_FRAMES, CORNER_NAMES, JOINT_NAMES
    cfg = yaml.safe_load((ROOT / 'config' / 'ros2_control_controllers.yaml').read_text())
    assert cfg['effort_controller']['ros__parameters']['joints'] == list(JOINT_NAMES)
    types = cfg['controller_manager']['ros__parameters']
    assert types['effort_controller']['type'] == \
        'effort_controllers/JointGroupEffortController'
    for corner, frame in zip(CORNER_NAMES, CORNER_FRAMES):
        p = cfg[f'{corner}_broadcaster']['ros__parameters']
        assert p['frame_id'] == frame
        assert p['interface_names']['force']['z'] == f'{frame}/force.z'


def test_law_parameters_are_the_declared_ones_without_defaults_of_their_own():
    # One declaration per parameter: the laws' dataclasses have no defaults, and each field is
    # a parameter of the controller node by its name, or what the node derives from the robot
    # description.
    import dataclasses
    from cop_balance_controller.controller_params import PARAMS
    from cop_balance_controller.cop_feedback import ControllerParams
    from cop_balance_controller.upright import UprightParams
    declared = {s.name for s in PARAMS}
    derived = {'joint_sign', 'joint_offset', 'x_f', 'l_f', 'L', 'l_B', 'l'}
    for cls in (ControllerParams, UprightParams):
        for f in dataclasses.fields(cls):
            assert f.default is dataclasses.MISSING, (cls.__name__, f.name)
            assert f.name in declared | derived, (cls.__name__, f.name)


def test_physical_constants_are_declared_once():
    # g lives in the contract (cop_balance_msgs_py.contract.G); no other module or bench
    # script writes its own.
    import re
    own = [str(p.relative_to(ROOT))
           for top in (*ALLOWED, 'bench') for p in (ROOT / top).rglob('*.py')
           if re.search(r'\b9\.8\d*\b', p.read_text()) and p.name != 'contract.py']
    assert not own, own


def test_parameter_tables_are_generated_from_the_declarations():
    # docs/parameters.md's tables are what cop_balance_tools.reports.paramdoc makes of the specs
    # now (rewrite them with `python -m cop_balance_tools.reports.paramdoc docs/parameters.md`).
    from cop_balance_tools.reports.paramdoc import embedded, tables
    page = (ROOT / 'docs' / 'parameters.md').read_text()
    assert embedded(page), 'docs/parameters.md has no generated parameter tables'
    assert embedded(page) == tables(), 'docs/parameters.md: parameter tables out of date'


def test_parameters_page_lists_every_declared_parameter():
    # docs/parameters.md names every declared parameter of the five nodes.
    import re
    from cop_balance_controller.controller_params import PARAMS as CTRL
    from cop_balance_controller.trajectory_node import PARAMS as TRAJ
    from cop_balance_sim.sim_params import PARAMS as SIM
    from cop_balance_tools.nodes.recorder_node import PARAMS as REC
    from cop_balance_tools.nodes.markers_node import PARAMS as MARK
    from cop_balance_tools.nodes.wait_matched import PARAMS as WAIT
    section = (ROOT / 'docs' / 'parameters.md').read_text()
    named = set(re.findall(r'`([a-zA-Z_][a-zA-Z0-9_]*)`', section))
    missing = [s.name for specs in (CTRL, TRAJ, SIM, REC, MARK, WAIT) for s in specs
               if s.name not in named]
    assert not missing, missing
