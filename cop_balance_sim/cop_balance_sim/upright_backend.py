"""pybullet backend of the sagittal upright model of section 2 (Fig. 1a): a body on one foot.

The foot rests on a ground plane with friction (not welded); the ankle is torque controlled.
Heel and toe load cells F_H, F_T are the foot's normal contact forces split by the lever rule
about the ankle (for contacts at the sole's ends this is the plain per-end sum), so that
F_H + F_T is the total normal force and l (F_T - F_H) its moment about the ankle, as eqs.
(10)-(11) use them. Same interface as the double-support backend (reset / step / observe /
close). Sign convention: theta = the URDF joint angle, positive leaning towards the toe (+x);
a positive ankle torque accelerates theta positive and, by reaction, loads the heel.
"""

from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

from cop_balance_msgs_py.contract import G
from cop_balance_msgs_py.description import load_file, UprightDescription

from cop_balance_sim.backend import lever, load_urdf, Observation, PybulletBase
from cop_balance_sim.robots import DEFAULT_ROBOTS

UPRIGHT_URDF_PATH = DEFAULT_ROBOTS['upright']


@dataclass(frozen=True)
class UprightConfig:
    """Numerical settings (SI units); the robot is its description."""

    time_step: float = 0.001
    solver_iterations: int = 100
    friction: float = 1.0
    g: float = G
    theta0: float = 0.0            # initial lean added to the description's posture [rad]
    settle_steps: int = 300
    gui: bool = False


class UprightBackend(PybulletBase):
    """Torque-controlled pybullet model of the body-on-foot system (DIRECT unless ``gui``);
    ``robot`` None: the shipped upright_biped.urdf."""

    def __init__(self, config: UprightConfig = UprightConfig(),
                 robot: Optional[UprightDescription] = None) -> None:
        self.robot = robot if robot is not None else load_file(UPRIGHT_URDF_PATH)
        self.joint_names = self.robot.joint_names
        self._connect(config)   # external_force: (F_x forward, F_y up) on the body CoG [N]

    @classmethod
    def from_parameters(cls, values, time_step: float, gui: bool,
                        robot: UprightDescription) -> 'UprightBackend':
        """The backend the sim node's parameter values describe (level ground only)."""
        if values['ground_slope'] != 0.0:
            raise ValueError('ground_slope: the upright model stands on level ground')
        if values['body_mass_scale'] != 1.0:
            raise ValueError('body_mass_scale: double support model only')
        return cls(UprightConfig(time_step=time_step,
                                 solver_iterations=values['solver_iterations'],
                                 friction=values['friction'], theta0=values['theta0'], gui=gui),
                   robot)

    def reset(self) -> Observation:
        self._new_world()
        p, c, cfg = self._p, self._client, self.config
        self._robot = load_urdf(p, self.robot.text, 0.0, c)
        self._joints = [0]
        theta0 = self.robot.initial_q[0] + cfg.theta0
        self._q_hold = (theta0,)
        for link in (-1, 0):
            p.changeDynamics(self._robot, link, lateralFriction=cfg.friction, linearDamping=0.0,
                             angularDamping=0.0, jointDamping=0.0, physicsClientId=c)
        p.changeDynamics(self._plane, -1, lateralFriction=cfg.friction, physicsClientId=c)
        p.setGravity(0.0, 0.0, -cfg.g, physicsClientId=c)
        p.resetJointState(self._robot, 0, theta0, 0.0, physicsClientId=c)
        self._settle()
        return self.observe()

    def effort_limits(self) -> Tuple[float]:
        return self.robot.effort_limits

    def step(self, tau: Sequence[float]) -> Observation:
        """Apply the ankle torque [N m] for one physics step and observe."""
        tau = [float(v) for v in tau]
        if len(tau) != 1 or not math.isfinite(tau[0]):
            raise ValueError(f'step needs 1 finite effort, got {tau!r}')
        lim = self.robot.effort_limits[0]
        return self._torque_step([min(max(tau[0], -lim), lim)])

    def _push(self) -> None:
        """The external force acts on the body's CoG (link 0)."""
        p, c = self._p, self._client
        F_x, F_y = self.external_force
        if F_x != 0.0 or F_y != 0.0:
            com = p.getLinkState(self._robot, 0, physicsClientId=c)[0]
            p.applyExternalForce(self._robot, 0, [F_x, 0.0, F_y], com, p.WORLD_FRAME,
                                 physicsClientId=c)

    def observe(self) -> Observation:
        p, c = self._p, self._client
        q, q_dot = p.getJointState(self._robot, 0, physicsClientId=c)[:2]
        foot_pos, foot_orn = p.getBasePositionAndOrientation(self._robot, physicsClientId=c)
        body_com = p.getLinkState(self._robot, 0, physicsClientId=c)[0]
        return Observation(self._t, (q,), (q_dot,), self._effort, self._heel_toe(foot_pos),
                           tuple(body_com), tuple(foot_orn), (tuple(foot_pos),))

    def set_ground_slope(self, slope: float) -> None:
        """The upright model stands on level ground: only 0 is accepted."""
        if slope != 0.0:
            raise ValueError('the upright model has no ground slope (use 0)')

    @property
    def total_mass(self) -> float:
        p, c = self._p, self._client
        return sum(p.getDynamicsInfo(self._robot, k, physicsClientId=c)[0] for k in (-1, 0))

    def _heel_toe(self, foot_pos) -> Tuple[float, float]:
        p, c = self._p, self._client
        F = mom = 0.0
        for cp in p.getContactPoints(self._robot, self._plane, physicsClientId=c):
            if cp[3] != -1:   # only the foot (base link) touches the ground
                continue
            F += cp[9]
            mom += cp[9] * (cp[5][0] - foot_pos[0])
        return lever(F, mom, *self.robot.cell_x)   # F_H, F_T
