"""The closed loop in one process, without DDS: the backend, the impairments and the law the
nodes use, stepped in lockstep for batch work (``cop-balance study``).

It reads the same parameter files as ``cop-balance run`` (config/cop_balance.yaml, then the
given files; node sections ``cop_balance_sim``, ``cop_balance_controller``,
``cop_balance_trajectory``) and gives the series ``analysis.load_series`` reads from a bag,
so the metrics are the report's. What the nodes add is transport, and the one sample of it
that shows: a new desired CoP, published on the /clock tick of its time, reaches the
controller after that tick's sample, so it acts from the next one (as in a recorded run).
"""

from pathlib import Path
import time
from typing import Dict, Sequence

import numpy as np
import yaml

from cop_balance_msgs_py import NODE_CONTROLLER, NODE_SIM, NODE_TRAJECTORY


def node_values(specs, node: str, files: Sequence) -> dict:
    """A node's parameter values: the declared defaults, then each file's section for it
    (``/**`` too), later files winning."""
    values = {s.name: s.default for s in specs}
    for f in files:
        doc = yaml.safe_load(Path(f).read_text()) or {}
        for key in ('/**', node, '/' + node):
            values.update((doc.get(key) or {}).get('ros__parameters') or {})
    return values


def parameter_values(params_files: Sequence = (), overrides: Dict[str, dict] = None) -> dict:
    """{node: values} of sim, controller and trajectory for these files over the defaults,
    then ``overrides`` ({node: {name: value}})."""
    from cop_balance_controller.controller_params import PARAMS as CTRL
    from cop_balance_controller.trajectory_node import PARAMS as TRAJ
    from cop_balance_sim.sim_node import PARAMS as SIM
    from cop_balance_tools.launcher import config_dir
    files = [config_dir() / 'cop_balance.yaml', *params_files]
    out = {NODE_SIM: node_values(SIM, NODE_SIM, files),
           NODE_CONTROLLER: node_values(CTRL, NODE_CONTROLLER, files),
           NODE_TRAJECTORY: node_values(TRAJ, NODE_TRAJECTORY, files)}
    for node, values in (overrides or {}).items():
        out[node].update(values)
    return out


def run(values: dict, duration: float) -> dict:
    """``duration`` s of the loop with these {node: values}: the series of analysis.load_series
    (stamps from t = 0) and 'wall_s', the loop's wall time."""
    from cop_balance_controller.plants import PLANTS
    from cop_balance_controller.trajectory import Schedule
    from cop_balance_sim.impairments import Actuators, Sensors
    from cop_balance_sim.sim_node import backend_class, impairments_of, robot_of
    sim, ctrl, traj = values[NODE_SIM], values[NODE_CONTROLLER], values[NODE_TRAJECTORY]
    if sim['model'] != ctrl['model']:
        raise ValueError(f'the sim model {sim["model"]!r} and the controller model '
                         f'{ctrl["model"]!r} differ')
    dt = 1.0 / sim['rate_hz']
    robot = robot_of(sim)
    plant = PLANTS[ctrl['model']]
    n_cells = len(plant.streams.corners)
    backend = backend_class(sim).from_parameters(sim, dt, False, robot)
    try:
        backend.set_external_force(sim['external_force_x'], sim['external_force_y'])
        backend.set_ground_slope(sim['ground_slope'])
        impair = impairments_of(sim, n_cells)
        ideal = impair.ideal
        sensors, actuators = Sensors(impair, dt, n_cells), Actuators(impair, dt, len(
            robot.joint_names))
        law = plant.make_law(plant.law_params(ctrl, robot), robot)
        schedule = Schedule(traj['schedule_times'], traj['schedule_positions'],
                            traj['ramp_time'])
        n = int(round(duration / dt)) + 1
        t = np.empty(n)
        P_cop = np.full(n, np.nan)
        coord = np.empty(n)
        gforce = np.empty(n)
        F = np.empty((n, n_cells))
        effort = np.empty((n, len(robot.joint_names)))
        obs = backend.observe()
        if not ideal:
            obs = sensors.measure(obs)
        law.restart_from(obs.q, obs.q_dot, obs.effort)
        P_d = schedule(0.0)
        t0 = time.perf_counter()
        for k in range(n):
            r = law.step(dt, obs.q, obs.q_dot, obs.F, P_d)
            t[k], F[k], effort[k] = obs.t, obs.F, obs.effort
            P_cop[k], coord[k], gforce[k] = r.P_cop, r.coordinate, r.generalized_force
            if k == n - 1:
                break
            # The desired CoP of this tick acts from the next sample (module docstring).
            P_d = schedule(obs.t)
            obs = backend.step(actuators.torque(r.tau) if not ideal else r.tau)
            if not ideal:
                obs = sensors.measure(obs)
        wall = time.perf_counter() - t0
    finally:
        backend.close()
    ok = np.isfinite(P_cop)
    return {'robot': robot, 'plant': plant, 'model': plant.name, 't0_ns': np.array(0),
            't_cop': t[ok], 'P_cop': P_cop[ok],
            't_des': t, 'P_des': np.array([schedule(x) for x in t]),
            't_state': t, 'coordinate': coord, 'generalized_force': gforce,
            't_force': t, 'F': F, 'n_joint_states': np.array(n), 't_joints': t,
            'effort': effort, 'diagnostics': {}, 'wall_s': wall}


def run_metrics(params_files: Sequence = (), duration: float = 10.0,
                overrides: Dict[str, dict] = None) -> dict:
    """The report's metrics of a headless run, and its real-time factor."""
    from cop_balance_tools.analysis import compute_metrics
    s = run(parameter_values(params_files, overrides), duration)
    m = compute_metrics(s)
    m['real_time_factor'] = duration / s['wall_s'] if s['wall_s'] > 0 else None
    return m
