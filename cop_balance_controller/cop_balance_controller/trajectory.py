"""Desired-CoP schedule: piecewise constant with an optional linear ramp (no ROS).

The paper's scenario (section 4): the CoP is shifted to the left, to the right and to the left
again and kept there within 10 s. Amplitude +/-0.04 m (inside the +/-0.097 m polygon of free
ankles), 3 s per shift.
"""

import bisect
import math
from typing import Sequence, Tuple

PAPER_TIMES = (0.0, 0.5, 3.5, 6.5)          # [s]
PAPER_POSITIONS = (0.0, 0.04, -0.04, 0.04)  # [m]


class Schedule:
    """P_d(t) [m]: ``positions[i]`` from ``times[i]`` on; with ``ramp`` > 0 each change is a
    linear ramp of that duration [s] starting at its time."""

    def __init__(self, times: Sequence[float], positions: Sequence[float],
                 ramp: float = 0.0, limit: float = 0.2) -> None:
        times = [float(t) for t in times]
        positions = [float(p) for p in positions]
        if not times or len(times) != len(positions):
            raise ValueError('schedule_times and schedule_positions need the same, non-zero '
                             f'length (got {len(times)} and {len(positions)})')
        if not all(math.isfinite(v) for v in times + positions + [ramp]):
            raise ValueError('schedule values must be finite')
        if any(b < a for a, b in zip(times, times[1:])):
            raise ValueError('schedule_times must be non-decreasing')
        if ramp < 0.0:
            raise ValueError('ramp_time must be >= 0')
        if ramp > 0.0 and any(b - a < ramp for a, b in zip(times, times[1:])):
            raise ValueError('ramp_time must not exceed the shortest schedule interval')
        if any(abs(p) > limit for p in positions):
            raise ValueError(f'schedule_positions must be within +/-{limit} m')
        self.times: Tuple[float, ...] = tuple(times)
        self.positions: Tuple[float, ...] = tuple(positions)
        self.ramp = float(ramp)

    def __call__(self, t: float) -> float:
        i = bisect.bisect_right(self.times, t + 1e-12) - 1
        if i < 0:
            return self.positions[0]
        target = self.positions[i]
        if self.ramp > 0.0 and i > 0 and t < self.times[i] + self.ramp:
            prev = self.positions[i - 1]
            return prev + (target - prev) * (t - self.times[i]) / self.ramp
        return target
