"""``cop-balance study``: a parameter study of headless runs, locally or on a Dask cluster."""

from pathlib import Path


def cmd_study(args) -> int:
    from cop_balance_tools.runs.study import run_study
    if args.workers is not None and args.workers < 1:
        raise ValueError('--workers must be >= 1')
    rows = run_study(args.spec, Path(args.output), workers=args.workers,
                     scheduler=args.scheduler)
    errors = [r for r in rows if r['error']]
    for r in errors[:5]:
        print(f'run {r["index"]}: {r["error"]}')
    print(f'{len(rows)} runs, {len(errors)} with an error\nresults: '
          f'{Path(args.output) / "results.csv"}\nfigure: {Path(args.output) / "summary.png"}')
    return 0


def add_parser(sub) -> None:
    s = sub.add_parser('study', help='many headless runs over a grid or a random sample of '
                       'parameters (docs/engines.md, "Studies")')
    s.add_argument('spec', help='study YAML: duration, base, grid | random')
    s.add_argument('-o', '--output', required=True, help='output directory')
    s.add_argument('--workers', type=int, default=None,
                   help='local worker processes (default: the cores)')
    s.add_argument('--scheduler', default=None, metavar='ADDRESS',
                   help='run on this Dask distributed scheduler (tcp://host:8786) instead')
    s.set_defaults(func=cmd_study)
