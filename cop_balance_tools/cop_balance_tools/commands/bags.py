"""Bag commands: ``info``, ``plot``, ``play``, ``replay-check``, ``bag recover``."""

from pathlib import Path
import sys


def cmd_info(args) -> int:
    from cop_balance_tools.bags.bag import bag_info
    info = bag_info(args.bag)
    print(f"bag {info['path']}: {info['storage']} (rosbag2 v{info['version']}), "
          f"{info['messages']} messages, {info['duration_s']:.3f} s from "
          f"t = {info['start_s']:.3f} s")
    width = max(len(t['topic']) for t in info['topics']) if info['topics'] else 10
    for t in info['topics']:
        print(f"  {t['topic']:<{width}}  {t['type']:<36} {t['count']:>8}  "
              f"{t['rate_hz']:9.2f} Hz")
    return 0


def cmd_plot(args) -> int:
    from cop_balance_tools.reports.analysis import load_series, plot
    from cop_balance_tools.bags.bag import check_bag_path
    bag = check_bag_path(args.bag)
    out = Path(args.output or bag.parent / (bag.name + '.png'))
    plot(load_series(bag, args.robot), out, title=args.title or str(bag))
    print(f'figure: {out}')
    return 0


def cmd_play(args) -> int:
    from cop_balance_tools.bags.replay import play
    stats = play(args.bag, rate=args.rate, topics=args.topics, loop=args.loop, start=args.start,
                 clock=args.clock, wait_subscribers=args.wait_subscribers,
                 namespace=args.namespace, ack_timeout=args.ack_timeout)
    print(f"published {stats['messages']} messages; timing error p50 "
          f"{stats['lateness_p50_s'] * 1e3:.3f} ms, p99 {stats['lateness_p99_s'] * 1e3:.3f} ms")
    if stats['unacknowledged']:
        print(f"error: readers of {', '.join(stats['unacknowledged'])} had not acknowledged "
              f'every message {args.ack_timeout:g} s after the last one was published; they may '
              'lack the last messages (--ack-timeout S waits longer)', file=sys.stderr)
        return 1
    return 0


def cmd_replay_check(args) -> int:
    from cop_balance_tools.bags.replay import replay_check
    r = replay_check(args.bag, args.params_file, tolerance=args.tolerance,
                     robot_file=args.robot, progress=not args.quiet)
    print(f"replayed {r['samples']} samples into a fresh controller ({r['compared']} with a "
          f"recorded command): largest command "
          f"difference {r['max_abs_difference']:.3g} N m (sample {r['worst_sample']}, "
          f"t = {r['worst_stamp_s']:.3f} s); tolerance {r['tolerance']:g}: "
          f"{'OK' if r['ok'] else 'MISMATCH'}")
    if r['without_state']:
        print(f"  {r['without_state']} complete sensor samples in between have no controller "
              f"state in the bag (the first at t = {r['first_without_state_s']:.3f} s): the "
              'recorded controller skipped them (it fell behind) or the bag lacks their state '
              '(then the fresh controller cannot reproduce the commands after them)')
    if r['before_first_state']:
        print(f"  the bag's first controller state is at t = {r['first_state_s']:.3f} s, after "
              f"{r['before_first_state']} complete sensor samples (a controller started late, a "
              'driver streaming before it, or a recording that lacks its first states)')
    if r['states_without_samples_first']:
        print(f"  the bag lacks the sensor samples of the recorded controller's first "
              f"{r['states_without_samples_first']} states (from t = "
              f"{r['first_recorded_state_s']:.3f} s; a recording that started after the "
              f"streams): the fresh controller starts at t = {r['first_state_s']:.3f} s from "
              'the measured effort where the recorded one had run before, so its commands can '
              'differ by what that start changes')
    return 0 if r['ok'] else 1


def cmd_bag_recover(args) -> int:
    from cop_balance_tools.bags.bag import recover_bag
    r = recover_bag(args.bag)
    print(f"recovered {args.bag}: {r['messages']} messages on {len(r['counts'])} topics, up to "
          f"t = {r['end_ns'] * 1e-9:.3f} s; the original is kept as *.mcap.unrecovered")
    if r['truncated']:
        print(f"  the original ended in a cut-off record ({r['truncated']}); data after the "
              'last complete chunk is lost')
    for topic, msgtype in r['skipped'].items():
        print(f'  not recovered: {topic} ({msgtype or "no schema"}: unknown message type)')
    return 0


def add_parser(sub) -> None:
    info = sub.add_parser('info', help='topics, types, counts, duration and rates of a bag')
    info.add_argument('bag')
    info.set_defaults(func=cmd_info)
    plot = sub.add_parser('plot', help="the paper's figure (desired vs measured CoP, phi)")
    plot.add_argument('bag')
    plot.add_argument('-o', '--output', default=None, help='PNG file (default BAG.png)')
    plot.add_argument('--title', default='')
    plot.add_argument('--robot', default=None, metavar='URDF',
                      help='the robot (default: the bag\'s /robot_description)')
    plot.set_defaults(func=cmd_plot)
    play = sub.add_parser('play', help='publish a bag with its recorded timing and QoS')
    play.add_argument('bag')
    play.add_argument('--rate', type=float, default=1.0, help='time scale (2: twice as fast)')
    play.add_argument('--topics', nargs='+', default=None, help='only these topics')
    play.add_argument('--loop', action='store_true', help='start over at the end')
    play.add_argument('--start', type=float, default=0.0, help='skip the first S seconds')
    play.add_argument('--clock', action='store_true', help='publish /clock from the bag time')
    play.add_argument('--wait-subscribers', type=int, default=0,
                      help='wait until every topic has N subscribers before starting')
    play.add_argument('--namespace', default=None,
                      help='publish the robot\'s topics in this namespace (default: the one '
                           'they were recorded in)')
    play.add_argument('--ack-timeout', type=float, default=60.0,
                      help='at the end, how long to wait for the reliable readers to '
                           'acknowledge everything [s] (then: an error naming the topics)')
    play.set_defaults(func=cmd_play)
    rc = sub.add_parser('replay-check',
                        help='feed a bag into a fresh controller; compare the commands')
    rc.add_argument('bag')
    rc.add_argument('--params-file', action='append', default=[],
                    help='parameters of the recorded run, layered over the defaults')
    rc.add_argument('--tolerance', type=float, default=1e-9, help='[N m]')
    rc.add_argument('--quiet', action='store_true', help='no progress bar')
    rc.add_argument('--robot', default=None, metavar='URDF',
                    help='the robot (default: the bag\'s /robot_description)')
    rc.set_defaults(func=cmd_replay_check)
    bag = sub.add_parser('bag', help='bag maintenance')
    bag_sub = bag.add_subparsers(dest='bag_command', required=True)
    rec = bag_sub.add_parser('recover', help='rebuild metadata.yaml and the MCAP summary of a '
                             'bag whose recorder was killed')
    rec.add_argument('bag')
    rec.set_defaults(func=cmd_bag_recover)
