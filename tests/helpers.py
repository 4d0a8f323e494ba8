"""Shared test helpers: the core and the pybullet backend in one loop, without ROS."""

import numpy as np

from cop_balance_controller.core import ControllerParams, CopBalanceController
from cop_balance_msgs_py import JOINT_OFFSET, JOINT_SIGN
from cop_balance_sim.backend import PybulletBackend, SimConfig


def theta_of(q):
    """Paper angles from URDF joint angles (the contract mapping)."""
    return np.asarray(JOINT_SIGN) * np.asarray(q) + np.asarray(JOINT_OFFSET)


def closed_loop(schedule, duration, F_ext=(0.0, 0.0), slope=0.0, **gains):
    """Run core + pybullet for ``duration`` s; returns arrays and the backend (still open)."""
    backend = PybulletBackend(SimConfig())
    backend.set_external_force(*F_ext)
    backend.set_ground_slope(slope)
    ctrl = CopBalanceController(ControllerParams(joint_sign=JOINT_SIGN,
                                                 joint_offset=JOINT_OFFSET, **gains))
    obs = backend.observe()
    log = {k: [] for k in ('t', 'P', 'P_d', 'phi', 'F_all', 'base', 'feet', 'orn', 'theta')}
    for _ in range(int(round(duration / backend.config.time_step))):
        P_d = schedule(obs.t)
        r = ctrl.step(backend.config.time_step, obs.q, obs.q_dot, obs.F, P_d)
        for k, v in (('t', obs.t), ('P', r.P_cop), ('P_d', r.P_d), ('phi', r.phi),
                     ('F_all', r.F_all), ('base', obs.base_position), ('feet', obs.foot_positions),
                     ('orn', obs.base_orientation), ('theta', theta_of(obs.q))):
            log[k].append(v)
        obs = backend.step(r.tau)
    return {k: np.asarray(v) for k, v in log.items()}, backend
