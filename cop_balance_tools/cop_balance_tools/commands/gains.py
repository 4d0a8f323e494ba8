"""``cop-balance gains``: K_p, K_d, K_f for a plant model - pole placement on its linearized
closed loop, LQR where the model offers it (section 3.4), or the poles of given gains. The
poles printed are those of the printed (rounded) values: a triple pole splits visibly under
rounding (the shipped 81.89 / 14.59 / 787.5 of the triple pole at -8 give -8.41 +/- 0.84j and
-7.16), so what the YAML below gives is what is reported."""

import math

from cop_balance_controller.controller_params import PARAMS
from cop_balance_controller.plants import format_pole, Hardware, PLANTS
from cop_balance_msgs_py import NODE_CONTROLLER

#: Options that put real sensors, actuators and filters into the linear loop.
LOOP_OPTIONS = ('sensor_delay', 'command_delay', 'actuator_time_constant', 'cop_filter_hz',
                'velocity_filter_hz', 'observer_pole')


def controller_values(files=()) -> dict:
    """The controller's parameter values as ``cop-balance run`` gives them (resolve.resolve:
    the declared defaults, config/cop_balance.yaml, then the params files)."""
    from cop_balance_tools.runs.resolve import resolve
    return resolve(files, sim=False).values(NODE_CONTROLLER)


def cmd_gains(args) -> int:
    from cop_balance_msgs_py.description import load_file
    from cop_balance_sim.robots import default_robot
    values = controller_values(args.params_file)
    if args.robot:
        robot = load_file(args.robot)
        if args.plant and args.plant != robot.plant:
            raise ValueError(f'--plant {args.plant}, but {args.robot} is a {robot.plant} robot')
        values['plant'] = robot.plant
    else:
        if args.plant:
            values['plant'] = args.plant
        robot = default_robot(values['plant'])
    plant = PLANTS[values['plant']]
    if args.gains is not None:
        gains = args.gains
        how = 'given gains (no design)'
    elif args.q is not None or args.r is not None:
        if not hasattr(plant, 'design_lqr'):
            raise ValueError(f'--q/--r (LQR) is not offered for the {plant.name} model; use '
                             '--pole or --bandwidth')
        if args.q is None or args.r is None or len(args.q) != 3 or args.r <= 0:
            raise ValueError('LQR needs --q Q_coordinate Q_rate Q_integral and --r R > 0')
        gains = plant.design_lqr(robot, args.q, args.r)
        how = f'LQR, Q = diag({args.q}), R = {args.r}'
    else:
        pole = 2 * math.pi * args.bandwidth if args.bandwidth else \
            args.pole if args.pole is not None else plant.default_pole(robot)
        if pole <= 0:
            raise ValueError('the pole / bandwidth must be > 0')
        gains = plant.design(robot, pole)
        how = f'pole placement, triple pole at s = -{pole:.4g} 1/s'
    kp, kd, kf = (float(f'{k:.6g}') for k in gains)
    values.update(kp=kp, kd=kd, kf=kf)
    for key in LOOP_OPTIONS:
        if getattr(args, key) is not None:
            values[key] = getattr(args, key)
    loop = (plant.law_params(values, robot), Hardware.of(values))
    report = plant.stability(*loop, robot, 0.0)
    print(f'# robot {robot.summary()}')
    print(f'# {plant.name}: {plant.describe(robot)}')
    print(f'# design: {how}')
    print(f'# closed-loop poles of the values below: '
          f'{", ".join(format_pole(z) for z in report.poles)}')
    print(f'# {report.note}')
    if report.max_real >= 0:
        print('# WARNING: unstable closed loop')
    if hasattr(plant, 'limits'):
        lim = plant.limits(*loop, robot)
        print(f'# the linear loop turns unstable at a sensor delay of '
              f'{lim["sensor_delay"] * 1e3:.1f} ms, at an actuator time constant of '
              f'{lim["actuator_time_constant"] * 1e3:.1f} ms (each alone, with the rest as '
              'given)')
    print(f'{NODE_CONTROLLER}:\n  ros__parameters:')
    if plant.name != PARAMS[0].default:
        print(f'    plant: {plant.name}')
    print(f'    kp: {kp:.6g}\n    kd: {kd:.6g}\n    kf: {kf:.6g}')
    return 0


def add_parser(sub) -> None:
    gains = sub.add_parser('gains', help='design K_p, K_d, K_f on the linearized model')
    gains.add_argument('--plant', choices=tuple(PLANTS), default=None,
                       help='plant model (default: the params files\' or double_support)')
    gains.add_argument('--params-file', action='append', default=[],
                       help='controller parameters (model, gains) layered over the defaults')
    gains.add_argument('--robot', default=None, metavar='URDF',
                       help='the robot (default: the shipped robot of the model)')
    gains.add_argument('--pole', type=float, default=None,
                       help='triple closed-loop pole at s = -POLE [1/s] (default: the rule '
                            '-DESIGN_POLE / sqrt(L / g), 8.0 for the shipped biped, the design '
                            'its gains are rounded from; 4.0 for the shipped upright robot)')
    gains.add_argument('--gains', type=float, nargs=3, default=None, metavar=('KP', 'KD', 'KF'),
                       help='no design: the poles of these gains')
    gains.add_argument('--bandwidth', type=float, default=None,
                       help='triple pole at s = -2 pi HZ [Hz]')
    gains.add_argument('--q', type=float, nargs=3, default=None,
                       help='LQR state weights on the coordinate, its rate and the integral')
    gains.add_argument('--r', type=float, default=None, help='LQR input weight')
    for key, unit in (('sensor_delay', 's'), ('command_delay', 's'),
                      ('actuator_time_constant', 's'), ('cop_filter_hz', 'Hz'),
                      ('velocity_filter_hz', 'Hz'), ('observer_pole', '1/s')):
        gains.add_argument('--' + key.replace('_', '-'), dest=key, type=float, default=None,
                           help=f'[{unit}] in the loop of the stability check and margins '
                                '(default: the params files\')')
    gains.set_defaults(func=cmd_gains)
