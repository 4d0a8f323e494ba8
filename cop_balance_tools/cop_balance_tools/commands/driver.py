"""``cop-balance check-driver``: a live driver against the topic contract."""


def cmd_check_driver(args) -> int:
    from cop_balance_msgs_py.description import load_file
    from cop_balance_sim.robots import default_robot
    from cop_balance_tools.robot_tools.driver_check import check_driver, print_table
    robot = load_file(args.robot) if args.robot else default_robot()
    mass = args.mass if args.mass is not None else robot.total_mass
    checks = check_driver(duration=args.duration, rate_hz=args.rate, mass_kg=mass,
                          namespace=args.namespace,
                          stamp_tolerance=args.stamp_tolerance,
                          effort_tolerance=args.effort_tolerance,
                          zero_effort=args.zero_effort, wrong_length=args.probe_wrong_length,
                          probe_effort=args.probe_effort)
    print_table(checks)
    return 0 if all(c[1] for c in checks) else 1


def add_parser(sub) -> None:
    cd = sub.add_parser('check-driver', help='check a live driver against the topic contract')
    cd.add_argument('--duration', type=float, default=3.0, help='listening time [s]')
    cd.add_argument('--rate', type=float, default=1000.0, help='expected sample rate [Hz]')
    cd.add_argument('--robot', default=None, metavar='URDF',
                    help='the robot\'s description (its mass; default: the shipped biped)')
    cd.add_argument('--mass', type=float, default=None,
                    help='robot mass [kg] (default: the description\'s)')
    cd.add_argument('--namespace', default='/',
                    help='the driver\'s namespace (its topics are NAMESPACE/joint_states, ...)')
    from cop_balance_controller.controller_params import STAMP_TOLERANCE
    cd.add_argument('--stamp-tolerance', type=float, default=STAMP_TOLERANCE,
                    help='a load-cell message belongs to the sample whose joint-state stamp '
                         'is nearest if within this fraction of a period (the controller\'s '
                         'stamp_tolerance)')
    cd.add_argument('--effort-tolerance', type=float, default=0.05,
                    help='reported effort within this [N m] (+5 %%) of the commanded one')
    cd.add_argument('--zero-effort', action='store_true',
                    help='probe with zero effort instead of the measured one (the robot must '
                         'be supported: it falls otherwise)')
    cd.add_argument('--probe-effort', type=float, default=None, metavar='NM',
                    help='probe with this effort on every joint [N m] (a mock system, which '
                         'mirrors the command into its effort state, or a robot on a stand)')
    cd.add_argument('--probe-wrong-length', action='store_true',
                    help='also send a command of the wrong length (ros2_control then '
                         'deactivates the effort controller; the check prints how to '
                         're-activate it)')
    cd.set_defaults(func=cmd_check_driver)
