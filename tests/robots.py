"""The shipped robots as the tests use them: every dimension from the robot descriptions
(cop_balance_sim/urdf, written from config/robots/*.yaml), none written here."""

from cop_balance_controller.controller_params import PARAMS
from cop_balance_controller.cop_feedback import ControllerParams
from cop_balance_controller.model import BipedModel
from cop_balance_controller.upright import UprightParams
from cop_balance_msgs_py.paramspec import build, defaults
from cop_balance_sim.robots import DEFAULT_ROBOTS, default_robot

ROBOT = default_robot('double_support')
UPRIGHT = default_robot('upright')
MODEL = BipedModel.from_description(ROBOT)
URDF = DEFAULT_ROBOTS['double_support']
UPRIGHT_URDF = DEFAULT_ROBOTS['upright']
WEIGHT = ROBOT.weight                       # [N]
UPRIGHT_WEIGHT = UPRIGHT.weight
#: The geometry ControllerParams takes from the description.
GEOMETRY = dict(x_f=ROBOT.x_f, l_f=ROBOT.l_f, L=ROBOT.L, l_B=ROBOT.l_B,
                ankle_effort_limit=ROBOT.effort_limits[0], hip_effort_limit=ROBOT.effort_limits[1])


def controller_params(**kw) -> ControllerParams:
    """ControllerParams of the shipped biped from the parameters' declared defaults (keyword
    arguments override, the geometry and effort limits too)."""
    given = {'joint_sign': ROBOT.joint_sign, 'joint_offset': ROBOT.joint_offset, **GEOMETRY}
    return build(ControllerParams, {**defaults(PARAMS), **kw},
                 **{k: kw.get(k, v) for k, v in given.items()})


def upright_params(**kw) -> UprightParams:
    """UprightParams of config/upright.yaml over the declared defaults (keyword arguments
    override)."""
    from cop_balance_msgs_py import NODE_CONTROLLER
    from cop_balance_tools.runs.headless import parameter_values
    from cop_balance_tools.runs.resolve import config_dir
    values = parameter_values([config_dir() / 'upright.yaml'])[NODE_CONTROLLER]
    return build(UprightParams, {**values, **kw}, l=kw.get('l', UPRIGHT.l),
                 ankle_effort_limit=kw.get('ankle_effort_limit', UPRIGHT.effort_limits[0]))


def publish_description(node, text: str = None):
    """Latch the robot description on the node's robot_description topic, as
    robot_state_publisher does next to a ros2_control driver (keep the returned publisher)."""
    from std_msgs.msg import String
    from cop_balance_msgs_py import relative, TOPIC_ROBOT_DESCRIPTION
    from cop_balance_msgs_py.qos import DESCRIPTION_QOS
    pub = node.create_publisher(String, relative(TOPIC_ROBOT_DESCRIPTION), DESCRIPTION_QOS)
    pub.publish(String(data=ROBOT.text if text is None else text))
    return pub


def description_params(model: str = 'double_support') -> str:
    """A parameter file giving the controller the shipped robot's description, as launch files
    hand ``robot_description`` to it (for controller processes started without a sim)."""
    import tempfile
    from cop_balance_tools.runs.launcher import description_params
    text = (ROBOT if model == 'double_support' else UPRIGHT).text
    return str(description_params(tempfile.mkdtemp(prefix=f'cop_balance_test_{model}_'), text))
