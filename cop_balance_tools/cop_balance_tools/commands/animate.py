"""``cop-balance animate``: the frontal view of a recorded run as a GIF (or MP4)."""


def cmd_animate(args) -> int:
    from pathlib import Path
    from cop_balance_tools.reports.animate import animate
    bag = Path(args.bag)
    if not (bag / 'metadata.yaml').exists():
        raise FileNotFoundError(f'{bag} is not a rosbag2 directory (no metadata.yaml)')
    info = animate(bag, args.output, fps=args.fps, speed=args.speed, robot_file=args.robot)
    print(f'wrote {args.output}: {info["frames"]} frames of {info["duration_s"]:.3f} s at '
          f'{args.fps:g} fps, speed {args.speed:g} ({info["render_s"]:.1f} s to render)')
    return 0


def add_parser(sub) -> None:
    a = sub.add_parser('animate', help='the robot moving: frontal view, CoP, corner forces, '
                       'sway and the CoP trace of a bag')
    a.add_argument('bag')
    a.add_argument('-o', '--output', required=True, help='FILE.gif (or .mp4 with ffmpeg)')
    a.add_argument('--fps', type=float, default=30.0, help='frames per second of playback')
    a.add_argument('--speed', type=float, default=1.0,
                   help='bag seconds per second of playback (one frame per speed/fps s)')
    a.add_argument('--robot', default=None, metavar='URDF',
                   help='the robot (default: the bag\'s /robot_description)')
    a.set_defaults(func=cmd_animate)
