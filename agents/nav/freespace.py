"""Which echoes are of something that moved: echoes inside space the robot's own sonar saw
empty a moment ago (not in the paper).

A sonar reading r says more than "an echo at r": nothing lies nearer than r anywhere in
that transducer's beam (its cone, `beam_width` wide; for an ideal ray, within `lateral`
[m] of its axis). Keep the last readings as such empty sectors, every `every`-th pulse over
`window` pulses. An echo of the static map can never lie inside one of them (that reading
would have been shorter), so an echo that does is of something that moved there: another
robot or a mover. With the cone the echo's place across the beam is unknown, so the test
asks it of every point of the echo's arc (the points at its range across the cone,
`arc_step` [m] apart at `arc_range` [m]: a fixed number of samples per arc): only when
all are inside past empty sectors is the echo "moving".
`slack` [m] keeps points within it of a sector's end out (range noise, and the arc's
samples next to a wall, a hair in front of it); an ideal ray's strip needs more, `ray_slack`
[m], or a ray that grazes a wall would seem to see through the echoes of its neighbours.

The test errs on the safe side: an echo of something that stopped where it was never seen
empty, or at the edge of what the robot has looked at, counts as static.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import numpy.typing as npt

from vtpc.agents.nav.readings import clipped
from vtpc.protocol.types import BoolArray, FloatArray


class EmptySpace:
    """Past empty sectors and the moving-echo test (module docstring)."""

    def __init__(
        self,
        sonar_poses: npt.ArrayLike,
        max_range: float,
        beam_width: float,
        window: int = 40,  # [pulses]
        every: int = 4,  # [pulses]
        slack: float = 0.05,  # [m]
        ray_slack: float = 0.3,  # [m]
        lateral: float = 0.05,  # [m] half-width of an ideal ray's empty strip
        arc_step: float = 0.15,  # [m]
        arc_range: float = 2.0,  # [m] (nearer arcs are sampled more densely, farther ones less)
    ) -> None:
        self.sonar_poses = np.asarray(sonar_poses, dtype=float).reshape(-1, 3)
        self._sonar_cols = tuple(np.ascontiguousarray(self.sonar_poses.T))  # x, y, heading
        self.max_range = float(max_range)
        self.half = 0.5 * float(beam_width)
        self.every, self.lateral, self.arc_step = every, lateral, arc_step
        self.slack = slack if self.half > 0.0 else ray_slack
        self._past: deque[FloatArray] = deque(maxlen=max(1, window // every))
        self._stack: FloatArray | None = None  # (5, B) the kept sectors side by side
        self._rows: tuple[FloatArray, ...] = ()  # its rows: ox, oy, ux, uy, reach² (B,) each
        self._tan2 = math.tan(self.half) ** 2
        # the echo arc's sample offsets [rad]: `arc_step` apart at `arc_range`, the axis
        # alone for an ideal ray
        n_arc = max(1, math.ceil(2.0 * self.half * arc_range / arc_step) + 1)
        self._arc = np.linspace(-self.half, self.half, n_arc) if n_arc > 1 else np.zeros(1)
        self._arc_ends = self._arc[[0, -1]] if n_arc > 1 else self._arc
        self._pulse = 0

    def _beams(self, pose: npt.ArrayLike, ranges: npt.ArrayLike) -> FloatArray:
        """(S, 4) origin x, y [m], heading [rad], range [m] of each beam (world frame)."""
        x, y, th = np.asarray(pose, dtype=float).reshape(3).tolist()
        sx, sy, sh = self._sonar_cols
        c, s = math.cos(th), math.sin(th)
        out = np.empty((sx.shape[0], 4))
        out[:, 0] = x + c * sx - s * sy
        out[:, 1] = y + s * sx + c * sy
        out[:, 2] = th + sh
        out[:, 3] = clipped(ranges, 0.0, self.max_range)
        return out

    def seen_empty(self, pts: npt.ArrayLike) -> BoolArray:
        """(P,) whether each point (P, 2) [m] lies inside some kept empty sector."""
        p = np.asarray(pts, dtype=float).reshape(-1, 2)
        if self._stack is None or p.shape[0] == 0:
            return np.zeros(p.shape[0], dtype=bool)
        return self._inside(p[:, 0:1], p[:, 1:2])

    def _inside(self, px: FloatArray, py: FloatArray) -> BoolArray:
        """(P,) `seen_empty` of the points (P, 1) `px`, `py` [m], with sectors kept."""
        ox, oy, ux, uy, reach2 = self._rows  # (B,) each
        # (P, B) each; in place where a temporary would be (the same operations in the same
        # order: along = dx·ux + dy·uy, across = dx·uy - dy·ux, dx² + dy² < reach²)
        dx = px - ox
        dy = py - oy
        along = dx * ux
        tmp = dy * uy
        along += tmp
        across = dx * uy
        np.multiply(dy, ux, out=tmp)
        across -= tmp
        np.multiply(dx, dx, out=dx)
        np.multiply(dy, dy, out=dy)
        dx += dy
        inside = dx < reach2
        inside &= along > 0.0
        if self.half > 0.0:
            np.multiply(across, across, out=across)
            np.multiply(along, along, out=along)
            along *= self._tan2
            inside &= across <= along
        else:
            inside &= np.abs(across) <= self.lateral
        seen: BoolArray = np.asarray(inside.any(axis=1))  # (typed as an array)
        return seen

    def _arc_points(self, b: FloatArray, offsets: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(K, A) x, y [m] of the arc points at `offsets` (A,) [rad] of the beams `b` (K, 4)
        (`_beams` rows): each at its beam's range, its heading plus the offset."""
        ang = b[:, 2:3] + offsets
        return b[:, 0:1] + b[:, 3:4] * np.cos(ang), b[:, 1:2] + b[:, 3:4] * np.sin(ang)

    def _all_seen(self, b: FloatArray) -> BoolArray:
        """(E,) whether every point of the echo arc of each beam of `b` (E, 4) lies inside
        some kept empty sector: the arcs' two ends first, the points between only on the
        arcs whose ends both passed. Most echoes (of walls) fail at an end, so the (points x
        sectors) test runs on about half the points, and their arcs' middles are never
        computed; each point is the same number, and its test the same arithmetic, as on
        all of them at once, so the answer is too."""
        ok: BoolArray = self._seen_rows(*self._arc_points(b, self._arc_ends))
        rows = ok.nonzero()[0]
        if rows.size and self._arc.size > 2:
            ok[rows] = self._seen_rows(*self._arc_points(b[rows], self._arc[1:-1]))
        return ok

    def _seen_rows(self, px: FloatArray, py: FloatArray) -> BoolArray:
        """(E,) whether all points of each row of (E, K) `px`, `py` lie in seen-empty space."""
        seen = self._inside(px.reshape(-1, 1), py.reshape(-1, 1))
        out: BoolArray = np.asarray(seen.reshape(px.shape).all(axis=1))
        return out

    def _keep(self, beams: FloatArray) -> None:
        """Keep this scan's sectors (those that reach beyond the slack) for later tests."""
        reach = beams[:, 3] - self.slack
        ok = reach > 0.0
        b = beams[ok]
        self._past.append(
            np.stack([b[:, 0], b[:, 1], np.cos(b[:, 2]), np.sin(b[:, 2]), reach[ok] ** 2])
        )
        self._stack = np.concatenate(list(self._past), axis=1) if self._past else None
        self._rows = tuple(self._stack) if self._stack is not None else ()

    def moving(self, pose: npt.ArrayLike, ranges: npt.ArrayLike) -> BoolArray:
        """(S,) for each beam: an echo whose whole arc lies in space seen empty (module
        docstring); then this scan joins the kept sectors. Beams without an echo: False."""
        beams = self._beams(pose, ranges)
        echo = beams[:, 3] < self.max_range
        out = np.zeros(beams.shape[0], dtype=bool)
        if echo.any() and self._stack is not None:
            out[echo] = self._all_seen(beams[echo])
        if self._pulse % self.every == 0:
            self._keep(beams)
        self._pulse += 1
        return out
