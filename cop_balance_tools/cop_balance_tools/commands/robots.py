"""``cop-balance robot``: write a URDF from a dimension file; its ``<ros2_control>`` block for
the hardware a controller manager loads; check what a description gives."""

from pathlib import Path


def cmd_urdf(args) -> int:
    from cop_balance_msgs_py.description import load
    from cop_balance_tools.robot_tools.urdf_writer import urdf_from_file
    text = urdf_from_file(args.dims)
    robot = load(text)          # what is written must be a usable description
    Path(args.output).write_text(text)
    print(f'wrote {args.output}: {robot.summary()}')
    return 0


def cmd_ros2_control(args) -> int:
    from cop_balance_msgs_py.description import load, load_file
    from cop_balance_tools.robot_tools.ros2_control import with_ros2_control
    text = with_ros2_control(load_file(args.urdf).text, args.hardware)
    robot = load(text)          # the block written describes the same robot
    Path(args.output).write_text(text)
    print(f'wrote {args.output}: {robot.name} with the <ros2_control> of {args.hardware} '
          'hardware')
    return 0


def cmd_check(args) -> int:
    from cop_balance_msgs_py.description import load_file
    robot = load_file(args.urdf)
    print(f'{robot.plant} robot {robot.summary()}')
    print(f'joints {", ".join(robot.joint_names)}; effort limits {robot.effort_limits} N m; '
          f'load cells at {robot.cell_x} m in the foot frames; weight {robot.weight:.3f} N')
    return 0


def add_parser(sub) -> None:
    robot = sub.add_parser('robot', help='robot descriptions: write a URDF, check one')
    actions = robot.add_subparsers(dest='action', required=True)
    u = actions.add_parser('urdf', help='a URDF from a YAML of dimensions (docs/robots.md, "Your '
                           'own robot")')
    u.add_argument('dims')
    u.add_argument('-o', '--output', required=True)
    u.set_defaults(func=cmd_urdf)
    from cop_balance_tools.robot_tools.ros2_control import HARDWARE
    r = actions.add_parser('ros2-control', help='the URDF with its <ros2_control> block written '
                           'for a controller manager\'s hardware (docs/hardware.md)')
    r.add_argument('urdf')
    r.add_argument('--hardware', choices=tuple(HARDWARE), default='mock',
                   help='mock: mock_components/GenericSystem (default); topics: the sim behind '
                        'the controller manager (topic-based hardware components)')
    r.add_argument('-o', '--output', required=True)
    r.set_defaults(func=cmd_ros2_control)
    c = actions.add_parser('check', help='what the system derives from a URDF, or the error')
    c.add_argument('urdf')
    c.set_defaults(func=cmd_check)
