"""The simulated robot as a driver sees it (no ROS): a backend's physics - the truth - behind
the sensors and actuators of :mod:`impairments`. The sim node publishes what :meth:`step`
returns; the headless runs step the same object, so both simulate the same robot."""

from typing import Optional, Sequence, Tuple

from cop_balance_sim.engines import backend_class
from cop_balance_sim.impairments import Actuators, ImpairmentConfig, Sensors
from cop_balance_sim.interface import Observation, SimBackend
from cop_balance_sim.sim_params import impairments_of


class SimulatedRobot:
    """``truth`` (the backend's observation) and ``measured`` (what the sensors report of it)
    after the last step; an ideal robot (no impairment) reports the truth itself."""

    def __init__(self, backend: SimBackend, impairments: ImpairmentConfig, dt: float,
                 n_cells: int) -> None:
        self.backend = backend
        self.impairments = impairments
        self.ideal = impairments.ideal
        self.joint_names = backend.joint_names
        self.sensors = Sensors(impairments, dt, n_cells)
        self.actuators = Actuators(impairments, dt, len(self.joint_names))
        self.truth = backend.observe()
        self.measured = self._measure(self.truth)

    @classmethod
    def from_parameters(cls, values, dt: float, robot, n_cells: int,
                        gui: bool = False) -> 'SimulatedRobot':
        """The robot of the sim node's parameter ``values`` (engine, plant, impairments) for
        the description ``robot``, stepping ``dt`` [s], with the engine's window when ``gui``.
        The disturbances (external force, ground slope) are the caller's to set on
        ``backend``: they change while it runs."""
        backend = backend_class(values).from_parameters(values, dt, gui, robot)
        try:
            return cls(backend, impairments_of(values, n_cells), dt, n_cells)
        except Exception:
            backend.close()
            raise

    def step(self, command: Optional[Sequence[float]]) -> Tuple[Observation, Observation]:
        """One physics step with the commanded efforts [N m] through the actuators, or with
        the initial posture held (``None``: a robot on its brakes; a released hold starts the
        actuators from the holding torque). Returns (truth, measured)."""
        if command is None:
            truth = self.backend.hold()
            self.actuators.reset(truth.effort)
        else:
            truth = self.backend.step(command if self.ideal else self.actuators.torque(command))
        self.truth, self.measured = truth, self._measure(truth)
        return self.truth, self.measured

    def _measure(self, truth: Observation) -> Observation:
        return truth if self.ideal else self.sensors.measure(truth)

    def close(self) -> None:
        self.backend.close()
