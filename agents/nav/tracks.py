"""Moving echoes: clusters of this pulse's echo points tracked from pulse to pulse, each with
a velocity estimate (not in the paper).

The agent knows its own pose (the paper's perfect odometry), so echo points are taken to
the world frame before tracking: the robot's own motion is compensated by construction,
and a static surface's echoes stay put (up to sliding along the surface as the nearest
point moves with the robot).

Per pulse:
1. Cluster: echo points closer than `link` [m] to one another form one object (single
   linkage; 16 points at most, so a plain loop).
2. Associate: each cluster goes to the nearest track whose predicted position lies within
   `gate` [m], nearest pairs first; the rest start new tracks (velocity 0).
3. Filter: an alpha-beta filter on the cluster centroid, gains `alpha`, `beta` per pulse.
   A track unseen for `max_miss` pulses is dropped.

`vtpc-nav` feeds it only the echoes agents/nav/freespace.py finds moving: a static
surface's echoes, whose nearest point slides along with the robot and whose cluster changes
as beams come and go, would make velocities of their own. Cone echoes still jitter round a
body, hence the slow velocity gain (`beta`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from vtpc.protocol.types import FloatArray

CONFIRMED = 3  # [pulses] a track seen this often has a velocity worth acting on


@dataclass
class Track:
    id: int
    pos: FloatArray  # (2,) [m] filtered centroid, world frame
    vel: FloatArray  # (2,) [m/s]
    near: FloatArray  # (2,) [m] this pulse's point of the cluster nearest to the robot
    seen: int = 1  # pulses with an associated cluster
    missed: int = 0  # pulses since the last one
    # [m] this pulse's points (x, y) of the cluster (empty: `near` stands for them)
    points: list[list[float]] = field(default_factory=list)

    @property
    def speed(self) -> float:
        return math.hypot(float(self.vel[0]), float(self.vel[1]))


def clusters(points: npt.ArrayLike, link: float) -> list[list[int]]:
    """Single-linkage groups of `points` (E, 2) [m] closer than `link` [m], in index order."""
    pts: list[list[float]] = np.asarray(points, dtype=float).reshape(-1, 2).tolist()
    n = len(pts)
    label = list(range(n))

    def root(a: int) -> int:
        while label[a] != a:
            label[a] = label[label[a]]
            a = label[a]
        return a

    l2 = link * link
    for i in range(n):
        xi, yi = pts[i]
        for j in range(i + 1, n):
            dx, dy = pts[j][0] - xi, pts[j][1] - yi
            if dx * dx + dy * dy < l2:
                ri, rj = root(i), root(j)
                if ri != rj:
                    label[max(ri, rj)] = min(ri, rj)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(root(i), []).append(i)
    return list(groups.values())


def _centroid(pts: list[list[float]]) -> tuple[float, float]:
    """The mean of `pts` (x, y) [m] as numpy's `mean(axis=0)` takes it: the first point, the
    others added in order, over their number."""
    sx, sy = pts[0]
    for x, y in pts[1:]:
        sx += x
        sy += y
    return sx / len(pts), sy / len(pts)


class EchoTracker:
    """Tracks of this robot's echoes (module docstring); deterministic, state per pulse."""

    def __init__(
        self,
        dt: float,
        link: float = 0.35,  # [m]
        gate: float = 0.45,  # [m]
        alpha: float = 0.5,  # [-]
        beta: float = 0.05,  # [-]
        max_miss: int = 4,  # [pulses]
    ) -> None:
        self.dt, self.link, self.gate = dt, link, gate
        self.alpha, self.beta, self.max_miss = alpha, beta, max_miss
        self.tracks: list[Track] = []
        self._next = 0

    def update(self, points: npt.ArrayLike, robot: npt.ArrayLike) -> list[Track]:
        """Advance one pulse with this scan's world-frame echo `points` (E, 2) [m] seen from
        `robot` (2,) [m]; returns the live tracks."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        here = np.asarray(robot, dtype=float).reshape(2)
        if pts.shape[0] == 0 and not self.tracks:
            return self.tracks
        groups = clusters(pts, self.link)
        rows: list[list[float]] = pts.tolist()
        # [m] each point's distance to the robot, for `_attach`: one np.hypot for all (it
        # gives each element the same number whatever array it is in)
        dist: list[float] = np.hypot(*(pts - here).T).tolist()
        # plain floats, the same arithmetic as numpy's on the (2,) vectors: a cluster's
        # centroid is its points summed in order over their number (`mean(axis=0)`)
        cents = [_centroid([rows[i] for i in g]) for g in groups]
        dt, alpha, gain = self.dt, self.alpha, self.beta / self.dt
        pred = [
            (float(t.pos[0]) + float(t.vel[0]) * dt, float(t.pos[1]) + float(t.vel[1]) * dt)
            for t in self.tracks
        ]
        pairs = []
        g2 = self.gate * self.gate
        for ci, (cx, cy) in enumerate(cents):
            for ti, (qx, qy) in enumerate(pred):
                d2 = (cx - qx) ** 2 + (cy - qy) ** 2
                if d2 <= g2:
                    pairs.append((d2, ci, ti))
        pairs.sort()
        used_c: set[int] = set()
        used_t: set[int] = set()
        for _d2, ci, ti in pairs:
            if ci in used_c or ti in used_t:
                continue
            used_c.add(ci)
            used_t.add(ti)
            t = self.tracks[ti]
            (cx, cy), (qx, qy) = cents[ci], pred[ti]
            rx, ry = cx - qx, cy - qy
            t.pos = np.array((qx + alpha * rx, qy + alpha * ry))
            t.vel = np.array((float(t.vel[0]) + gain * rx, float(t.vel[1]) + gain * ry))
            t.seen += 1
            t.missed = 0
            self._attach(t, pts, rows, groups[ci], dist)
        for ti, t in enumerate(self.tracks):
            if ti not in used_t:
                t.pos = np.array(pred[ti])
                t.missed += 1
        for ci, c in enumerate(cents):
            if ci not in used_c:
                t = Track(self._next, np.array(c), np.zeros(2), np.array(c))
                self._next += 1
                self._attach(t, pts, rows, groups[ci], dist)
                self.tracks.append(t)
        self.tracks = [t for t in self.tracks if t.missed <= self.max_miss]
        return self.tracks

    @staticmethod
    def _attach(
        t: Track, pts: FloatArray, rows: list[list[float]], group: list[int], dist: list[float]
    ) -> None:
        """`t.near`: the point of `group` (indices into `pts`, ascending) nearest the robot
        by `dist`, the first of equals (as np.argmin over the group's points picks it);
        `t.points`: all of them, from `rows` (`pts` as lists, which the tracker has already:
        no array per track and pulse)."""
        t.near = pts[min(group, key=dist.__getitem__)].copy()
        t.points = [rows[i] for i in group]
