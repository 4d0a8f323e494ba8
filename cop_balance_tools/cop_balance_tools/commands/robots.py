"""``cop-balance robot``: write a URDF from a dimension file; check what a description gives."""

from pathlib import Path


def cmd_urdf(args) -> int:
    from cop_balance_msgs_py.description import load
    from cop_balance_tools.robot_tools.urdf_writer import urdf_from_file
    text = urdf_from_file(args.dims)
    robot = load(text)          # what is written must be a usable description
    Path(args.output).write_text(text)
    print(f'wrote {args.output}: {robot.summary()}')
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
    c = actions.add_parser('check', help='what the system derives from a URDF, or the error')
    c.add_argument('urdf')
    c.set_defaults(func=cmd_check)
