"""The sim node's parameters and what follows from their values without ROS: the robot
description they name and the sensor and actuator impairments (the node, headless runs and
the tools read them here; no rclpy, no engine)."""

from cop_balance_msgs_py import PLANT_DOUBLE_SUPPORT, PLANT_NAMES
from cop_balance_msgs_py.description import load, load_file
from cop_balance_msgs_py.paramspec import ParamSpec
from cop_balance_msgs_py.realtime import PARAMS as REALTIME_PARAMS

from cop_balance_sim.engines import ENGINES
from cop_balance_sim.impairments import ImpairmentConfig, VELOCITY_SOURCES
from cop_balance_sim.robots import DEFAULT_ROBOTS


def robot_of(values):
    """The robot description the parameter values name (text, else file, else the model's
    shipped URDF); DescriptionError (a ValueError) when the controller could not use it."""
    text, path = values['robot_description'], values['robot_description_file']
    if not text:
        text = load_file(path or DEFAULT_ROBOTS[values['plant']]).text
    return load(text, values['plant'])


PARAMS = (
    ParamSpec('plant', PLANT_DOUBLE_SUPPORT, 'double_support: the frontal biped of sections 3-4; '
              'upright: the sagittal body on one foot of section 2', choices=PLANT_NAMES,
              read_only=True),
    ParamSpec('theta0', 0.0, 'upright model: initial lean added to the description\'s posture',
              'rad', (-0.5, 0.5), read_only=True),
    ParamSpec('engine', 'pybullet', 'physics engine: pybullet | mujoco (double support only)',
              choices=tuple(ENGINES), read_only=True),
    ParamSpec('mode', 'lockstep', 'lockstep: one step per command; realtime: fixed rate',
              choices=('lockstep', 'realtime'), read_only=True),
    ParamSpec('hardware_interface', 'contract', 'contract: publish the topic contract, take '
              'its commands; ros2_control_topics (mode realtime): be the hardware behind a '
              'controller manager through the topic-based components (docs/hardware.md)',
              choices=('contract', 'ros2_control_topics'), read_only=True),
    ParamSpec('rate_hz', 1000.0, 'physics and sample rate', 'Hz', (10.0, 10000.0),
              read_only=True),
    ParamSpec('solver_iterations', 100, 'pybullet solver iterations', '', (1, 10000),
              read_only=True),
    ParamSpec('friction', 1.0, 'lateral friction of feet and ground', '', (0.0, 10.0),
              read_only=True),
    ParamSpec('robot_description', '', 'the robot\'s URDF text (as ros2_control and '
              'robot_state_publisher take it); empty: robot_description_file', read_only=True),
    ParamSpec('robot_description_file', '', 'the robot\'s URDF file; empty: the shipped robot '
              'of the model', read_only=True),
    ParamSpec('gui', False, 'show the pybullet window', read_only=True),
    ParamSpec('external_force_x', 0.0, 'horizontal external force on the body CoG (+ left; '
              'upright model: + forward)', 'N',
              (-100.0, 100.0)),
    ParamSpec('external_force_y', 0.0, 'vertical external force on the body CoG (+ up)', 'N',
              (-100.0, 100.0)),
    ParamSpec('body_mass_scale', 1.0, 'model mismatch: the simulated body (pelvis) mass and '
              'inertia are the description\'s times this (the controller keeps the '
              'description\'s)', '', (0.1, 10.0), read_only=True),
    ParamSpec('ground_slope', 0.0, 'lateral ground slope, rising to the left', 'rad',
              (-0.3, 0.3)),
    ParamSpec('max_sim_time', 0.0, 'stop stepping at this sim time (0: never)', 's',
              (0.0, 1.0e6)),
    ParamSpec('min_truth_subscribers', 0, 'subscribers /sim/true_cop needs before the first '
              'sample (a recorder: 1, so the bag has the truth from t = 0)', '', (0, 100)),
    ParamSpec('exit_at_end', False, 'at max_sim_time exit (code 0) once the readers have '
              'acknowledged the last sample, instead of holding (a launch file ends with it)',
              read_only=True),
    ParamSpec('min_subscribers', 1, 'subscribers each sensor topic needs before the first '
              'sample (both modes; 0 in realtime: stream at once, as hardware does)', '',
              (0, 100), read_only=True),
    ParamSpec('command_timeout', 0.1, 'realtime: hold the last command this long, then apply '
              'zero effort (watchdog)', 's', (0.001, 60.0)),
    ParamSpec('wait_log_period', 5.0, 'lockstep: log a waiting message after this long without '
              'a command, and again every period', 's', (0.1, 3600.0)),
    ParamSpec('resend_period', 0.5, 'lockstep: publish the pending sample again after this '
              'long without a command (a restarted controller missed it)', 's', (0.05, 3600.0)),
    ParamSpec('min_clock_subscribers', 0, 'subscribers /clock needs before the first sample (the '
              'sim-time nodes: a trajectory that misses the first ticks would start its '
              'schedule late)', '', (0, 100), read_only=True),
    ParamSpec('diagnostics_period', 0.5, 'realtime: period of the timing status on '
              '/diagnostics', 's', (0.05, 60.0), read_only=True),
    # Real sensors and actuators (cop_balance_sim.impairments), all off by default.
    ParamSpec('load_cell_noise_std', 0.0, 'white Gaussian noise on each corner force, per '
              'sample', 'N', (0.0, 100.0), read_only=True),
    ParamSpec('load_cell_bias', [0.0, 0.0, 0.0, 0.0], 'constant offset of each load cell '
              '(contract order)', 'N', (-100.0, 100.0), read_only=True),
    ParamSpec('load_cell_scale_error', [0.0, 0.0, 0.0, 0.0], 'gain error of each load cell '
              '(0.02: reads 2 % high)', '', (-0.5, 0.5), read_only=True),
    ParamSpec('load_cell_bandwidth_hz', 0.0, 'first-order low-pass of cell and amplifier (0: '
              'none)', 'Hz', (0.0, 1.0e5), read_only=True),
    ParamSpec('load_cell_resolution', 0.0, 'load-cell quantization step (0: none)', 'N',
              (0.0, 100.0), read_only=True),
    ParamSpec('encoder_resolution', 0.0, 'joint-angle quantization step (0: none)', 'rad',
              (0.0, 1.0), read_only=True),
    ParamSpec('velocity_source', 'sensor', 'sensor: the simulator\'s joint velocities; '
              'finite_difference: of the quantized angles over one step',
              choices=VELOCITY_SOURCES, read_only=True),
    ParamSpec('sensor_delay', 0.0, 'transport delay of all sensor streams (whole steps)', 's',
              (0.0, 1.0), read_only=True),
    ParamSpec('command_delay', 0.0, 'delay before a command takes effect (whole steps)', 's',
              (0.0, 1.0), read_only=True),
    ParamSpec('actuator_time_constant', 0.0, 'first-order lag from commanded to applied '
              'torque (0: instant)', 's', (0.0, 10.0), read_only=True),
    ParamSpec('noise_seed', 0, 'seed of the load-cell noise (a run with noise is '
              'reproducible)', '', (0, 2 ** 31 - 1), read_only=True),
) + REALTIME_PARAMS   # applied in realtime mode, where the sim stands in for a driver

IMPAIRMENTS = ('load_cell_noise_std', 'load_cell_bias', 'load_cell_scale_error',
               'load_cell_bandwidth_hz', 'load_cell_resolution', 'encoder_resolution',
               'velocity_source', 'sensor_delay', 'command_delay', 'actuator_time_constant',
               'noise_seed')


def impairments_of(values, n_cells: int) -> ImpairmentConfig:
    """The impairments the parameter values give; all-zero bias and scale lists of any length
    are none (one parameter file serves both models)."""
    v = {k: values[k] for k in IMPAIRMENTS}
    for k in ('load_cell_bias', 'load_cell_scale_error'):
        v[k] = tuple(float(x) for x in v[k])
        if not any(v[k]):
            v[k] = (0.0,) * n_cells
    return ImpairmentConfig(**v)
