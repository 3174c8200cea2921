"""Straight ways on the sonar grid: which cells a segment crosses, and whether it keeps out of
the walls' covers (not in the paper).

A mixin of agents/nav/grid.py's `SonarGrid`: every test reads only the window (`res`,
`i0`, `j0`, `nx`, `ny`) and the cover counts (`hard`, `hard_t`, `soft`), sampling a
segment every half cell in plain floats (a segment is a few dozen samples: an array per
test costs more than its arithmetic). The route (agents/nav/route.py) asks them for its
way-point (`in_sight`) and its lane (`_clear`, `_walled`); the planner asks whether the
robot stands between walls (`walled`) and for a way-point turned into sight
(`turned_into_sight`).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from vtpc.protocol.types import FloatArray


class GridSight:
    """Segment tests on a grid's covers (module docstring)."""

    res: float
    i0: int
    j0: int
    nx: int
    ny: int
    hard: list[int]  # cover counts, one per cell (agents/nav/grid.py)
    hard_t: list[int]
    soft: list[int]

    def _at(self, x: float, y: float) -> int:
        """`_cell` of (x, y) [m] where `_inside` holds, else -1: one floor per axis for both."""
        i = math.floor(x / self.res) - self.i0
        j = math.floor(y / self.res) - self.j0
        return i * self.ny + j if 0 <= i < self.nx and 0 <= j < self.ny else -1

    def walled(self, pose: npt.NDArray[np.float64], reach: float = 1.6) -> bool:
        """Whether the robot at `pose` (3,) stands between walls: hard cover within `reach`
        [m] on both sides, square to its heading (a corridor, a channel; not open ground)."""
        th = float(pose[2])
        return self._walled(pose[:2], np.array([math.sin(th), -math.cos(th)]), reach)

    def _walled(
        self, p: npt.NDArray[np.float64], right: npt.NDArray[np.float64], reach: float
    ) -> bool:
        """Whether cells under a wall's (or the fence's) hard cover lie within `reach` [m]
        of `p` (2,) [m] both along the unit vector `right` (2,) and against it."""
        n = math.ceil(reach / (0.5 * self.res))
        px, py, rx, ry = float(p[0]), float(p[1]), float(right[0]), float(right[1])
        hard, at = self.hard, self._at
        for side in (1.0, -1.0):
            for k in range(1, n + 1):
                f = side * (k * 0.5 * self.res)  # plain floats: no array per sample
                c = at(px + f * rx, py + f * ry)
                if c < 0:
                    return False
                if hard[c]:
                    break
            else:
                return False
        return True

    def _samples(self, a: tuple[float, float], b: tuple[float, float]) -> list[int]:
        """The cell (-1: outside the window) of every half-cell sample of the segment
        `a`-`b` [m], `a` first and `b` last."""
        n = max(1, math.ceil(math.dist(a, b) / (0.5 * self.res)))
        ax, ay = a
        dx, dy = b[0] - ax, b[1] - ay
        at = self._at  # plain floats: no array per sample
        return [at(ax + dx * (k / n), ay + dy * (k / n)) for k in range(n + 1)]

    def in_sight(self, a: tuple[float, float], b: npt.ArrayLike, wide: bool = False) -> bool:
        """Whether the segment `a`-`b` [m], sampled every half cell, crosses no cell under
        hard or transient cover (`wide`: or soft cover) once it has left any it starts in (a
        robot that came within its radius of a wall may still head away from it), and stays
        inside the window."""
        hard, hard_t, soft = self.hard, self.hard_t, self.soft
        out = False  # left the hard cover the segment starts in
        out_soft = False  # ... the soft cover (every hard disc lies in a soft one)
        for c in self._samples(a, _xy(b)):
            if c < 0:
                return False
            covered = bool(hard[c] or hard_t[c])
            if covered and out:
                return False
            out = out or not covered
            if wide:
                if soft[c] and out_soft:
                    return False
                out_soft = out_soft or not soft[c]
        return True

    def turned_into_sight(
        self, pos: npt.ArrayLike, point: npt.ArrayLike, toward: npt.ArrayLike, steps: int = 8
    ) -> FloatArray | None:
        """`point` (2,) [m] turned about `pos` (2,) towards the direction of `toward` (2,),
        in `steps` equal steps of the angle between them (the shorter way round), until the
        straight way from `pos` to it is `in_sight`; its distance from `pos` stays. The
        first such point, or None if none is (`toward`'s own direction included)."""
        here = _xy(pos)
        px, py = _xy(point)
        n = math.hypot(px - here[0], py - here[1])
        if n == 0.0:
            return None
        tx, ty = _xy(toward)
        a0 = math.atan2(py - here[1], px - here[0])
        turn = math.remainder(math.atan2(ty - here[1], tx - here[0]) - a0, math.tau)
        for k in range(1, steps + 1):
            a = a0 + turn * k / steps
            q = (here[0] + n * math.cos(a), here[1] + n * math.sin(a))
            if self.in_sight(here, q):
                return np.array(q)
        return None

    def _clear(self, a: npt.ArrayLike, b: npt.ArrayLike) -> bool:
        """Whether the segment `a`-`b` (2,) [m], sampled every half cell, lies inside the
        window on cells no hard, transient or soft disc covers."""
        hard, hard_t, soft = self.hard, self.hard_t, self.soft
        return not any(
            c < 0 or hard[c] or hard_t[c] or soft[c] for c in self._samples(_xy(a), _xy(b))
        )


def _xy(p: npt.ArrayLike) -> tuple[float, float]:
    """A point (2,) [m] as two plain floats."""
    a = np.asarray(p, dtype=float).reshape(2)
    return float(a[0]), float(a[1])
