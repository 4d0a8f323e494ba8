"""The double-support robot as one sensor sample shows it, in the world frame (numpy only): what
the markers node publishes and the animation draws.

World frame (contract WORLD_FRAME): origin midway between the ankles on the ground, x lateral
(+ left), y sagittal, z up - the URDF's axes. In double support both feet stand flat on the
ground (the paper's assumption, which eq. (18) makes too): the ankles at x = -/+ x_f, z = 0. Each
leg rises from its ankle by the paper's angle theta = sign q + offset of its ankle (eq. 29's
chain): the right hip at (-x_f + L sin theta_RA, L cos theta_RA), the left at
(x_f - L sin theta_LA, L cos theta_LA); the body is the line between the hips, its CoG at the
middle (the description requires it there).
"""

from dataclasses import dataclass
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from cop_balance_msgs_py.contract import cell_cop


Point = Tuple[float, float, float]


def frontal_points(robot, q: Sequence[float]) -> Dict[str, Tuple[float, float]]:
    """(x, z) of the ankles and hips [m] for joint positions q [rad] (description order)."""
    th = [s * v + o for s, v, o in zip(robot.joint_sign, q, robot.joint_offset)]
    x_f, L = robot.x_f, robot.L
    return {'right_ankle': (-x_f, 0.0), 'left_ankle': (x_f, 0.0),
            'right_hip': (-x_f + L * math.sin(th[0]), L * math.cos(th[0])),
            'left_hip': (x_f - L * math.sin(th[3]), L * math.cos(th[3]))}


def measured_cop(robot, F: Sequence[float], min_total: float = 1e-6) -> Optional[float]:
    """Eq. (18) (description.cell_cop): the CoP [m] of the four corner forces F [N] (contract
    order); None when they carry (next to) nothing."""
    total = sum(F)
    if not math.isfinite(total) or abs(total) < min_total:
        return None
    return cell_cop(F, robot.cell_world_x)


@dataclass(frozen=True)
class Scene:
    """One sample, in the world frame [m]."""

    segments: List[Tuple[Point, Point]]   # right leg, body (hip to hip), left leg
    feet: List[Tuple[Point, Point]]       # (centre, size) of each sole box, right then left
    support_polygon: List[Point]          # closed: the first point again at the end
    cells: List[Point]                    # contract order, on the ground
    forces: List[float]                   # [N] the corner forces, contract order
    P_cop: Optional[float]                # eq. (18) [m]
    body_cog: Point


def scene(robot, q: Sequence[float], F: Sequence[float]) -> Scene:
    """The scene of joint positions q [rad] (description order) and corner forces F [N]."""
    p = frontal_points(robot, q)
    ra, rh, lh, la = (p[k] for k in ('right_ankle', 'right_hip', 'left_hip', 'left_ankle'))

    def w(xz) -> Point:
        return (float(xz[0]), 0.0, float(xz[1]))
    segments = [(w(ra), w(rh)), (w(rh), w(lh)), (w(lh), w(la))]
    feet = []
    for ankle_x, box in zip((-robot.x_f, robot.x_f), robot.foot_boxes):
        if box is not None:
            size, origin = box
            feet.append(((ankle_x + origin[0], origin[1], origin[2]), tuple(size)))
    xs = np.array(robot.cell_world_x)
    if feet:
        x0 = min(c[0] - 0.5 * s[0] for c, s in feet)
        x1 = max(c[0] + 0.5 * s[0] for c, s in feet)
        y0 = min(c[1] - 0.5 * s[1] for c, s in feet)
        y1 = max(c[1] + 0.5 * s[1] for c, s in feet)
    else:                                    # no sole boxes: the line between the outer cells
        x0, x1, y0, y1 = float(xs.min()), float(xs.max()), 0.0, 0.0
    polygon = [(x0, y0, 0.0), (x1, y0, 0.0), (x1, y1, 0.0), (x0, y1, 0.0), (x0, y0, 0.0)]
    cells = [(float(x), 0.0, 0.0) for x in xs]
    cog = w(0.5 * (np.asarray(rh) + np.asarray(lh)))
    return Scene(segments, feet, polygon, cells, [float(f) for f in F],
                 measured_cop(robot, F), cog)
