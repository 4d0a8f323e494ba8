"""The interface every simulator backend implements (upkie-style backends): the node, the
headless runner and the tests ask the object, never an engine name. Imports no engine: the
pybullet backends (backend.py, upright_backend.py) and the MuJoCo one (mujoco_backend.py)
implement it; engines.py is the registry beside them."""

import abc
import math
from typing import NamedTuple, Sequence, Tuple


class Observation(NamedTuple):
    """One sample of the simulated sensors (a NamedTuple: built once a step, a frozen
    dataclass took 1 us more of the headless loop's 40 us)."""

    t: float                      # sim time [s]
    q: Tuple[float, ...]          # joint positions, JOINTS order [rad]
    q_dot: Tuple[float, ...]      # joint velocities [rad/s]
    effort: Tuple[float, ...]     # efforts applied during the last step [N m]
    F: Tuple[float, float, float, float]  # RO, RI, LI, LO normal edge forces [N]
    base_position: Tuple[float, float, float]      # pelvis position in the ground frame [m]
    base_orientation: Tuple[float, float, float, float]  # quaternion x, y, z, w
    foot_positions: Tuple[Tuple[float, float, float], ...]  # right, left ankle positions [m]


class Disturbances:
    """The settings every backend takes while running (each engine applies them: the force
    each step, the slope through ``_apply_gravity``)."""

    def set_external_force(self, F_x: float, F_y: float) -> None:
        """Constant force on the body CoG [N]: F_x along the model's x (double support:
        lateral, + left; upright: + forward), F_y vertical, + up."""
        if not (math.isfinite(F_x) and math.isfinite(F_y)):
            raise ValueError('external force must be finite')
        self.external_force = (float(F_x), float(F_y))

    def set_ground_slope(self, slope: float) -> None:
        """Lateral ground slope [rad], positive when the ground rises to the left."""
        if not math.isfinite(slope) or abs(slope) > 0.5:
            raise ValueError('ground slope must be finite and within +/-0.5 rad')
        self.ground_slope = float(slope)
        self._apply_gravity()


class SimBackend(Disturbances, abc.ABC):
    """reset / step / hold / observe / close, the effort limits, the robot's mass, and
    :meth:`from_parameters` building one from the sim node's parameter values."""

    joint_names: Tuple[str, ...] = ()
    #: Force limit of the position motors that hold the initial posture [N m] (settling before
    #: t = 0, and :meth:`hold`): a robot on its brakes, not its actuators.
    HOLD_FORCE = 50.0

    @classmethod
    @abc.abstractmethod
    def from_parameters(cls, values, time_step: float, gui: bool, robot) -> 'SimBackend':
        """The backend for the sim node's parameter ``values``, stepping ``time_step`` [s],
        with a window when ``gui``, simulating the description ``robot``."""

    @abc.abstractmethod
    def reset(self) -> Observation:
        """Back to the initial posture at t = 0; returns the first observation."""

    @abc.abstractmethod
    def step(self, tau: Sequence[float]) -> Observation:
        """Apply joint efforts [N m] for one time step; returns the new observation."""

    @abc.abstractmethod
    def hold(self) -> Observation:
        """One time step with the joints held at the initial posture (a robot on its brakes
        until its controller commands); the observed effort is the holding torque."""

    @abc.abstractmethod
    def observe(self) -> Observation:
        """The present observation, without stepping."""

    @abc.abstractmethod
    def effort_limits(self) -> Tuple[float, ...]:
        """|effort| limits [N m] in ``joint_names`` order; step() clamps efforts to them."""

    @abc.abstractmethod
    def total_mass(self) -> float:
        """The simulated robot's mass [kg]."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release the simulator."""
