"""Real sensors and actuators for the simulator: what a driver would publish and apply, from the
ideal physics (no ROS, no numpy; seeded, so a run with noise is reproducible).

Per sensor sample, in this order (each stage off at its default):

* load cells: first-order low-pass of cell and amplifier (``load_cell_bandwidth_hz``, exact
  discretization alpha = 1 - exp(-2 pi f dt)), gain error (``load_cell_scale_error``: 0.02
  reads 2 % high), constant offset (``load_cell_bias``), white Gaussian noise
  (``load_cell_noise_std``), quantization to ``load_cell_resolution``;
* encoders: joint angles quantized to ``encoder_resolution``; joint velocities either the
  simulator's (``velocity_source`` ``sensor``) or the finite difference of the quantized angles
  over one step (``finite_difference``, as a driver without a velocity sensor computes it);
* transport: every sensor stream ``sensor_delay`` late, in whole steps.

Per command: ``command_delay`` (whole steps) before it takes effect, then a first-order lag
``actuator_time_constant`` from commanded to applied torque. The measured effort is the applied
torque.
"""

from collections import deque
from dataclasses import dataclass
import math
import random
from typing import Sequence, Tuple

VELOCITY_SOURCES = ('sensor', 'finite_difference')


@dataclass(frozen=True)
class ImpairmentConfig:
    """The impairments (SI units); the defaults are an ideal robot."""

    load_cell_noise_std: float = 0.0                  # [N] per sample and cell
    load_cell_bias: Tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)         # [N] per cell
    load_cell_scale_error: Tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)  # fraction per cell
    load_cell_bandwidth_hz: float = 0.0               # 0: no low-pass
    load_cell_resolution: float = 0.0                 # [N] quantization step, 0: none
    encoder_resolution: float = 0.0                   # [rad], 0: none
    velocity_source: str = 'sensor'
    sensor_delay: float = 0.0                         # [s], whole steps
    command_delay: float = 0.0                        # [s], whole steps
    actuator_time_constant: float = 0.0               # [s], 0: instant
    noise_seed: int = 0

    def __post_init__(self) -> None:
        if self.velocity_source not in VELOCITY_SOURCES:
            raise ValueError(f'velocity_source must be one of {VELOCITY_SOURCES}')
        for name in ('load_cell_noise_std', 'load_cell_bandwidth_hz', 'load_cell_resolution',
                     'encoder_resolution', 'sensor_delay', 'command_delay',
                     'actuator_time_constant'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f'{name} must be finite and >= 0, got {v}')

    @property
    def ideal(self) -> bool:
        """No impairment at all (the sim then skips them)."""
        scalars = ('load_cell_noise_std', 'load_cell_bandwidth_hz', 'load_cell_resolution',
                   'encoder_resolution', 'sensor_delay', 'command_delay',
                   'actuator_time_constant')
        return not (any(self.load_cell_bias) or any(self.load_cell_scale_error)
                    or any(getattr(self, n) for n in scalars)
                    or self.velocity_source != 'sensor')


def quantize(x: float, step: float) -> float:
    """x rounded to the nearest multiple of step (step 0: x)."""
    return round(x / step) * step if step > 0.0 else x


def steps(duration: float, dt: float) -> int:
    """A delay [s] in whole steps of dt (rounded)."""
    return int(round(duration / dt))


class Sensors:
    """Load cells and encoders as a driver reports them (module docstring)."""

    def __init__(self, config: ImpairmentConfig, dt: float, n_cells: int) -> None:
        if len(config.load_cell_bias) != n_cells or len(config.load_cell_scale_error) != n_cells:
            raise ValueError(f'load_cell_bias and load_cell_scale_error need {n_cells} values '
                             '(one per load cell, contract order)')
        self.config, self.dt = config, dt
        self._random = random.Random(config.noise_seed)
        f = config.load_cell_bandwidth_hz
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * f * dt) if f > 0.0 else 1.0
        self._F = None                      # low-pass state [N]
        self._q_last = None                 # quantized angles of the previous sample
        self._queue = deque()
        self.delay_steps = steps(config.sensor_delay, dt)

    def forces(self, F: Sequence[float]) -> Tuple[float, ...]:
        c = self.config
        if self._F is None:
            self._F = list(F)              # the cell starts settled
        else:
            self._F = [y + self._alpha * (x - y) for x, y in zip(F, self._F)]
        out = []
        for y, scale, bias in zip(self._F, c.load_cell_scale_error, c.load_cell_bias):
            v = y * (1.0 + scale) + bias
            if c.load_cell_noise_std > 0.0:
                v += self._random.gauss(0.0, c.load_cell_noise_std)
            out.append(quantize(v, c.load_cell_resolution))
        return tuple(out)

    def joints(self, q: Sequence[float], q_dot: Sequence[float]):
        c = self.config
        q_m = tuple(quantize(v, c.encoder_resolution) for v in q)
        if c.velocity_source == 'finite_difference':
            last = self._q_last if self._q_last is not None else q_m
            q_dot = tuple((a - b) / self.dt for a, b in zip(q_m, last))
        self._q_last = q_m
        return q_m, tuple(q_dot)

    def measure(self, obs):
        """The observation as reported: impaired and ``delay_steps`` old (the first one
        repeated until the delay line is full)."""
        q, q_dot = self.joints(obs.q, obs.q_dot)
        now = obs._replace(q=q, q_dot=q_dot, F=self.forces(obs.F))
        if not self.delay_steps:
            return now
        self._queue.append(now)
        out = self._queue.popleft() if len(self._queue) > self.delay_steps else self._queue[0]
        return out._replace(t=obs.t)     # stamped when read, as a driver stamps


class Actuators:
    """Command delay and first-order torque lag (module docstring)."""

    def __init__(self, config: ImpairmentConfig, dt: float, n_joints: int) -> None:
        self.delay_steps = steps(config.command_delay, dt)
        T = config.actuator_time_constant
        self._alpha = 1.0 - math.exp(-dt / T) if T > 0.0 else 1.0
        self._queue = deque([(0.0,) * n_joints] * self.delay_steps)
        self.applied = (0.0,) * n_joints

    def reset(self, applied: Sequence[float]) -> None:
        """Start from ``applied`` (e.g. the holding torque when a hold is released): the delay
        line and the lag state hold it."""
        self.applied = tuple(applied)
        self._queue = deque([self.applied] * self.delay_steps)

    def torque(self, command: Sequence[float]) -> Tuple[float, ...]:
        """The torque applied during the coming step for this newest command [N m]."""
        self._queue.append(tuple(command))
        cmd = self._queue.popleft()
        a = self._alpha
        self.applied = tuple(y + a * (u - y) for u, y in zip(cmd, self.applied))
        return self.applied
