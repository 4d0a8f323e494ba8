"""What the pybullet window draws over the robot with ``gui`` (debug lines): the measured CoP
(eq. 18 of the four cells the sim publishes), an arrow per corner force and the external force
on the body CoG. The lines are computed here (no pybullet); :class:`GuiOverlay` draws them at
about 30 Hz of sim time, replacing the previous frame's lines."""

from typing import List, Optional, Sequence, Tuple

from cop_balance_msgs_py.contract import FORCE_ARROW_SCALE as FORCE_SCALE

Line = Tuple[Tuple[float, float, float], Tuple[float, float, float], Tuple[float, float, float]]
ORANGE, RED, PURPLE = (1.0, 0.55, 0.0), (0.85, 0.1, 0.1), (0.6, 0.2, 0.8)


def overlay_lines(cell_world_x: Sequence[float], F: Sequence[float],
                  body: Sequence[float], external: Tuple[float, float]) -> List[Line]:
    """(from, to, colour) of the corner-force arrows (up from each cell, FORCE_SCALE m per N),
    the CoP (a red vertical tick at eq. 18's x; none without load) and the external force
    (F_x, F_y) [N] from the body CoG ``body`` (none when zero)."""
    lines: List[Line] = [((x, 0.0, 0.0), (x, 0.0, FORCE_SCALE * f), ORANGE)
                         for x, f in zip(cell_world_x, F)]
    total = sum(F)
    if total > 1e-6:
        P = sum(f * x for f, x in zip(F, cell_world_x)) / total
        lines.append(((P, -0.05, 0.0), (P, -0.05, 0.05), RED))
    if external != (0.0, 0.0):
        b = tuple(body)
        lines.append((b, (b[0] + FORCE_SCALE * external[0], b[1],
                          b[2] + FORCE_SCALE * external[1]), PURPLE))
    return lines


class GuiOverlay:
    """Debug lines of :func:`overlay_lines` in a pybullet GUI client."""

    PERIOD = 1.0 / 30.0    # [s] of sim time

    def __init__(self, p, client: int) -> None:
        self._p, self._client = p, client
        self._ids: List[int] = []
        self._next: Optional[float] = None

    def draw(self, t: float, lines: List[Line]) -> None:
        if self._next is not None and t < self._next:
            return
        self._next = t + self.PERIOD
        p, c = self._p, self._client
        for k, (a, b, color) in enumerate(lines):
            replace = self._ids[k] if k < len(self._ids) else -1
            uid = p.addUserDebugLine(a, b, color, lineWidth=3, replaceItemUniqueId=replace,
                                     physicsClientId=c)
            if k < len(self._ids):
                self._ids[k] = uid
            else:
                self._ids.append(uid)
        for uid in self._ids[len(lines):]:     # the CoP or the external force went away
            p.removeUserDebugItem(uid, physicsClientId=c)
        del self._ids[len(lines):]
