"""Where moving echoes lay on the sonar grid (not in the paper).

A mixin of agents/nav/grid.py's `SonarGrid`: `integrate` hands it each scan's echoes that
the planner calls moving (agents/nav/freespace.py's `EmptySpace.moving`), and the route
(agents/nav/route.py, "No headway") asks which walls stand where something moving lay
lately and the sonar has not hit since: most likely a robot that stopped there (long
enough to become a wall) and has left while this robot was out of range.

What we chose:

- The cell of each moving echo (on its beam's axis) and the eight round it (a robot's
  body spans two or three cells) note the scan, in and out of the window: one note per
  scan, arrays of absolute cells, so they outlive the window's growth. Not where a wall
  stands already: a robot that drives along a wall does not make it one that moved (door
  9083: a gap opened where one robot had passed, and the other went back to look).
- Notes older than `moved_keep` scans are dropped as new ones come. (A dict by cell, as
  first written, cost 54 us a scan in a circle swap, 10 % of the route's update: a Python
  tuple per cell; the arrays cost a few numpy calls.)
"""

from __future__ import annotations

import collections

import numpy as np
import numpy.typing as npt

# a cell and the eight round it, as (di, dj) offsets: (2, 9)
_AROUND = np.array([(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)]).T


class GridMoved:
    """Notes of moving echoes on a grid window (module docstring)."""

    res: float
    i0: int
    j0: int
    nx: int
    ny: int
    pulse: int  # scans integrated so far
    occupied: npt.NDArray[np.bool_]  # (nx, ny)
    hit_at: npt.NDArray[np.int64]  # (nx, ny) scan of each cell's last hit
    moved_keep: int  # [scans] how long a note counts (0: none are taken)
    # one note per scan with moving echoes: (scan, absolute i (K,), absolute j (K,))
    _notes: collections.deque[tuple[int, npt.NDArray[np.int64], npt.NDArray[np.int64]]]

    @property
    def moved(self) -> dict[tuple[int, int], int]:
        """Absolute cell (i, j) -> the last scan, within `moved_keep`, that noted it (for
        inspection; the route reads `moved_unseen`)."""
        old = self.pulse - self.moved_keep
        out: dict[tuple[int, int], int] = {}
        for t, i, j in self._notes:
            if t >= old:
                out.update(dict.fromkeys(zip(i.tolist(), j.tolist(), strict=True), t))
        return out

    def _note_moving(
        self,
        xy: npt.NDArray[np.float64],
        heading: npt.NDArray[np.float64],
        r: npt.NDArray[np.float64],
        moving: npt.NDArray[np.bool_],
    ) -> None:
        """Note this scan at the cell of each `moving` (S,) echo — on its beam's axis, at
        range `r` (S,) [m] from the beam's origin `xy` (2, S) [m] along `heading` (S,)
        [rad] — and at the eight round it, but not where a wall stands already (module
        docstring)."""
        notes = self._notes
        while notes and notes[0][0] < self.pulse - self.moved_keep:
            notes.popleft()
        if not moving.any():
            return
        m = moving.nonzero()[0]
        e = np.empty((2, m.size))  # the echoes, x and y side by side: one call per step
        np.cos(heading[m], out=e[0])
        np.sin(heading[m], out=e[1])
        e *= r[m]
        e += xy[:, m]
        e /= self.res
        c = np.floor(e, out=e).astype(np.int64)
        ij = (c[:, :, None] + _AROUND[:, None, :]).reshape(2, -1)  # with the eight round each
        ab = ij - np.array([[self.i0], [self.j0]])
        ok = ab.view(np.uint64) < np.array([[self.nx], [self.ny]], dtype=np.uint64)
        inside = ok[0] & ok[1]  # 0 <= a < nx, 0 <= b < ny
        flat = ab[0] * self.ny + ab[1]
        flat[~inside] = 0
        keep = ~(self.occupied.reshape(-1)[flat] & inside)
        notes.append((self.pulse, ij[0][keep], ij[1][keep]))

    def moved_unseen(self, unhit: int) -> npt.NDArray[np.bool_]:
        """(nx * ny,) the window's cells where a moving echo lay within `moved_keep` scans
        and no echo has hit for more than `unhit` scans: something moving stood there, and
        the sonar has not seen it there since."""
        out = np.zeros(self.nx * self.ny, dtype=bool)
        old = self.pulse - self.moved_keep
        kept = [(i, j) for t, i, j in self._notes if t >= old]
        if kept:
            a = np.concatenate([i for i, _ in kept]) - self.i0
            b = np.concatenate([j for _, j in kept]) - self.j0
            inside = (a >= 0) & (a < self.nx) & (b >= 0) & (b < self.ny)
            out[a[inside] * self.ny + b[inside]] = True
        out &= self.hit_at.reshape(-1) < self.pulse - unhit
        return out
