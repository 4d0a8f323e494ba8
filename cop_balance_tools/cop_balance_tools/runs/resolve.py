"""One resolution of a run: which parameter files apply in which order, the robot and its
description, and what is designed for it - resolved once, in memory, by :func:`resolve` for
every way a run comes up (``cop-balance run``, headless runs and studies, ``compare``,
``gains``, the launch file). No rclpy: the nodes are not needed to know what they will get.

Order, as rcl applies parameter files (later wins): config/cop_balance.yaml, then the run's
own parameters (gains designed for the robot where no file sets any - config/cop_balance.yaml
sets none; with ``run --robot`` also the model, the URDF and the paper's schedule scaled to the
robot), then the user's files. Against a driver (no sim, no ``--robot``) the robot is the
driver's description, which only the controller node reads: it designs the gains itself.
"""

from dataclasses import dataclass
import os
from pathlib import Path
import sys
from typing import Callable, Dict, List, Optional, Sequence, Tuple, Union

from cop_balance_msgs_py import (PLANT_DOUBLE_SUPPORT, NODE_CONTROLLER, NODE_SIM,
                                 NODE_TRAJECTORY)
from cop_balance_msgs_py.paramspec import renamed_hint

#: A parameter file, or a parameter file's content ({node: {'ros__parameters': {...}}}).
Source = Union[Path, dict]


def config_dir() -> Path:
    """config/ of the source tree, else the installed share/cop_balance_tools/config."""
    env = os.environ.get('COP_BALANCE_CONFIG_DIR')
    if env:
        return Path(env)
    here = Path(__file__).resolve().parents[3] / 'config'
    if (here / 'cop_balance.yaml').exists():
        return here
    share = Path(sys.prefix) / 'share' / 'cop_balance_tools' / 'config'
    if (share / 'cop_balance.yaml').exists():
        return share
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('cop_balance_tools')) / 'config'
    except Exception:
        raise FileNotFoundError('cannot find config/cop_balance.yaml (set COP_BALANCE_CONFIG_DIR)')


def document(source: Source) -> dict:
    """A parameter file's content."""
    if isinstance(source, dict):
        return source
    import yaml
    return yaml.safe_load(Path(source).read_text()) or {}


def file_params(sources: Sequence[Source], node: str) -> dict:
    """The parameters these ROS parameter files give ``node``, as rcl applies them: file after
    file, in each the ``/**`` section, then the node's (``NODE`` or ``/NODE``); later wins."""
    values = {}
    for source in sources:
        doc = document(source)
        for section in ('/**', node, '/' + node):
            values.update((doc.get(section) or {}).get('ros__parameters') or {})
    return values


def node_values(specs, node: str, sources: Sequence[Source]) -> dict:
    """A node's parameter values: its declared defaults (``specs``, ParamSpec), then what the
    files give it (:func:`file_params`)."""
    return {**{s.name: s.default for s in specs}, **file_params(sources, node)}


#: Parameters rclpy declares on every node itself.
RCLPY_PARAMS = ('use_sim_time', 'start_type_description_service')


def check_declared(files: Sequence[Path]) -> None:
    """ValueError naming each parameter a file sets for the sim, the controller or the
    trajectory node that the node does not declare: rcl hands it over and the node ignores it,
    so a misspelt gain would run with its default unseen."""
    specs = node_specs()
    for source in files:
        doc = document(source)
        for node, names in specs.items():
            declared = {s.name for s in names} | set(RCLPY_PARAMS)
            for section in (node, '/' + node):
                given = (doc.get(section) or {}).get('ros__parameters') or {}
                unknown = sorted(set(given) - declared)
                if unknown:
                    raise ValueError(f'{source}: {node} declares no parameter '
                                     f'{", ".join(unknown)}{renamed_hint(unknown)} (its '
                                     'parameters: docs/parameters.md)')


def node_specs() -> Dict[str, tuple]:
    """The parameter declarations of the nodes a run's files configure."""
    from cop_balance_controller.controller_params import PARAMS as CTRL
    from cop_balance_controller.trajectory_node import PARAMS as TRAJ
    from cop_balance_sim.sim_params import PARAMS as SIM
    return {NODE_SIM: SIM, NODE_CONTROLLER: CTRL, NODE_TRAJECTORY: TRAJ}


@dataclass(frozen=True)
class RunSetup:
    """A resolved run (:func:`resolve`)."""

    defaults: Path                      # config/cop_balance.yaml
    user_files: Tuple[Path, ...]        # the user's parameter files, in order
    own: Dict[str, dict]                # {node: {name: value}}: the run's own parameters
    robot: object                       # the RobotDescription the nodes get
    robot_file: Optional[Path]          # ``run --robot``'s URDF (None: the parameters')
    notes: Tuple[str, ...]              # what was designed, for the log

    def own_document(self) -> dict:
        """The run's own parameters as a standard parameter file's content."""
        return {node: {'ros__parameters': values} for node, values in self.own.items()}

    def sources(self) -> List[Source]:
        """Every parameter source in the order rcl applies them."""
        return [self.defaults] + ([self.own_document()] if self.own else []) + \
            list(self.user_files)

    def node_sources(self, node: str) -> List[Source]:
        """What ``node`` is handed, in order: the files, with the run's own parameters as
        this node's {name: value} (as a launch file's ``parameters=`` takes them)."""
        own = self.own.get(node)
        return [self.defaults] + ([dict(own)] if own else []) + list(self.user_files)

    def params(self, node: str) -> dict:
        """What the sources set for ``node`` (no declared defaults)."""
        return file_params(self.sources(), node)

    def values(self, node: str) -> dict:
        """``node``'s parameter values: declared defaults, then the sources."""
        return node_values(node_specs()[node], node, self.sources())

    @property
    def plant(self) -> str:
        """The controller's plant model (the sim's must be the same)."""
        return self.params(NODE_CONTROLLER).get('plant', PLANT_DOUBLE_SUPPORT)


def resolve(params_files: Sequence = (), robot_file=None, sim: bool = True,
            log: Callable[[str], None] = None) -> RunSetup:
    """Resolve a run from the user's parameter files (over config/cop_balance.yaml) and, for
    ``run --robot``, the robot's URDF: what every node gets, the robot, and (with a robot)
    the gains and the schedule designed for it where the user's files set none, each logged
    (``log``, default none). With ``sim``, the sim's model must be the controller's."""
    from cop_balance_msgs_py.description import load_file
    user = tuple(Path(f) for f in params_files)
    defaults = config_dir() / 'cop_balance.yaml'
    for f in (defaults,) + user:
        if not f.is_file():
            raise FileNotFoundError(f'parameter file {f} not found')
    check_declared((defaults,) + user)
    notes: List[str] = []
    files = [defaults, *user]
    if robot_file:
        robot = load_file(robot_file)
        own = _designed_for(robot, Path(robot_file), files, notes)
    else:
        from cop_balance_sim.robots import DEFAULT_ROBOTS
        plant = file_params(files, NODE_CONTROLLER).get('plant', PLANT_DOUBLE_SUPPORT)
        robot = load_file(file_params(files, NODE_SIM).get('robot_description_file')
                          or DEFAULT_ROBOTS[plant])
        # With a sim the robot is the sim's; without, the driver's (the controller designs).
        gains = _gains_for(robot, files, {}, notes) if sim else {}
        own = {NODE_CONTROLLER: gains} if gains else {}
    setup = RunSetup(defaults, user, own, robot, Path(robot_file) if robot_file else None,
                     tuple(notes))
    sim_plant = setup.params(NODE_SIM).get('plant', PLANT_DOUBLE_SUPPORT)
    if sim and sim_plant != setup.plant:
        raise ValueError(f'the parameter files give the controller plant {setup.plant!r} but '
                         f'the sim plant {sim_plant!r}: set both (config/upright.yaml does)')
    for note in notes if log is not None else ():
        log(note)
    return setup


def _gains_for(robot, files: Sequence[Source], controller: dict, notes: List[str]) -> dict:
    """K_p, K_d, K_f designed for ``robot`` (the plant's pole rule, as the controller node
    designs them from the description it gets) where none of ``files`` sets a gain, with a
    note naming them and the loop's poles; {} where a file sets one. ``controller``: the
    run's other own controller parameters (the plant)."""
    from cop_balance_controller.plants import format_pole, Hardware, PLANTS
    if any(file_params(files, NODE_CONTROLLER).get(k) is not None for k in ('kp', 'kd', 'kf')):
        return {}
    plant = PLANTS[robot.plant]
    pole, (kp, kd, kf) = plant.default_gains(robot)
    gains = {'kp': kp, 'kd': kd, 'kf': kf}
    # The loop the controller will check: its values with these gains.
    values = {**node_values(node_specs()[NODE_CONTROLLER], NODE_CONTROLLER, files),
              **controller, **gains}
    poles = plant.stability(plant.law_params(values, robot), Hardware.of(values), robot,
                            0.0).poles
    notes.append(f'gains designed for {robot.name}: kp={kp:g} kd={kd:g} kf={kf:g} (triple '
                 f'pole at -{pole:.4g} 1/s = -{plant.DESIGN_POLE} / sqrt(L / g); poles '
                 f'{", ".join(format_pole(z) for z in poles)})')
    return gains


def _designed_for(robot, robot_file: Path, files: Sequence[Source], notes: List[str]) -> dict:
    """``run --robot``'s own parameters: the plant and the URDF for sim and controller, and
    what the parameter files do not set - gains designed for the robot (:func:`_gains_for`)
    and the paper's schedule scaled to its support polygon - with a note of each design."""
    from cop_balance_controller.plants import PLANTS
    plant = PLANTS[robot.plant]
    controller = {'plant': robot.plant}
    controller.update(_gains_for(robot, files, controller, notes))
    own = {NODE_SIM: {'plant': robot.plant,
                      'robot_description_file': str(robot_file.resolve())},
           NODE_CONTROLLER: controller}
    if file_params(files, NODE_TRAJECTORY).get('schedule_positions') is None:
        times, positions = plant.schedule(robot)
        notes.append(f'schedule for {robot.name}: P_d = {list(positions)} m at t = '
                     f'{list(times)} s (the paper\'s, scaled to its support polygon)')
        own[NODE_TRAJECTORY] = {'schedule_times': list(times),
                                'schedule_positions': list(positions)}
    return own
