"""One resolution of a run (cop_balance_tools.runs.resolve): what each node gets from the parameter
files and, with a robot, from what is designed for it; the same whether `cop-balance run`
hands it as files or the launch file as its ``parameters=`` list."""

from pathlib import Path

import pytest
import yaml

from cop_balance_controller.plants import PLANTS
from cop_balance_msgs_py import NODE_CONTROLLER, NODE_SIM, NODE_TRAJECTORY
from cop_balance_msgs_py.description import load_file
from cop_balance_tools.commands.run import node_files
from cop_balance_tools.runs.resolve import file_params, resolve

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / 'config'
HEAVY = CONFIG / 'robots' / 'heavy_biped.urdf'
NODES = (NODE_SIM, NODE_CONTROLLER, NODE_TRAJECTORY)


def launch_values(sources, node):
    """What launch_ros does with a Node's ``parameters=`` list: a file applies its sections
    for the node, a dict applies to the node itself; later entries win."""
    return file_params([s if isinstance(s, Path) else {node: {'ros__parameters': s}}
                        for s in sources], node)


def gains_file(tmp_path):
    f = tmp_path / 'gains.yaml'
    f.write_text(yaml.safe_dump({NODE_CONTROLLER: {'ros__parameters': {'kp': 90.0}}}))
    return f


@pytest.mark.parametrize('case', ['shipped', 'realistic', 'robot', 'robot_and_gains',
                                  'upright'])
def test_run_and_launch_hand_each_node_the_same_parameters(case, tmp_path):
    files, robot = {'shipped': ([], None), 'realistic': ([CONFIG / 'realistic.yaml'], None),
                    'robot': ([], HEAVY), 'robot_and_gains': ([gains_file(tmp_path)], HEAVY),
                    'upright': ([CONFIG / 'upright.yaml'], None)}[case]
    setup = resolve(files, robot)
    run_files = node_files(setup, tmp_path)
    for node in NODES:
        expected = file_params(run_files, node)
        assert launch_values(setup.node_sources(node), node) == expected, node
        assert setup.params(node) == expected, node
    if robot:
        # replay-check takes the run's own parameters from OUT/robot_params.yaml.
        assert run_files[1] == tmp_path / 'robot_params.yaml'


def test_a_robot_gets_gains_and_schedule_designed_for_it_where_the_files_set_none(tmp_path):
    robot = load_file(HEAVY)
    plant = PLANTS[robot.plant]
    notes = []
    setup = resolve([], HEAVY, log=notes.append)
    _, (kp, kd, kf) = plant.default_gains(robot)
    ctrl = setup.values(NODE_CONTROLLER)
    # The design beats config/cop_balance.yaml's gains (the paper robot's), which come before.
    assert (ctrl['kp'], ctrl['kd'], ctrl['kf']) == (kp, kd, kf)
    times, positions = plant.schedule(robot)
    assert setup.values(NODE_TRAJECTORY)['schedule_positions'] == list(positions)
    assert setup.values(NODE_SIM)['robot_description_file'] == str(HEAVY.resolve())
    assert setup.robot.name == 'heavy_biped' and len(notes) == 2
    assert notes[0].startswith('gains designed for heavy_biped: kp=')
    # A user's file that sets a gain: nothing designed, the user's gains stand.
    setup = resolve([gains_file(tmp_path)], HEAVY)
    assert setup.values(NODE_CONTROLLER)['kp'] == 90.0
    assert 'kp' not in setup.own[NODE_CONTROLLER]


def test_without_a_robot_the_parameters_name_it():
    assert resolve().robot.name == 'cop_biped'
    assert resolve([CONFIG / 'upright.yaml']).robot.plant == 'upright'
    assert resolve([CONFIG / 'section5_open.yaml']).robot.name == 'section5_open'


def test_no_file_sets_gains_so_every_run_gets_those_designed_for_its_robot(tmp_path):
    """config/cop_balance.yaml sets no gains: a run with a sim gets the gains designed for
    the sim's robot (what the controller node designs from the description it is given), a
    file that sets one keeps all three out of the design, and against a driver (no sim) the
    robot is the driver's, so nothing is designed here (the controller designs)."""
    assert not {'kp', 'kd', 'kf'} & set(file_params([CONFIG / 'cop_balance.yaml'],
                                                    NODE_CONTROLLER))
    robot = resolve().robot
    _, gains = PLANTS[robot.plant].default_gains(robot)
    notes = []
    setup = resolve(log=notes.append)
    assert setup.own == {NODE_CONTROLLER: dict(zip(('kp', 'kd', 'kf'), gains))}
    assert len(notes) == 1 and notes[0].startswith('gains designed for cop_biped: kp=81.8953')
    # The paper robot's rule gives the paper's gains (docs/design.md: 81.890 / 14.594 / 787.49
    # unrounded at a triple pole of -8 1/s; the rule's pole here is -8.0003).
    assert gains == pytest.approx((81.89, 14.59, 787.5), rel=5e-4)
    # Another robot through the sim's parameters (config/section5_open.yaml's, whose own
    # gains are left out here): its own design.
    other = tmp_path / 'other_robot.yaml'
    other.write_text(yaml.safe_dump({NODE_SIM: {'ros__parameters': {
        'robot_description_file': str(CONFIG / 'robots' / 'servo_biped.urdf')}}}))
    servo = load_file(CONFIG / 'robots' / 'servo_biped.urdf')
    assert resolve([other]).values(NODE_CONTROLLER)['kp'] == \
        PLANTS[servo.plant].default_gains(servo)[1][0]
    assert resolve([gains_file(tmp_path)]).own == {}
    assert resolve([CONFIG / 'upright.yaml']).own == {}          # it sets the upright gains
    assert resolve(sim=False).own == {}


def test_bad_setups_are_refused_with_the_reason(tmp_path):
    with pytest.raises(FileNotFoundError, match='missing.yaml'):
        resolve([tmp_path / 'missing.yaml'])
    half = tmp_path / 'half.yaml'
    half.write_text(yaml.safe_dump({NODE_SIM: {'ros__parameters': {'plant': 'upright'}}}))
    with pytest.raises(ValueError, match="sim plant 'upright'"):
        resolve([half])
    # Against a driver (no sim) the sim's section does not matter.
    assert resolve([half], sim=False).plant == 'double_support'


@pytest.mark.parametrize('node, name', [(NODE_CONTROLLER, 'kpp'), (NODE_SIM, 'model'),
                                        (NODE_TRAJECTORY, 'schedule_time')])
def test_a_parameter_no_node_declares_is_refused_by_name(tmp_path, node, name):
    # rcl hands a node every parameter of its section and an rclpy node ignores the ones it
    # did not declare: a misspelt gain or a parameter of another name would run unseen with
    # its default. Every bring-up resolves its files here, so each names it.
    f = tmp_path / 'typo.yaml'
    f.write_text(yaml.safe_dump({node: {'ros__parameters': {name: 1.0, 'use_sim_time': True}}}))
    with pytest.raises(ValueError, match=f'{node} declares no parameter {name} ') as err:
        resolve([f], sim=False)
    # `model` is the plant's old name: the error says what to write instead.
    assert ("(renamed: use 'plant' instead of 'model')" in str(err.value)) == (name == 'model')


def test_every_shipped_parameter_file_sets_only_declared_parameters():
    for f in sorted(CONFIG.glob('*.yaml')) + sorted((CONFIG / 'studies').glob('*.yaml')):
        if f.name != 'ros2_control_controllers.yaml' and 'ros__parameters' in f.read_text():
            resolve([f], sim=False)
