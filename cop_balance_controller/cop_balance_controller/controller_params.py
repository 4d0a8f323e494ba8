"""The controller node's parameters, declared once: the common ones here, the plant models'
own in :mod:`cop_balance_controller.plants` (every model's are declared, so one params file
serves any model; the ``model`` parameter picks the one in use)."""

from cop_balance_msgs_py.contract import PLANT_DOUBLE_SUPPORT
from cop_balance_msgs_py.paramspec import ParamSpec

from cop_balance_controller.plants import PLANTS

#: The association rule's window, a fraction of the period (sampling.SampleAssembler): also
#: what the bag analysis and check-driver group by.
STAMP_TOLERANCE = 0.5

COMMON = (
    ParamSpec('plant', PLANT_DOUBLE_SUPPORT, 'the plant model and its law: '
              + '; '.join(f'{p.name}: {p.__doc__.splitlines()[0]}' for p in PLANTS.values()),
              choices=tuple(PLANTS), read_only=True),
    ParamSpec('law', 'cop_feedback', 'cop_feedback: the paper\'s law (26); joint_trajectory: '
              'joint PD tracking of the nominal model\'s static postures; zmp_stabilizer: that '
              'plus a CoP damping control (double support only)',
              choices=tuple(PLANTS[PLANT_DOUBLE_SUPPORT].LAWS), read_only=True),
    # Not set by the parameters: designed from the robot description (a triple pole at
    # -DESIGN_POLE / sqrt(L / g), as `cop-balance run --robot`); the defaults are the paper's
    # gains for the shipped robot, which config/cop_balance.yaml sets.
    ParamSpec('kp', 81.89, 'K_p of eq. (26), sway stiffness (unset: designed from the robot '
              'description)', 'N m/rad', (0.0, 2000.0), designed=True),
    ParamSpec('kd', 14.59, 'K_d of eq. (26), sway damping (unset: designed)', 'N m s/rad',
              (0.0, 500.0), designed=True),
    ParamSpec('kf', 787.5, 'K_f of eq. (26), CoP integral gain (unset: designed)', 'N m/(m s)',
              (0.0, 20000.0), designed=True),
    ParamSpec('robot_description', '', 'the robot\'s URDF text (as ros2_control passes it); '
              'empty: read once from the robot_description topic (the sim publishes it)',
              read_only=True),
    ParamSpec('ankle_effort_limit', 0.0, 'ankle effort limit (0: the description\'s; at most '
              'that)', 'N m', (0.0, 1.0e4)),
    ParamSpec('integral_limit', 0.05, 'cap of the integral, in the plant model\'s unit ('
              + ', '.join(f'{p.name}: {p.integral_unit}' for p in PLANTS.values()) + ')', '',
              (0.0, 1000.0)),
    ParamSpec('min_total_force', 5.0, 'below this total vertical force the CoP is undefined',
              'N', (0.0, 1000.0)),
    ParamSpec('cop_margin', 0.005, 'desired CoP kept this far inside the support polygon', 'm',
              (0.0, 0.1)),
    ParamSpec('cop_filter_hz', 0.0, 'first-order low-pass of the load-cell forces before the '
              'CoP (0: none; restarts with the law, bumpless)', 'Hz', (0.0, 10000.0)),
    ParamSpec('velocity_filter_hz', 0.0, 'first-order low-pass of the coordinate\'s rate '
              '(phi_dot, theta_dot) for the damping term (0: none)', 'Hz', (0.0, 10000.0)),
    ParamSpec('observer_pole', 0.0, 'triple pole of the sway observer (reduced model driven '
              'by the commanded tau_phi, corrected by the encoders\' phi) whose phi and phi_dot '
              'the law uses (0: none; double support; excludes velocity_filter_hz)', '1/s',
              (0.0, 600.0)),
    ParamSpec('sensor_delay', 0.0, 'the hardware\'s sensor transport delay, for the stability '
              'check and margins (double support)', 's', (0.0, 1.0)),
    ParamSpec('command_delay', 0.0, 'the hardware\'s delay before a command acts, for the '
              'stability check', 's', (0.0, 1.0)),
    ParamSpec('actuator_time_constant', 0.0, 'the actuators\' first-order lag, for the '
              'stability check', 's', (0.0, 10.0)),
    ParamSpec('allow_unstable_gains', False,
              'accept gains whose linearized closed loop is unstable (experiments only)'),
    ParamSpec('nominal_rate_hz', 1000.0, 'expected sample rate (dt of the first sample)', 'Hz',
              (1.0, 100000.0), read_only=True),
    ParamSpec('max_corner_force', 1000.0, 'a corner force beyond this is a sensor fault', 'N',
              (1.0, 1.0e6)),
    ParamSpec('min_corner_force', -1.0, 'a corner force below this is a sensor fault; between '
              'it and 0 it is a tared load cell\'s offset and noise about zero, used as read',
              'N', (-1.0e3, 0.0)),
    ParamSpec('max_joint_speed', 100.0, 'a joint speed beyond this is a sensor fault', 'rad/s',
              (0.1, 1.0e4)),
    ParamSpec('max_joint_angle', 6.2832, 'a |joint angle| beyond this is a sensor fault', 'rad',
              (0.1, 100.0)),
    ParamSpec('sensor_timeout', 0.1, 'no complete sample for this long: safe mode', 's',
              (0.005, 60.0)),
    ParamSpec('stamp_tolerance', STAMP_TOLERANCE, 'a load-cell message belongs to the sample '
              'whose joint-state stamp is nearest to its own if within this fraction of the '
              'period the joint stamps show (0.5: any constant offset of a stream under half a '
              'period)', '', (0.0, 0.5), read_only=True),
    ParamSpec('max_stamp_jump', 1.0, 'a sample stamp this far from the last one is rejected '
              '(twice in a row: a new time base)', 's', (0.001, 3600.0), read_only=True),
    ParamSpec('diagnostics_period', 0.5, 'period of /diagnostics (also sent on every change)',
              's', (0.05, 60.0), read_only=True),
    ParamSpec('min_command_subscribers', 0, 'start gate: readers the command topic must have '
              'matched before the first command (the driver and a recorder: a command sent '
              'before a reader matched never reaches it); 0: command at once', '', (0, 100),
              read_only=True),
    ParamSpec('min_state_subscribers', 0, 'start gate: readers the controller state topic '
              'must have matched before the first command (a recorder)', '', (0, 100),
              read_only=True),
    ParamSpec('start_gate_timeout', 10.0, 'after this long with complete samples and the gate '
              'still closed, command anyway and warn which topic lacked its readers', 's',
              (0.0, 3600.0), read_only=True),
    ParamSpec('episode_hold', 0.5, 'a condition counts as ended after this long without it '
              '(one log line per episode, not per sample)', 's', (0.0, 60.0)),
)


def _all_specs():
    from cop_balance_msgs_py.realtime import PARAMS as REALTIME
    specs = list(COMMON) + list(REALTIME)
    seen = {s.name for s in specs}
    for plant in PLANTS.values():
        for s in plant.specs:
            if s.name not in seen:
                specs.append(s)
                seen.add(s.name)
    return tuple(specs)


#: Every parameter the node declares.
PARAMS = _all_specs()
