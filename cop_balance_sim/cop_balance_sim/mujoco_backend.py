"""MuJoCo backend of the double-support biped, behind the same interface as the pybullet one.

The robot description (URDF) is imported with ``MjSpec`` (its collision boxes: the feet); the
pelvis gets a free joint, the world a ground plane with the same friction; nothing is welded,
the chain closes through the contacts. Joint torques go to ``qfrc_applied``. The load cells
come from the contact forces (``mj_contactForce``): per foot the normal forces and their
lateral moment about the ankle, split onto the two edge cells by the lever rule as the pybullet
backend does (:func:`cop_balance_sim.backend.lever`). A lateral slope rotates gravity, as
there; the external force acts at the body's centre of mass (``xfrc_applied``).

Until the first command the posture is held by a joint PD limited to ``HOLD_FORCE`` (MuJoCo
has no position motors outside the model: a robot on its brakes, as in the pybullet backend).
"""

from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

import numpy as np

from cop_balance_msgs_py.description import BipedDescription, load_file

from cop_balance_sim.backend import Disturbances, lever, Observation, URDF_PATH


@dataclass(frozen=True)
class MujocoConfig:
    """Numerical settings of the MuJoCo model (SI units); the robot is its description."""

    time_step: float = 0.001          # physics step [s]
    friction: float = 1.0             # sliding friction of feet and ground
    g: float = 9.81                   # [m/s^2]
    settle_steps: int = 300           # steps holding the initial posture before t = 0
    #: Contact stiffness and damping (MuJoCo's solref: time constant [s], damping ratio); the
    #: default 0.02 s lets the feet sink and rock visibly under 5 kg.
    contact_time_constant: float = 0.004
    contact_damping_ratio: float = 1.0
    body_mass_scale: float = 1.0      # model mismatch, as SimConfig.body_mass_scale


class MujocoBackend(Disturbances):
    """Torque-controlled MuJoCo model of the biped its description gives."""

    HOLD_FORCE = 50.0        # [N m], as SimBackend.HOLD_FORCE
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
        # Per geom: 0 / 1 for the right / left foot's, -1 for the others (the plane).
        self._foot_of_geom = [self._feet.index(b) if b in self._feet else -1
                              for b in m.geom_bodyid.tolist()]
        if m.opt.cone != mj.mjtCone.mjCONE_PYRAMIDAL:
            raise ValueError('the load cells read pyramidal-cone contact forces')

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
        d = self.data
        qpos, qvel, xpos = d.qpos.tolist(), d.qvel.tolist(), d.xpos.tolist()
        foot_pos = tuple(tuple(xpos[b]) for b in self._feet)
        w, x, y, z = d.xquat[self._base].tolist()
        return Observation(self._t, tuple(qpos[a] for a in self._qadr),
                           tuple(qvel[a] for a in self._dadr), self._effort,
                           self._edge_forces(foot_pos), tuple(xpos[self._base]), (x, y, z, w),
                           foot_pos)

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
        d = self.data
        d.qfrc_applied[self._dadr] = tau
        F_x, F_y = self.external_force
        d.xfrc_applied[self._base, 0] = F_x
        d.xfrc_applied[self._base, 2] = F_y
        self._mj.mj_step(self.model, d)

    def _hold_step(self) -> Tuple[float, ...]:
        d = self.data
        tau = np.clip(self.HOLD_KP * (np.array(self._q_hold) - d.qpos[self._qadr])
                      - self.HOLD_KD * d.qvel[self._dadr], -self.HOLD_FORCE, self.HOLD_FORCE)
        self._apply(tau)
        return tuple(tau.tolist())

    def _edge_forces(self, foot_pos) -> Tuple[float, float, float, float]:
        d = self.data
        n = d.ncon
        sums = [[0.0, 0.0], [0.0, 0.0]]  # per foot: normal force, moment about the ankle
        if n:
            con = d.contact
            feet = self._foot_of_geom
            f = d.efc_force.tolist()
            # Condim-3 pyramidal cone (MuJoCo's default): the normal force of a contact is the
            # sum of its 4 pyramid-edge forces (what mj_contactForce computes, one by one).
            for a, g1, g2, x in zip(con.efc_address[:n].tolist(), con.geom1[:n].tolist(),
                                    con.geom2[:n].tolist(), con.pos[:n, 0].tolist()):
                k = feet[g1] if feet[g1] >= 0 else feet[g2]
                if k < 0:
                    continue
                normal = f[a] + f[a + 1] + f[a + 2] + f[a + 3]
                sums[k][0] += normal
                sums[k][1] += normal * (x - foot_pos[k][0])
        x_RO, x_RI, x_LI, x_LO = self.robot.cell_x
        (F_RO, F_RI), (F_LO, F_LI) = (lever(F, mom, x_o, x_i) for (F, mom), (x_o, x_i) in
                                      zip(sums, ((x_RO, x_RI), (x_LO, x_LI))))
        return (F_RO, F_RI, F_LI, F_LO)
