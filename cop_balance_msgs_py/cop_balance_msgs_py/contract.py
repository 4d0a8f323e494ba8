"""Topic contract constants (no rclpy import).

Frame and sign conventions follow Ito et al. (IFAC 2003), section 3:

* x is lateral, positive towards the LEFT foot; the origin is the midpoint of the two ankles
  (eq. 18). CoP values on ``/cop/*`` are in that frame, in metres.
* Joint positions on ``/joint_states`` are the joint angles q (rad) of the shipped URDF
  (``cop_balance_sim/urdf/cop_biped.urdf``: tree pelvis -> leg -> foot, every axis the sagittal
  +y, right-handed with x left and z up, all zero with the legs vertical). The paper's angles are
  theta = JOINT_SIGN * q + JOINT_OFFSET (element-wise, order of JOINT_NAMES):
  theta_RA = -q_RA, theta_RH = pi/2 + q_RH, theta_LH = pi/2 - q_LH, theta_LA = q_LA.
  Efforts transform with the same signs (virtual work: tau_q = JOINT_SIGN * tau_theta).
"""

import math

__all__ = [
    'NODE_SIM', 'NODE_CONTROLLER', 'NODE_TRAJECTORY', 'NODE_RECORDER', 'NODE_MARKERS',
    'NODE_NAMES', 'NODE_WAIT_MATCHED', 'TOPIC_MARKERS', 'TOPIC_EXTERNAL_FORCE', 'TOPIC_TRUE_COP',
    'TOPIC_JOINT_STATES', 'TOPIC_FOOT_FORCES', 'TOPIC_COMMANDS', 'TOPIC_COP_DESIRED',
    'TOPIC_COP_MEASURED', 'TOPIC_CONTROLLER_STATE', 'TOPIC_CLOCK', 'TOPIC_DIAGNOSTICS',
    'TOPIC_TYPES',
    'SENSOR_TOPICS', 'JOINT_NAMES', 'CORNER_NAMES', 'CORNER_FRAMES', 'WORLD_FRAME',
    'JOINT_SIGN', 'JOINT_OFFSET', 'STATE_JOINT_PHI', 'STATE_JOINT_INTEGRAL',
    'STATE_JOINT_DESIRED',
    'COMMAND_RATE_HZ', 'FORCE_ARROW_SCALE', 'PLANT_DOUBLE_SUPPORT', 'PLANT_UPRIGHT', 'PLANT_NAMES',
    'UPRIGHT_JOINT_NAMES', 'UPRIGHT_CORNER_NAMES', 'UPRIGHT_CORNER_FRAMES',
    'STATE_JOINT_THETA', 'STATE_JOINT_FORCE_INTEGRAL', 'PlantStreams', 'plant_streams',
    'TOPIC_ROBOT_DESCRIPTION', 'relative', 'qualified', 'normalize_namespace',
    'STATUS_CONTROLLER', 'STATUS_RECORDER', 'MATCHED_READERS', 'MATCHED_WRITERS', 'G',
    'LOAD_CELL_INTERFACE', 'load_cell', 'HARDWARE_JOINT_STATES', 'HARDWARE_JOINT_COMMANDS',
    'hardware_names', 'cell_cop',

]

NODE_SIM = 'cop_balance_sim'
NODE_CONTROLLER = 'cop_balance_controller'
NODE_TRAJECTORY = 'cop_balance_trajectory'
NODE_RECORDER = 'cop_balance_recorder'
NODE_MARKERS = 'cop_balance_markers'
NODE_NAMES = (NODE_SIM, NODE_CONTROLLER, NODE_TRAJECTORY, NODE_RECORDER, NODE_MARKERS)
#: The launch file's gate before the sim (cop_balance_tools.nodes.wait_matched), not a scenario
#: node.
NODE_WAIT_MATCHED = 'cop_balance_wait_matched'

#: Joint order of /effort_controller/commands (ros2_control JointGroupEffortController order).
#: /joint_states is matched by name, never by position.
JOINT_NAMES = ('right_ankle', 'right_hip', 'left_hip', 'left_ankle')
JOINT_SIGN = (-1.0, 1.0, -1.0, 1.0)
JOINT_OFFSET = (0.0, math.pi / 2.0, math.pi / 2.0, 0.0)

#: Foot-edge load cells of eq. (18): right outer, right inner, left inner, left outer.
CORNER_NAMES = ('right_outer', 'right_inner', 'left_inner', 'left_outer')


def load_cell(corner: str) -> str:
    """The load cell of a corner: its frame (the wrench's frame_id) and its ros2_control
    sensor's name."""
    return corner + '_load_cell'


CORNER_FRAMES = tuple(load_cell(name) for name in CORNER_NAMES)
WORLD_FRAME = 'world'
#: Gravitational acceleration of the world the robots stand in [m/s^2]: the simulators' gravity,
#: the controllers' models and the robots' weights, declared here once.
G = 9.81

#: Models: the frontal-plane double support of sections 3-4 (default) and the sagittal
#: upright posture of section 2 (one joint 'ankle', heel and toe load cells). Both sim and
#: controller take it as their read-only `plant` parameter.
PLANT_DOUBLE_SUPPORT = 'double_support'
PLANT_UPRIGHT = 'upright'
PLANT_NAMES = (PLANT_DOUBLE_SUPPORT, PLANT_UPRIGHT)
#: Upright model: theta = the 'ankle' joint angle (body lean, + towards the toe), effort the
#: ankle torque; x of /cop/* is then the sagittal CoP from the ankle, + towards the toe (eq. 14).
UPRIGHT_JOINT_NAMES = ('ankle',)
UPRIGHT_CORNER_NAMES = ('heel', 'toe')
UPRIGHT_CORNER_FRAMES = tuple(load_cell(name) for name in UPRIGHT_CORNER_NAMES)

#: ros2_control: each load cell is a hardware sensor of that name (the frame above) with one
#: state interface, the vertical force [N]; its force_torque_sensor_broadcaster reads it.
LOAD_CELL_INTERFACE = 'force.z'
#: The simulator as ros2_control hardware behind a genuine controller manager (ros-controls'
#: topic-based components): ``joint_state_topic_hardware_interface/JointStateTopicSystem``
#: reads the joints from HARDWARE_JOINT_STATES (sensor_msgs/JointState, sensor-data QoS) and
#: writes the effort commands to HARDWARE_JOINT_COMMANDS (JointState, reliable depth 1);
#: ``cm_topic_hardware_component/CMTopicSystem`` reads the load cells from pal_statistics
#: names / values topics of its own node, ``<hardware>/names`` and ``<hardware>/values``
#: (:func:`hardware_names`), entries ``state_interface.<sensor>/force.z``. Relative names: in a
#: namespace they move with the controller manager and the sim.
HARDWARE_JOINT_STATES = 'cop_balance_sim/hardware/joint_states'
HARDWARE_JOINT_COMMANDS = 'cop_balance_sim/hardware/joint_commands'


def cell_cop(F, cell_world_x) -> float:
    """P_CoP [m] of vertical load-cell forces F [N] at lateral positions ``cell_world_x`` [m]:
    the point about which their moment vanishes - eq. (18) for the four foot edges, eq. (14)
    for heel and toe; the one form of it the controller, the sim's truth and the reports use.
    NaN when they carry no load (sum <= 0)."""
    total = sum(F)
    if not total > 0.0:
        return math.nan
    return sum(f * x for f, x in zip(F, cell_world_x)) / total


def hardware_names(robot_name: str):
    """The two ros2_control hardware components of a robot behind the topic-based components
    (joints, load cells), as their ``<ros2_control name>``: the controller manager names each
    component's node after it in lower case."""
    base = robot_name.lower().replace('/', '_')
    return base + '_joints', base + '_load_cells'


TOPIC_JOINT_STATES = '/joint_states'
TOPIC_FOOT_FORCES = {name: '/foot_forces/' + name
                     for name in CORNER_NAMES + UPRIGHT_CORNER_NAMES}
TOPIC_COMMANDS = '/effort_controller/commands'
TOPIC_COP_DESIRED = '/cop/desired'
TOPIC_COP_MEASURED = '/cop/measured'
TOPIC_CONTROLLER_STATE = '/cop_balance_controller/state'
TOPIC_CLOCK = '/clock'
#: std_msgs/String: the URDF of the robot, transient local (as robot_state_publisher offers it).
TOPIC_ROBOT_DESCRIPTION = '/robot_description'
#: diagnostic_msgs/DiagnosticArray of the nodes (faults, safe modes, counts), as on any ROS robot.
TOPIC_DIAGNOSTICS = '/diagnostics'
#: Names of the controller's and the recorder's DiagnosticStatus on TOPIC_DIAGNOSTICS.
STATUS_CONTROLLER = NODE_CONTROLLER + ': balance'
STATUS_RECORDER = NODE_RECORDER + ': recording'
#: Key prefixes (then the full topic name) of those statuses' values: the readers each of the
#: controller's publishers has matched, the publishers each of the recorder's readers has
#: matched. The graph shows that endpoints exist, not that they have matched: a sample sent
#: before its writer and reader have matched is not delivered, so a launcher starts the sim
#: once these counts reach what the graph shows (cop-balance run).
MATCHED_READERS = 'matched readers of '
MATCHED_WRITERS = 'matched writers of '
#: visualization_msgs/MarkerArray in WORLD_FRAME drawn from the sensor streams (RViz, Foxglove).
TOPIC_MARKERS = '/cop_balance/markers'
#: geometry_msgs/WrenchStamped: the external force the sim applies to the body CoG (force.x
#: lateral, force.z vertical [N], WORLD_FRAME); transient local, sent when set and on each
#: change. Simulator truth, which a hardware driver does not have.
TOPIC_EXTERNAL_FORCE = '/sim/external_force'
#: geometry_msgs/PointStamped: the CoP of the simulator's true (unimpaired) corner forces,
#: point.x [m] in WORLD_FRAME (eq. 18 with the description's cell positions; NaN with no load),
#: one per sensor sample, stamped like the sample. Simulator truth, which a hardware driver
#: does not have: metrics give their "true" figures from it.
TOPIC_TRUE_COP = '/sim/true_cop'

#: Names of the joints in the controller's state message (sensor_msgs/JointState):
#: 'phi' carries position phi [rad], velocity phi_dot [rad/s], effort tau_phi [N m];
#: 'cop_integral' carries position int(P_d - P_CoP) dt [m s] and effort K_f * integral [N m];
#: 'cop_desired' carries position the desired CoP the step used, after clamping [m] (what a
#: replay needs to reproduce the step exactly). After the model's names, one entry per commanded
#: joint (its name, command order): the sample's position and velocity and the effort
#: commanded for it [N m] - the controller's output with the stamp of the sample it answers
#: (ros2_controllers' state messages carry theirs), so a command pairs with its sample even
#: when the two topics arrive out of order.
STATE_JOINT_PHI = 'phi'
STATE_JOINT_INTEGRAL = 'cop_integral'
STATE_JOINT_DESIRED = 'cop_desired'
#: Upright model: 'theta' (position theta, velocity theta_dot, effort tau) and 'force_integral'
#: (position tau_f = int (F_H - F_T - D_d) dt [N s] of eq. 8, effort K_f tau_f [N m]).
STATE_JOINT_THETA = 'theta'
STATE_JOINT_FORCE_INTEGRAL = 'force_integral'

#: Nominal sample rate of the sensor streams and of the command loop [Hz].
COMMAND_RATE_HZ = 1000.0

#: Arrow length per newton where a force is drawn (markers, animation, the sim's window) [m/N]:
#: 12 N, a quarter of the shipped robot at rest, is 72 mm.
FORCE_ARROW_SCALE = 0.006

TOPIC_TYPES = {
    TOPIC_JOINT_STATES: 'sensor_msgs/msg/JointState',
    **{topic: 'geometry_msgs/msg/WrenchStamped' for topic in TOPIC_FOOT_FORCES.values()},
    TOPIC_COMMANDS: 'std_msgs/msg/Float64MultiArray',
    TOPIC_COP_DESIRED: 'geometry_msgs/msg/PointStamped',
    TOPIC_COP_MEASURED: 'geometry_msgs/msg/PointStamped',
    TOPIC_CONTROLLER_STATE: 'sensor_msgs/msg/JointState',
    TOPIC_CLOCK: 'rosgraph_msgs/msg/Clock',
    TOPIC_DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
    TOPIC_ROBOT_DESCRIPTION: 'std_msgs/msg/String',
    TOPIC_MARKERS: 'visualization_msgs/msg/MarkerArray',
    TOPIC_EXTERNAL_FORCE: 'geometry_msgs/msg/WrenchStamped',
    TOPIC_TRUE_COP: 'geometry_msgs/msg/PointStamped',
}

#: The five streams of one sensor sample; all carry the same header.stamp.
SENSOR_TOPICS = (TOPIC_JOINT_STATES,) + tuple(TOPIC_FOOT_FORCES[c] for c in CORNER_NAMES)


def relative(topic: str) -> str:
    """The name a node creates its endpoint with: relative to its namespace (ROS convention),
    so ``--ros-args -r __ns:=/robot1`` moves the node and its topics. The TOPIC_* constants
    are the names in the root namespace."""
    return topic.lstrip('/')


def normalize_namespace(namespace: str) -> str:
    """'/robot1' for 'robot1', '/robot1/' or '/robot1'; '/' for '' or '/'."""
    ns = '/' + namespace.strip('/')
    return ns


def qualified(topic: str, namespace: str = '/') -> str:
    """The fully qualified name of a contract topic in ``namespace``."""
    ns = normalize_namespace(namespace)
    return (ns.rstrip('/') + '/' + relative(topic)) if ns != '/' else '/' + relative(topic)


class PlantStreams:
    """The joints, load cells and state names of one model."""

    def __init__(self, joints, corners, frames, state_names) -> None:
        self.joints = tuple(joints)
        self.corners = tuple(corners)
        self.frames = tuple(frames)
        self.state_names = list(state_names)
        self.corner_topics = tuple(TOPIC_FOOT_FORCES[c] for c in self.corners)
        self.sensor_topics = (TOPIC_JOINT_STATES,) + self.corner_topics


#: The topic set of each model.
PLANT_STREAMS = {
    PLANT_DOUBLE_SUPPORT: PlantStreams(
        JOINT_NAMES, CORNER_NAMES, CORNER_FRAMES,
        [STATE_JOINT_PHI, STATE_JOINT_INTEGRAL, STATE_JOINT_DESIRED]),
    PLANT_UPRIGHT: PlantStreams(
        UPRIGHT_JOINT_NAMES, UPRIGHT_CORNER_NAMES, UPRIGHT_CORNER_FRAMES,
        [STATE_JOINT_THETA, STATE_JOINT_FORCE_INTEGRAL, STATE_JOINT_DESIRED]),
}


def plant_streams(plant: str) -> PlantStreams:
    """The joints, load cells and state names of ``plant`` (ValueError for an unknown one)."""
    try:
        return PLANT_STREAMS[plant]
    except KeyError:
        raise ValueError(f'plant must be one of {PLANT_NAMES}, got {plant!r}') from None
