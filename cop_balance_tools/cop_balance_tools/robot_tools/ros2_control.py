"""The ``<ros2_control>`` block of a robot's URDF, written from its description, for the hardware
a genuine controller manager loads (``cop-balance robot ros2-control``; ``robot urdf`` writes
the mock one into every URDF it writes).

What the contract needs of the hardware (config/ros2_control_controllers.yaml reads it): each
joint with an ``effort`` command interface (limits from the URDF) and ``position``,
``velocity``, ``effort`` state interfaces; each load cell a sensor ``<corner>_load_cell`` with
the state interface ``force.z``, its foot link as ``frame_id`` and its position ``x`` (what
the description reader takes for eq. 18). Initial values are the standing robot's: the joint
angles of the description's initial posture, zero velocity and effort, and each cell's share
of the weight by the lever rule about where the feet's centre of pressure is at rest - the
ankle of each foot for the biped (each foot half the weight: the posture is symmetric, the
ankles hold no torque), the robot's CoG over the foot for the upright model.

One object per kind of hardware (:data:`HARDWARE`), each giving the blocks of a robot:

* ``mock``: ``mock_components/GenericSystem`` with ``calculate_dynamics`` false: it copies each
  command to the state interface of its name (the effort command comes back as the effort
  state; position and velocity keep their initial values) and the sensors hold their initial
  values - the stack checked without a robot (check-driver);
* ``topics``: the simulator behind the controller manager, through ros-controls'
  topic_based_hardware_interfaces: ``joint_state_topic_hardware_interface/JointStateTopicSystem``
  for the joints (states from the contract's HARDWARE_JOINT_STATES, commands to
  HARDWARE_JOINT_COMMANDS, sent every cycle: ``trigger_joint_command_threshold`` -1, as the
  sim's command timeout needs) and ``cm_topic_hardware_component/CMTopicSystem`` for the load
  cells (pal_statistics names / values of its node; contract.hardware_names).
"""

import re
from typing import Dict, Sequence, Tuple

from cop_balance_msgs_py.contract import (CORNER_NAMES, hardware_names,
                                          HARDWARE_JOINT_COMMANDS, HARDWARE_JOINT_STATES,
                                          load_cell, LOAD_CELL_INTERFACE, PLANT_UPRIGHT,
                                          UPRIGHT_CORNER_NAMES)


def _n(v: float) -> str:
    """A number as the URDF writer writes it (10 significant digits)."""
    text = f'{v:.10g}'
    return '0' if text == '-0' else text


def weight_shares(robot) -> Tuple[float, ...]:
    """Each load cell's share of the weight at rest [N], in the contract's corner order (module
    docstring: the lever rule about each foot's centre of pressure)."""
    if robot.plant == PLANT_UPRIGHT:
        # The CoG over the foot: body at L sin(theta_0) from the ankle, the foot's at it.
        import math
        x_cog = robot.M * robot.L * math.sin(robot.initial_q[0]) / robot.total_mass
        return _lever(robot.weight, x_cog, *robot.cell_x)
    right = _lever(robot.weight / 2.0, 0.0, robot.cell_x[0], robot.cell_x[1])
    left = _lever(robot.weight / 2.0, 0.0, robot.cell_x[3], robot.cell_x[2])
    return right + (left[1], left[0])


def _lever(load: float, at: float, x1: float, x2: float) -> Tuple[float, float]:
    """``load`` [N] acting at ``at`` split between supports at ``x1`` and ``x2`` [m]."""
    return load * (x2 - at) / (x2 - x1), load * (at - x1) / (x2 - x1)


def _joints(joints: Sequence[Tuple[str, float, float]]) -> str:
    """The joint entries of (name, effort limit [N m], initial angle [rad])."""
    out = []
    for name, limit, q0 in joints:
        out.append(
            f'    <joint name="{name}">\n'
            f'      <command_interface name="effort"><param name="min">{_n(-limit)}</param>'
            f'<param name="max">{_n(limit)}</param></command_interface>\n'
            f'      <state_interface name="position"><param name="initial_value">{_n(q0)}'
            '</param></state_interface>\n'
            '      <state_interface name="velocity"><param name="initial_value">0</param>'
            '</state_interface>\n'
            '      <state_interface name="effort"><param name="initial_value">0</param>'
            '</state_interface>\n'
            '    </joint>\n')
    return ''.join(out)


def _cells(cells: Sequence[Tuple[str, str, float]], shares: Sequence[float] = None) -> str:
    """The sensor entries of (corner, foot link, x [m]), with initial forces ``shares`` [N]."""
    out = []
    for k, (corner, foot, x) in enumerate(cells):
        initial = '' if shares is None else \
            f'<param name="initial_value">{_n(shares[k])}</param>'
        out.append(f'    <sensor name="{load_cell(corner)}">\n'
                   f'      <state_interface name="{LOAD_CELL_INTERFACE}">{initial}'
                   '</state_interface>\n'
                   f'      <param name="frame_id">{foot}</param>\n'
                   f'      <param name="x">{_n(x)}</param>\n    </sensor>\n')
    return ''.join(out)


def _of(robot):
    """(joints, cells) of a description, as :func:`_joints` and :func:`_cells` take them."""
    corners = UPRIGHT_CORNER_NAMES if robot.plant == PLANT_UPRIGHT else CORNER_NAMES
    feet = robot.foot_links
    cells = [(c, feet[0] if len(feet) == 1 else feet[k // 2], x)
             for k, (c, x) in enumerate(zip(corners, robot.cell_x))]
    return list(zip(robot.joint_names, robot.effort_limits, robot.initial_q)), cells


def _block(name: str, plugin: str, params: Dict[str, str], body: str) -> str:
    prm = ''.join(f'      <param name="{k}">{v}</param>\n' for k, v in params.items())
    return (f'  <ros2_control name="{name}" type="system">\n'
            f'    <hardware>\n      <plugin>{plugin}</plugin>\n{prm}    </hardware>\n'
            f'{body}  </ros2_control>\n')


#: GenericSystem's own parameters: each command mirrored into the state of its name.
MOCK_PARAMS = {'calculate_dynamics': 'false'}


class MockHardware:
    """mock_components/GenericSystem: joints and load cells in one component."""

    name = 'mock'

    def blocks(self, robot) -> str:
        joints, cells = _of(robot)
        return _block(robot.name, 'mock_components/GenericSystem', MOCK_PARAMS,
                      _joints(joints) + _cells(cells, weight_shares(robot)))


class TopicHardware:
    """The sim behind the controller manager: the joints through JointStateTopicSystem, the
    load cells through CMTopicSystem (module docstring)."""

    name = 'topics'

    def blocks(self, robot) -> str:
        joints_hw, cells_hw = hardware_names(robot.name)
        joints, cells = _of(robot)
        return (_block(joints_hw, 'joint_state_topic_hardware_interface/JointStateTopicSystem',
                       {'joint_states_topic': HARDWARE_JOINT_STATES,
                        'joint_commands_topic': HARDWARE_JOINT_COMMANDS,
                        'trigger_joint_command_threshold': '-1'}, _joints(joints)) +
                _block(cells_hw, 'cm_topic_hardware_component/CMTopicSystem', {},
                       _cells(cells, weight_shares(robot))))


HARDWARE = {h.name: h for h in (MockHardware(), TopicHardware())}

_BLOCK = re.compile(r'[ \t]*<ros2_control\b.*?</ros2_control>[ \t]*\n?', re.S)


def seed_block(robot_name: str, joints: Sequence[Tuple[str, float, float]],
               cells: Sequence[Tuple[str, str, float]]) -> str:
    """The mock block from plain values - (joint, effort limit, initial angle), (corner, foot
    link, x) - without the cells' initial values: what the URDF writer puts in for the
    description reader to read the robot from, before :func:`with_ros2_control` writes the
    block from that description."""
    return _block(robot_name, 'mock_components/GenericSystem', MOCK_PARAMS,
                  _joints(joints) + _cells(cells))


def with_ros2_control(text: str, hardware: str = 'mock') -> str:
    """The URDF ``text`` with its ``<ros2_control>`` blocks replaced by those of ``hardware``
    (:data:`HARDWARE`), written from the robot it describes (DescriptionError if it describes
    none the system can use)."""
    from cop_balance_msgs_py.description import load
    if hardware not in HARDWARE:
        raise ValueError(f'hardware must be one of {", ".join(HARDWARE)}, got {hardware!r}')
    robot = load(text)
    bare = _BLOCK.sub('', text)
    end = bare.rindex('</robot>')
    head = bare[:end].rstrip('\n') + '\n\n'
    return head + HARDWARE[hardware].blocks(robot) + bare[end:]
