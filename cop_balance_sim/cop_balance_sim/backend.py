"""Simulator backend behind a small interface: reset / step / observe / close.

The pybullet backend simulates the five-link frontal-plane biped of section 4 standing on a ground
plane with friction: the chain closes through the contacts, nothing is welded. Load cells at the
two side edges of each foot are modelled as a statically determinate pair: the normal contact
forces of a foot and their lateral moment about the ankle are split by the lever rule onto the
outer and inner edge (for contacts at the sole's corners this is the plain per-edge sum).

A lateral ground slope is applied by rotating gravity in the ground frame, which is physically the
same as tilting the ground under the robot and lets the slope change while running; the load
cells then measure the force normal to the sole, as real ones do.
"""

import abc
from dataclasses import dataclass
import math
import os
from typing import Optional, Sequence, Tuple

from cop_balance_msgs_py.contract import G, PLANT_DOUBLE_SUPPORT
from cop_balance_msgs_py.description import BipedDescription, load_file

from cop_balance_sim.interface import Disturbances, Observation, SimBackend  # noqa: F401
from cop_balance_sim.robots import DEFAULT_ROBOTS
from cop_balance_sim.overlay import GuiOverlay, overlay_lines

URDF_PATH = DEFAULT_ROBOTS[PLANT_DOUBLE_SUPPORT]


@dataclass(frozen=True)
class SimConfig:
    """Numerical settings of the pybullet model (SI units); the robot is its description."""

    time_step: float = 0.001          # physics step [s]
    solver_iterations: int = 100
    friction: float = 1.0             # lateral friction coefficient of feet and ground
    g: float = G                      # [m/s^2]
    settle_steps: int = 300           # steps holding the initial posture before t = 0
    #: Model mismatch: the body (pelvis) mass and inertia of the simulated robot are its
    #: description's times this; the controller keeps the description.
    body_mass_scale: float = 1.0
    gui: bool = False


def load_urdf(p, text: str, base_z: float, client: int) -> int:
    """pybullet body of the URDF ``text`` (pybullet reads files: a temporary one), base at
    height ``base_z`` [m], inertias from the file."""
    import tempfile
    with tempfile.NamedTemporaryFile('w', suffix='.urdf', delete=False) as f:
        f.write(text)
    try:
        return p.loadURDF(f.name, [0.0, 0.0, base_z], [0, 0, 0, 1],
                          flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    finally:
        os.unlink(f.name)


class PybulletBase(SimBackend):
    """What the pybullet backends share (double support and upright).

    A pybullet backend sets ``self._robot``, ``self._joints`` (pybullet joint indices in
    ``joint_names`` order) and ``self._q_hold`` (the initial posture) in reset()."""

    def _connect(self, config) -> None:
        """Open the pybullet client (GUI when ``config.gui``) and reset; for __init__."""
        import pybullet
        self._p = pybullet
        self.config = config
        self._client = pybullet.connect(pybullet.GUI if config.gui else pybullet.DIRECT)
        self.external_force = (0.0, 0.0)  # (F_x, F_y) on the body CoG [N], ground frame
        self.ground_slope = 0.0
        self._effort = (0.0,) * len(self.joint_names)
        self._t = 0.0
        self._holding = False
        self.reset()

    def _new_world(self) -> None:
        """Empty the simulation: time step, solver iterations and a ground plane
        (``self._plane``); for reset()."""
        p, c, cfg = self._p, self._client, self.config
        p.resetSimulation(physicsClientId=c)
        p.setTimeStep(cfg.time_step, physicsClientId=c)
        p.setPhysicsEngineParameter(numSolverIterations=cfg.solver_iterations,
                                    physicsClientId=c)
        plane_shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        self._plane = p.createMultiBody(0, plane_shape, physicsClientId=c)

    def _hold_motors(self, on: bool) -> None:
        """Position motors at the initial posture on, or every motor off (torque control needs
        pybullet's default velocity motors off: VELOCITY_CONTROL with force 0)."""
        p, c, n = self._p, self._client, len(self._joints)
        if on:
            p.setJointMotorControlArray(self._robot, self._joints, p.POSITION_CONTROL,
                                        targetPositions=list(self._q_hold),
                                        forces=[self.HOLD_FORCE] * n, physicsClientId=c)
        else:
            p.setJointMotorControlArray(self._robot, self._joints, p.VELOCITY_CONTROL,
                                        forces=[0.0] * n, physicsClientId=c)
        self._holding = on

    def _settle(self) -> None:
        """For reset(): let the feet settle onto the ground (the contact needs a few steps to
        carry the weight) with the posture held; time starts after that, motors off."""
        self._hold_motors(True)
        for _ in range(self.config.settle_steps):
            self._p.stepSimulation(physicsClientId=self._client)
        self._hold_motors(False)
        self._effort = (0.0,) * len(self.joint_names)
        self._t = 0.0

    def hold(self) -> Observation:
        """One time step with the joints held at the initial posture by position motors, as a
        real driver holds a robot (brakes, position hold) until its controller commands; the
        observed effort is the holding torque. The next :meth:`step` releases the hold."""
        p, c = self._p, self._client
        if not self._holding:
            self._hold_motors(True)
        self._push()
        p.stepSimulation(physicsClientId=c)
        states = p.getJointStates(self._robot, self._joints, physicsClientId=c)
        self._effort = tuple(float(st[3]) for st in states)
        self._t += self.config.time_step
        return self.observe()

    def _torque_step(self, tau: Sequence[float]) -> Observation:
        """One time step with the efforts tau [N m] (already clamped) applied; for step()."""
        p, c = self._p, self._client
        if self._holding:
            self._hold_motors(False)
        p.setJointMotorControlArray(self._robot, self._joints, p.TORQUE_CONTROL, forces=tau,
                                    physicsClientId=c)
        self._push()
        p.stepSimulation(physicsClientId=c)
        self._effort = tuple(tau)
        self._t += self.config.time_step
        return self.observe()

    @abc.abstractmethod
    def _push(self) -> None:
        """Apply ``self.external_force`` for the coming time step (pybullet clears it)."""

    def close(self) -> None:
        """Release the simulator (pybullet client in ``self._client``)."""
        if self._client is not None:
            try:
                self._p.disconnect(physicsClientId=self._client)
            except Exception:  # already disconnected (e.g. GUI window closed)
                pass
            self._client = None


class PybulletBackend(PybulletBase):
    """Torque-controlled pybullet model of the biped its description gives (DIRECT mode unless
    ``gui``); ``robot`` None: the shipped cop_biped.urdf."""

    def __init__(self, config: SimConfig = SimConfig(),
                 robot: Optional[BipedDescription] = None) -> None:
        self.robot = robot if robot is not None else load_file(URDF_PATH)
        self.joint_names = self.robot.joint_names
        self._robot = None
        self._plane = None
        self._overlay = None
        self._connect(config)
        if config.gui:
            self._overlay = GuiOverlay(self._p, self._client)

    @classmethod
    def from_parameters(cls, values, time_step: float, gui: bool,
                        robot: BipedDescription) -> 'PybulletBackend':
        """The backend the sim node's parameter values and robot description describe."""
        return cls(SimConfig(time_step=time_step, solver_iterations=values['solver_iterations'],
                             friction=values['friction'], gui=gui,
                             body_mass_scale=values['body_mass_scale']), robot)

    # -- interface ---------------------------------------------------------------------------
    def reset(self) -> Observation:
        self._new_world()
        p, c, cfg, robot = self._p, self._client, self.config, self.robot
        # Feet flat on the ground, ankles at sole height: the pelvis at the hips' height.
        self._robot = load_urdf(p, robot.text, robot.hip_height, c)
        self._joint_index = {}
        self._link_index = {}
        for j in range(p.getNumJoints(self._robot, physicsClientId=c)):
            info = p.getJointInfo(self._robot, j, physicsClientId=c)
            self._joint_index[info[1].decode()] = j
            self._link_index[info[12].decode()] = j
        self._joints = [self._joint_index[n] for n in self.joint_names]
        self._feet = [self._link_index[n] for n in robot.foot_links]
        # The initial posture of the description (section 4: theta_RA = theta_LA = theta_A0,
        # pelvis level).
        self._q_hold = tuple(robot.initial_q)
        for j, q0 in zip(self._joints, self._q_hold):
            p.resetJointState(self._robot, j, q0, 0.0, physicsClientId=c)
        for link in [-1] + list(range(p.getNumJoints(self._robot, physicsClientId=c))):
            p.changeDynamics(self._robot, link, lateralFriction=cfg.friction, linearDamping=0.0,
                             angularDamping=0.0, jointDamping=0.0, physicsClientId=c)
        p.changeDynamics(self._plane, -1, lateralFriction=cfg.friction, physicsClientId=c)
        if cfg.body_mass_scale != 1.0:
            mass, _, inertia = p.getDynamicsInfo(self._robot, -1, physicsClientId=c)[:3]
            p.changeDynamics(self._robot, -1, mass=mass * cfg.body_mass_scale,
                             localInertiaDiagonal=[v * cfg.body_mass_scale for v in inertia],
                             physicsClientId=c)
        self._apply_gravity()
        self._settle()
        return self.observe()

    def effort_limits(self) -> Tuple[float, float, float, float]:
        """|effort| limits [N m] in joint_names order (the description's); step() clamps."""
        return self.robot.effort_limits

    def step(self, tau: Sequence[float]) -> Observation:
        """Apply joint efforts tau [N m] (joint_names order) for one physics step and observe."""
        tau = [float(v) for v in tau]
        if len(tau) != 4 or not all(math.isfinite(v) for v in tau):
            raise ValueError(f'step needs 4 finite efforts, got {tau!r}')
        lim = self.robot.effort_limits
        return self._torque_step([min(max(v, -m), m) for v, m in zip(tau, lim)])

    def _push(self) -> None:
        """The external force acts on the body (pelvis) CoG."""
        p, c = self._p, self._client
        F_x, F_y = self.external_force
        if F_x != 0.0 or F_y != 0.0:
            com = p.getBasePositionAndOrientation(self._robot, physicsClientId=c)[0]
            p.applyExternalForce(self._robot, -1, [F_x, 0.0, F_y], com, p.WORLD_FRAME,
                                 physicsClientId=c)

    def observe(self) -> Observation:
        p, c = self._p, self._client
        states = p.getJointStates(self._robot, self._joints, physicsClientId=c)
        q = tuple(s[0] for s in states)
        q_dot = tuple(s[1] for s in states)
        base_pos, base_orn = p.getBasePositionAndOrientation(self._robot, physicsClientId=c)
        feet = p.getLinkStates(self._robot, self._feet, physicsClientId=c)
        # Link frames of the feet are at the ankle axes (URDF joint origins).
        foot_pos = tuple(tuple(s[4]) for s in feet)
        obs = Observation(self._t, q, q_dot, self._effort, self._edge_forces(foot_pos),
                          tuple(base_pos), tuple(base_orn), foot_pos)
        if self._overlay is not None:
            self._overlay.draw(obs.t, overlay_lines(self.robot.cell_world_x, obs.F, base_pos,
                                                    self.external_force))
        return obs

    # -- settings that may change while running -------------------------------------------
    @property
    def total_mass(self) -> float:
        p, c = self._p, self._client
        return sum(p.getDynamicsInfo(self._robot, link, physicsClientId=c)[0]
                   for link in [-1] + list(range(p.getNumJoints(self._robot, physicsClientId=c))))

    # -- internals --------------------------------------------------------------------------
    def _apply_gravity(self) -> None:
        g, s = self.config.g, self.ground_slope
        self._p.setGravity(-g * math.sin(s), 0.0, -g * math.cos(s), physicsClientId=self._client)

    def _edge_forces(self, foot_pos) -> Tuple[float, float, float, float]:
        p, c = self._p, self._client
        sums = [[0.0, 0.0], [0.0, 0.0]]  # per foot: total normal force, moment about the ankle
        for cp in p.getContactPoints(self._robot, self._plane, physicsClientId=c):
            link, pos_on_a, normal_force = cp[3], cp[5], cp[9]
            if link == self._feet[0]:
                k = 0
            elif link == self._feet[1]:
                k = 1
            else:
                continue
            sums[k][0] += normal_force
            sums[k][1] += normal_force * (pos_on_a[0] - foot_pos[k][0])
        x_RO, x_RI, x_LI, x_LO = self.robot.cell_x
        (F_RO, F_RI), (F_LO, F_LI) = (lever(F, mom, x_o, x_i) for (F, mom), (x_o, x_i) in
                                      zip(sums, ((x_RO, x_RI), (x_LO, x_LI))))
        return (F_RO, F_RI, F_LI, F_LO)


def lever(F: float, moment: float, x_a: float, x_b: float) -> Tuple[float, float]:
    """A normal force F [N] with moment ``moment`` [N m] about the ankle split onto two load
    cells at x_a and x_b [m] from it (statically determinate): F_a + F_b = F,
    F_a x_a + F_b x_b = moment. The contacts lie between the cells (the sole ends at them),
    so each share is in [0, F]; the clamp only removes rounding (a foot on one edge gave
    -1e-15 N, which the controller rightly rejects as a negative reading)."""
    if F <= 0.0:
        return 0.0, 0.0
    F_a = min(max((moment - F * x_b) / (x_a - x_b), 0.0), F)
    return F_a, F - F_a
