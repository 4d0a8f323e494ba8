"""MuJoCo backend of the double-support biped, behind the same interface as the pybullet one.

The robot description (URDF) is imported with ``MjSpec`` (its collision boxes: the feet); the
pelvis gets a free joint, the world a ground plane with the same friction; nothing is welded,
the chain closes through the contacts. Joint torques go to ``qfrc_applied``. The load cells
come from the contact forces: per foot the normal force and the lateral moment of the normal
forces about the ankle, split onto the two edge cells by the lever rule as the pybullet backend
does (:func:`cop_balance_sim.backend.lever`). MuJoCo sums each foot's contact forces
(``mj_contactForce`` of each contact) into ``cfrc_ext`` in ``mj_rnePostConstraint``; a
Python loop over the contacts cost a sixth of the headless loop's step. A lateral slope
rotates gravity, as there; the external force acts at the body's centre of mass
(``xfrc_applied``).

Until the first command the posture is held by a joint PD limited to ``HOLD_FORCE`` (MuJoCo
has no position motors outside the model: a robot on its brakes, as in the pybullet backend).
"""

from dataclasses import dataclass
import math
from operator import itemgetter
from typing import Optional, Sequence, Tuple

import numpy as np

from cop_balance_msgs_py.contract import G
from cop_balance_msgs_py.description import BipedDescription, load_file

from cop_balance_sim.backend import lever, URDF_PATH
from cop_balance_sim.interface import Observation, SimBackend


@dataclass(frozen=True)
class MujocoConfig:
    """Numerical settings of the MuJoCo model (SI units); the robot is its description."""

    time_step: float = 0.001          # physics step [s]
    friction: float = 1.0             # sliding friction of feet and ground
    g: float = G                      # [m/s^2]
    settle_steps: int = 300           # steps holding the initial posture before t = 0
    #: Contact stiffness and damping (MuJoCo's solref: time constant [s], damping ratio); the
    #: default 0.02 s lets the feet sink and rock visibly under 5 kg.
    contact_time_constant: float = 0.004
    contact_damping_ratio: float = 1.0
    body_mass_scale: float = 1.0      # model mismatch, as SimConfig.body_mass_scale


class MujocoBackend(SimBackend):
    """Torque-controlled MuJoCo model of the biped its description gives."""

    HOLD_KP = 300.0          # [N m/rad] the hold's joint PD
    HOLD_KD = 3.0            # [N m s/rad]

    def __init__(self, config: MujocoConfig = MujocoConfig(),
                 robot: Optional[BipedDescription] = None) -> None:
        import mujoco
        self._mj = mujoco
        self.config = config
        self.robot = robot if robot is not None else load_file(URDF_PATH)
        self.joint_names = self.robot.joint_names
        self.external_force = (0.0, 0.0)
        self.ground_slope = 0.0
        self._build()
        self.reset()

    @classmethod
    def from_parameters(cls, values, time_step: float, gui: bool,
                        robot: BipedDescription) -> 'MujocoBackend':
        if gui:
            raise ValueError('gui: the mujoco engine runs headless here (no viewer)')
        return cls(MujocoConfig(time_step=time_step, friction=values['friction'],
                                body_mass_scale=values['body_mass_scale']), robot)

    # -- model --------------------------------------------------------------------------------
    def _build(self) -> None:
        mj, cfg = self._mj, self.config
        spec = mj.MjSpec.from_string(self.robot.text)
        spec.option.timestep = cfg.time_step
        base = spec.worldbody.first_body()
        base.add_freejoint()
        spec.worldbody.add_geom(type=mj.mjtGeom.mjGEOM_PLANE, size=[5.0, 5.0, 0.1],
                                friction=[cfg.friction, 0.005, 0.0001])
        solref = [cfg.contact_time_constant, cfg.contact_damping_ratio]
        for g in spec.geoms:
            g.friction = [cfg.friction, 0.005, 0.0001]
            g.solref = solref
        if cfg.body_mass_scale != 1.0:
            base.mass *= cfg.body_mass_scale
            base.inertia = [v * cfg.body_mass_scale for v in base.inertia]
        self.model = spec.compile()
        self.data = mj.MjData(self.model)
        m = self.model
        self._base = m.body(base.name).id
        self._qadr = [int(m.jnt_qposadr[m.joint(n).id]) for n in self.joint_names]
        self._dadr = [int(m.jnt_dofadr[m.joint(n).id]) for n in self.joint_names]
        self._feet = [m.body(n).id for n in self.robot.foot_links]
        # The rows read each step (an MjData attribute access builds a new array object and a
        # fancy index copies: together about as much as the step's physics).
        d = self.data
        self._qpos, self._qvel, self._tau = d.qpos, d.qvel, d.qfrc_applied
        self._joint_q, self._joint_v = itemgetter(*self._qadr), itemgetter(*self._dadr)
        self._foot_wrench = [d.cfrc_ext[b] for b in self._feet]
        self._foot_xpos = [d.xpos[b] for b in self._feet]
        self._base_xpos, self._base_xquat = d.xpos[self._base], d.xquat[self._base]
        self._base_force = d.xfrc_applied[self._base]
        # cfrc_ext is about the subtree centre of mass of the feet's root body (the pelvis).
        self._wrench_origin = d.subtree_com[m.body_rootid[self._feet[0]]]
        if len({int(m.body_rootid[b]) for b in self._feet}) != 1:
            raise ValueError('the feet must hang from one root body')

    # -- interface ---------------------------------------------------------------------------
    def reset(self) -> Observation:
        mj, m, d, robot = self._mj, self.model, self.data, self.robot
        mj.mj_resetData(m, d)
        d.qpos[0:3] = [0.0, 0.0, robot.hip_height]
        d.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
        self._q_hold = tuple(robot.initial_q)
        for a, q0 in zip(self._qadr, self._q_hold):
            d.qpos[a] = q0
        self._apply_gravity()
        mj.mj_forward(m, d)
        for _ in range(self.config.settle_steps):
            self._hold_step()
        self._effort = (0.0,) * len(self.joint_names)
        self._t = 0.0
        return self.observe()

    def effort_limits(self) -> Tuple[float, float, float, float]:
        return self.robot.effort_limits

    def step(self, tau: Sequence[float]) -> Observation:
        """Apply joint efforts tau [N m] (joint_names order) for one physics step and observe."""
        tau = [min(max(float(v), -m), m) for v, m in zip(tau, self.robot.effort_limits)]
        if len(tau) != 4 or not math.isfinite(sum(tau)) or len(tau) != len(self.joint_names):
            raise ValueError(f'step needs 4 finite efforts, got {tau!r}')
        self._apply(tau)
        self._effort = tuple(tau)
        self._t += self.config.time_step
        return self.observe()

    def hold(self) -> Observation:
        """One step with the posture held (joint PD limited to HOLD_FORCE); effort observed."""
        self._effort = self._hold_step()
        self._t += self.config.time_step
        return self.observe()

    def observe(self) -> Observation:
        qpos, qvel = self._qpos.tolist(), self._qvel.tolist()
        foot_pos = tuple(tuple(p.tolist()) for p in self._foot_xpos)
        w, x, y, z = self._base_xquat.tolist()
        return Observation(self._t, self._joint_q(qpos), self._joint_v(qvel), self._effort,
                           self._edge_forces(foot_pos), tuple(self._base_xpos.tolist()),
                           (x, y, z, w), foot_pos)

    def close(self) -> None:
        self.data = None

    @property
    def total_mass(self) -> float:
        return float(sum(self.model.body_mass))

    # -- internals --------------------------------------------------------------------------
    def _apply_gravity(self) -> None:
        g, s = self.config.g, self.ground_slope
        self.model.opt.gravity[:] = [-g * math.sin(s), 0.0, -g * math.cos(s)]

    def _apply(self, tau: Sequence[float]) -> None:
        for a, v in zip(self._dadr, tau):
            self._tau[a] = v
        F_x, F_y = self.external_force
        self._base_force[0] = F_x
        self._base_force[2] = F_y
        self._mj.mj_step(self.model, self.data)

    def _hold_step(self) -> Tuple[float, ...]:
        d = self.data
        tau = np.clip(self.HOLD_KP * (np.array(self._q_hold) - d.qpos[self._qadr])
                      - self.HOLD_KD * d.qvel[self._dadr], -self.HOLD_FORCE, self.HOLD_FORCE)
        self._apply(tau)
        return tuple(tau.tolist())

    def _edge_forces(self, foot_pos) -> Tuple[float, float, float, float]:
        """The four edge-cell forces [N] from each foot's contact wrench (module docstring).

        cfrc_ext = (torque, force) of the contacts on the foot, world axes, about the point c.
        About the ankle p: tau_p = tau_c + (c - p) x f. Its y component is
        sum (z_i - p_z) f_x,i - sum (x_i - p_x) f_z,i over the contact points i; they lie on
        the ground plane z = 0 (within the contact's penetration, a tenth of a mm), so the
        moment of the normal forces is sum f_z,i (x_i - p_x) = -p_z f_x - tau_p,y."""
        self._mj.mj_rnePostConstraint(self.model, self.data)
        c_x, _, c_z = self._wrench_origin.tolist()
        feet = []
        for wrench, (p_x, _, p_z) in zip(self._foot_wrench, foot_pos):
            _, tau_y, _, f_x, _, f_z = wrench.tolist()
            tau_p_y = tau_y + (c_z - p_z) * f_x - (c_x - p_x) * f_z
            feet.append((f_z, -p_z * f_x - tau_p_y))
        x_RO, x_RI, x_LI, x_LO = self.robot.cell_x
        (F_RO, F_RI), (F_LO, F_LI) = (lever(F, mom, x_o, x_i) for (F, mom), (x_o, x_i) in
                                      zip(feet, ((x_RO, x_RI), (x_LO, x_LI))))
        return (F_RO, F_RI, F_LI, F_LO)
