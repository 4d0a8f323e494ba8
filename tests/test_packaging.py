"""The three packages are proper ament_python packages: colcon builds them and the node
executables land in lib/<pkg>/ where `ros2 run` looks for them."""

import os
from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {
    'cop_balance_msgs_py': [],
    'cop_balance_sim': ['sim_node'],
    'cop_balance_controller': ['controller_node', 'trajectory_node', 'recorder_node',
                               'cop-balance'],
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
    share = tmp_path / 'install' / 'cop_balance_controller' / 'share' / 'cop_balance_controller'
    assert (share / 'config' / 'cop_balance.yaml').is_file()
    assert (share / 'launch' / 'cop_balance.launch.py').is_file()
    urdf = list((tmp_path / 'install' / 'cop_balance_sim').rglob('cop_biped.urdf'))
    assert urdf
    # The nodes' Fast DDS profile is package data of the contract package.
    assert list((tmp_path / 'install' / 'cop_balance_msgs_py').rglob('fastdds.xml'))


def test_launch_file_compiles():
    src = (ROOT / 'cop_balance_controller' / 'launch' / 'cop_balance.launch.py').read_text()
    compile(src, 'cop_balance.launch.py', 'exec')


def test_config_defaults_match_declared_parameters():
    # The YAML defaults and the declared parameter defaults are the same numbers.
    from cop_balance_controller.controller_node import PARAMS as CTRL
    from cop_balance_controller.trajectory_node import PARAMS as TRAJ
    from cop_balance_sim.sim_node import PARAMS as SIM
    cfg = yaml.safe_load((ROOT / 'config' / 'cop_balance.yaml').read_text())
    for node, specs in (('cop_balance_controller', CTRL), ('cop_balance_trajectory', TRAJ),
                        ('cop_balance_sim', SIM)):
        values = cfg[node]['ros__parameters']
        for spec in specs:
            if spec.name in values:
                assert values[spec.name] == spec.default, (node, spec.name)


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
