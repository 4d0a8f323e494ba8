"""``cop-balance compare``: the paper's law against the laws it argues against (section 1), every
law on every scenario through the ROS nodes, one table and one figure.

A scenario is a set of sim parameters (the controller keeps the robot description: it knows
neither the force nor the slope nor the heavier body nor the bias). Each run is a complete
``cop-balance run`` of the paper scenario, recorded: DIR/LAW/SCENARIO/ holds its bag, figure
and metrics.
"""

import json
import math
from pathlib import Path

import yaml

from cop_balance_msgs_py.contract import G

#: Scenario name -> sim parameters for a robot (its description: body mass M).
SCENARIOS = {
    'nominal': lambda robot: {},
    'fx_+0.1Mg': lambda robot: {'external_force_x': round(0.1 * robot.M * G, 6)},
    'fx_-0.1Mg': lambda robot: {'external_force_x': round(-0.1 * robot.M * G, 6)},
    'fx_+0.2Mg': lambda robot: {'external_force_x': round(0.2 * robot.M * G, 6)},
    'slope_+0.05': lambda robot: {'ground_slope': 0.05},
    'body_mass_+20%': lambda robot: {'body_mass_scale': 1.2},
    # 2 N on the right outer cell: 8 % of a foot's load at rest.
    'cell_bias': lambda robot: {'load_cell_bias': [2.0, 0.0, 0.0, 0.0]},
}
#: settle_s, steady_mm: of the load cells' CoP; the _true columns of the sim's true CoP
#: (analysis.compute_metrics).
COLUMNS = ('law', 'scenario', 'settle_s', 'steady_mm', 'settle_true_s', 'steady_true_mm',
           'max_excursion_mm', 'fell', 'min_edge_force_N', 'effort_rms_Nm')


def laws():
    from cop_balance_controller.plants import PLANTS
    return tuple(PLANTS['double_support'].LAWS)


def run_one(out: Path, law: str, scenario: str, robot, duration: float, params_files) -> dict:
    """One law on one scenario through the nodes: its row and CoP series."""
    from cop_balance_tools.reports.analysis import cell_series, load_series, write_report
    from cop_balance_tools.commands.run import run_scenario
    from cop_balance_tools.runs.resolve import resolve
    d = out / law / scenario
    if d.exists():
        raise FileExistsError(f'{d} exists already; choose another -o or remove it')
    d.mkdir(parents=True)
    sim = SCENARIOS[scenario](robot)
    pf = d / 'scenario.yaml'
    pf.write_text(yaml.safe_dump({'cop_balance_sim': {'ros__parameters': sim},
                                  'cop_balance_controller': {'ros__parameters': {'law': law}}}))
    row = {'law': law, 'scenario': scenario}
    try:
        # No markers node: a comparison grades, it does not draw (the node costs a run about
        # 8 % of its time on 2 cores; docs/laws.md).
        bag, stats = run_scenario(d, d / 'bag', duration, resolve([*params_files, pf]),
                                  quiet=True, markers=False)
        s = load_series(bag)
        m = write_report(bag, d, title=f'{law}, {scenario}', series=s)
    except (RuntimeError, TimeoutError) as exc:   # a run that did not finish (a node left)
        row.update({k: None for k in COLUMNS[2:]}, fell=True, error=str(exc)[-300:])
        return row, None
    true = m.get('true', {})
    row.update(settle_s=m['max_settling_time_s'], steady_mm=m['max_tail_mean_abs_error_mm'],
               settle_true_s=true.get('max_settling_time_s'),
               steady_true_mm=true.get('max_tail_mean_abs_error_mm'),
               max_excursion_mm=m['max_excursion_mm'], fell=m['fell'],
               min_edge_force_N=m['min_edge_force_N'], effort_rms_Nm=m['effort_rms_Nm'],
               # Messages the middleware dropped before the recorder took them (a starved
               # machine): the row's figures come from an incomplete recording then.
               recorder_lost=stats.get('recorder_lost', 0))
    return row, (*cell_series(s), s['t_des'], s['P_des'])


def table(rows) -> str:
    """The rows as a markdown table."""
    def fmt(v):
        if v is None:
            return '-'
        if isinstance(v, bool):
            return 'yes' if v else 'no'
        if isinstance(v, float):
            return f'{v:.3g}' if abs(v) < 1e4 and v != 0.0 else f'{v:.0f}'
        return str(v)
    lines = ['| ' + ' | '.join(COLUMNS) + ' |', '|' + '---|' * len(COLUMNS)]
    lines += ['| ' + ' | '.join(fmt(r.get(c)) for c in COLUMNS) + ' |' for r in rows]
    return '\n'.join(lines)


def figure(traces, laws_run, scenarios, path: Path) -> None:
    """CoP tracking of every law, one panel per scenario."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    n = len(scenarios)
    cols = 2 if n > 1 else 1
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6.5 * cols, 2.6 * rows), squeeze=False,
                             sharex=True)
    for ax, sc in zip(axes.flat, scenarios):
        drawn = False
        for law in laws_run:
            tr = traces.get((law, sc))
            if tr is None:
                continue
            t, P, t_d, P_d = tr
            if not drawn:
                ax.step(t_d, P_d * 100, where='post', color='k', ls='--', lw=1, label='P_d')
                drawn = True
            ax.plot(t, P * 100, lw=1, label=law)
        ax.set_title(sc, fontsize=10)
        ax.set_ylabel('CoP x [cm]')
        ax.grid(alpha=0.3)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel('t [s]')
    axes.flat[0].legend(fontsize=8, loc='lower right')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cmd_compare(args) -> int:
    from cop_balance_tools.runs.resolve import resolve
    # The robot the sim loads (a params file may name another; its gains are then its own).
    robot = resolve(args.params_file).robot
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    names = args.laws or laws()
    scenarios = args.scenarios or list(SCENARIOS)
    rows, traces = [], {}
    from cop_balance_tools.runs.progress import Progress
    total, k = len(names) * len(scenarios), 0
    bar = Progress(total, 'runs')
    for sc in scenarios:
        for law in names:
            k += 1
            row, tr = run_one(out, law, sc, robot, args.duration, args.params_file)
            rows.append(row)
            traces[(law, sc)] = tr
            bar.print(f'[{k}/{total}] {law:16s} {sc:15s} settle {row["settle_s"]} s, steady '
                      f'{row["steady_mm"]} mm, fell {row["fell"]}'
                      + (f'; INCOMPLETE recording: {row["recorder_lost"]} messages lost'
                         if row.get('recorder_lost') else ''))
            bar.update(row)
    (out / 'comparison.json').write_text(json.dumps(rows, indent=2))
    figure(traces, names, scenarios, out / 'comparison.png')
    print(table(rows))
    print(f'table: {out / "comparison.json"}\nfigure: {out / "comparison.png"}')
    return 0


def add_parser(sub) -> None:
    c = sub.add_parser('compare', help='the paper\'s law against joint-trajectory control and a '
                       'ZMP stabilizer, on the same robot and disturbances, through the nodes')
    c.add_argument('-o', '--output', required=True, help='output directory')
    c.add_argument('--laws', nargs='+', default=None, choices=laws(),
                   help='laws to run (default: all)')
    c.add_argument('--scenarios', nargs='+', default=None, choices=list(SCENARIOS),
                   help='scenarios to run (default: all)')
    c.add_argument('--duration', type=float, default=10.0, help='sim time of each run [s]')
    c.add_argument('--params-file', action='append', default=[],
                   help='ROS parameter YAML for every run (gains; repeatable)')
    c.set_defaults(func=cmd_compare)
