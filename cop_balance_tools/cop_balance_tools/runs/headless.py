"""The closed loop in one process, without DDS: the simulated robot (simulated_robot) and the
balance loop (balance_loop) the nodes step, in lockstep for batch work (``cop-balance study``,
``compare``).

It reads the same parameter files as ``cop-balance run`` (config/cop_balance.yaml, then the
given files; node sections ``cop_balance_sim``, ``cop_balance_controller``,
``cop_balance_trajectory``) and gives the series ``analysis.load_series`` reads from a bag,
so the metrics are the report's. What the nodes add is transport, and the one sample of it
that shows: a new desired CoP, published on the /clock tick of its time, reaches the
controller after that tick's sample, so it acts from the next one (as in a recorded run).
"""

import time
from typing import Callable, Dict, Optional, Sequence

import numpy as np

from cop_balance_msgs_py import NODE_CONTROLLER, NODE_SIM, NODE_TRAJECTORY


def parameter_values(params_files: Sequence = (), overrides: Dict[str, dict] = None,
                     robot_file=None) -> dict:
    """{node: values} of sim, controller and trajectory for these files over the defaults
    (resolve.resolve, as ``cop-balance run`` resolves them; ``robot_file`` as ``run
    --robot``), then ``overrides`` ({node: {name: value}})."""
    from cop_balance_tools.runs.resolve import resolve
    setup = resolve(params_files, robot_file)
    out = {node: setup.values(node) for node in (NODE_SIM, NODE_CONTROLLER, NODE_TRAJECTORY)}
    for node, values in (overrides or {}).items():
        out[node].update(values)
    return out


def run(values: dict, duration: float, stop: Optional[Callable] = None,
        simulated=None) -> dict:
    """``duration`` s of the loop with these {node: values}: the series of analysis.load_series
    (stamps from t = 0), 'q' (the joint angles of each sample [rad]), 'command' (the efforts
    commanded [N m]) and 'wall_s', the loop's wall time. ``stop(observation)``, when given, ends
    the run after the first sample for which it is true (e.g. a robot tipping over, where a
    study's model ends). ``simulated``: the robot to run (a SimulatedRobot's step / truth /
    measured / close), by default the one the sim values build."""
    from cop_balance_controller.balance_loop import BalanceLoop
    from cop_balance_controller.plants import PLANTS
    from cop_balance_controller.trajectory import Schedule
    from cop_balance_msgs_py.contract import cell_cop
    from cop_balance_sim.sim_params import robot_of
    from cop_balance_sim.simulated_robot import SimulatedRobot
    sim, ctrl, traj = values[NODE_SIM], values[NODE_CONTROLLER], values[NODE_TRAJECTORY]
    if sim['plant'] != ctrl['plant']:
        raise ValueError(f'the sim plant {sim["plant"]!r} and the controller plant '
                         f'{ctrl["plant"]!r} differ')
    dt = 1.0 / sim['rate_hz']
    robot = robot_of(sim)
    plant = PLANTS[ctrl['plant']]
    if simulated is None:
        simulated = SimulatedRobot.from_parameters(sim, dt, robot, len(plant.streams.corners))
    try:
        simulated.backend.set_external_force(sim['external_force_x'], sim['external_force_y'])
        simulated.backend.set_ground_slope(sim['ground_slope'])
        law = plant.make_law(plant.law_params(ctrl, robot), robot)
        loop = BalanceLoop(law, 1.0 / ctrl['nominal_rate_hz'], len(robot.joint_names))
        schedule = Schedule(traj['schedule_times'], traj['schedule_positions'],
                            traj['ramp_time'])
        n = int(round(duration / dt)) + 1
        # Per sample: (t, F, effort, P_cop, coordinate, generalized force, the P_d it used
        # (clamped, as the node's state reports it), the CoP of the true forces as
        # /sim/true_cop, q, the command), arrays at the end.
        rows = []
        cells = robot.cell_world_x
        truth, obs = simulated.truth, simulated.measured
        t0 = time.perf_counter()
        for k in range(n):
            step = loop.step(int(round(obs.t * 1e9)), obs.q, obs.q_dot, obs.effort, obs.F)
            r = step.result
            rows.append((obs.t, obs.F, obs.effort, r.P_cop, r.coordinate, r.generalized_force,
                         r.P_d, cell_cop(truth.F, cells), obs.q, step.tau))
            if k == n - 1 or (stop is not None and k > 0 and stop(obs)):
                break
            # The desired CoP of this tick acts from the next sample (module docstring).
            loop.set_desired(schedule(obs.t))
            truth, obs = simulated.step(step.tau)
        wall = time.perf_counter() - t0
    finally:
        simulated.close()
    t, F, effort, P_cop, coord, gforce, P_used, P_true, q, command = (
        np.array(c, dtype=float) for c in zip(*rows))
    ok = np.isfinite(P_cop)
    return {'robot': robot, 'plant': plant, 't0_ns': np.array(0),
            't_cop': t[ok], 'P_cop': P_cop[ok],
            't_des': t, 'P_des': np.array([schedule(x) for x in t]),
            't_state': t, 'coordinate': coord, 'generalized_force': gforce, 'P_used': P_used,
            't_force': t, 'F': F, 'n_joint_states': np.array(len(t)), 't_joints': t, 'q': q,
            'effort': effort, 'command': command, 't_true': t, 'P_true': P_true,
            'diagnostics': {}, 'wall_s': wall}


def run_metrics(params_files: Sequence = (), duration: float = 10.0,
                overrides: Dict[str, dict] = None) -> dict:
    """The report's metrics of a headless run, and its real-time factor."""
    from cop_balance_tools.reports.analysis import compute_metrics
    values = parameter_values(params_files, overrides)
    s = run(values, duration)
    sim = values[NODE_SIM]
    m = compute_metrics(s, cell_errors=(sim['load_cell_bias'], sim['load_cell_scale_error']))
    m['real_time_factor'] = duration / s['wall_s'] if s['wall_s'] > 0 else None
    return m
