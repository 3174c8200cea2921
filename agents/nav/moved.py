"""Where moving echoes lay on the sonar grid (not in the paper).

A mixin of agents/nav/grid.py's `SonarGrid`: `integrate` hands it each scan's echoes that
the planner calls moving (agents/nav/freespace.py's `EmptySpace.moving`), and the route
(agents/nav/route.py, "No headway") asks which walls stand where something moving lay
lately and the sonar has not hit since: most likely a robot that stopped there (long
enough to become a wall) and has left while this robot was out of range.

What we chose:

- The cell of each moving echo (on its beam's axis) and the eight round it (a robot's
  body spans two or three cells) note the scan, in and out of the window: `moved` is a
  dict by absolute cell, so it outlives the window's growth. Not where a wall stands
  already: a robot that drives along a wall does not make it one that moved (door 9083: a
  gap opened where one robot had passed, and the other went back to look).
- Entries older than `moved_keep` scans are dropped every `moved_keep` scans.
"""

from __future__ import annotations

import itertools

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
    moved: dict[tuple[int, int], int]  # absolute cell (i, j) -> scan of its last note

    def _note_moving(
        self,
        xy: npt.NDArray[np.float64],
        heading: npt.NDArray[np.float64],
        r: npt.NDArray[np.float64],
        moving: npt.NDArray[np.bool_],
    ) -> None:
        """Note this scan in `moved` at the cell of each `moving` (S,) echo — on its beam's
        axis, at range `r` (S,) [m] from the beam's origin `xy` (2, S) [m] along `heading`
        (S,) [rad] — and at the eight round it, but not where a wall stands already (module
        docstring)."""
        if self.pulse % self.moved_keep == 0:
            old = self.pulse - self.moved_keep
            self.moved = {c: t for c, t in self.moved.items() if t >= old}
        if not moving.any():
            return
        ex = xy[0, moving] + np.cos(heading[moving]) * r[moving]
        ey = xy[1, moving] + np.sin(heading[moving]) * r[moving]
        ci = np.floor(ex / self.res).astype(np.int64)
        cj = np.floor(ey / self.res).astype(np.int64)
        i = (ci[:, None] + _AROUND[0]).ravel()  # each echo's cell and the eight round it
        j = (cj[:, None] + _AROUND[1]).ravel()
        a, b = i - self.i0, j - self.j0
        inside = (a >= 0) & (a < self.nx) & (b >= 0) & (b < self.ny)
        wall = np.zeros(i.size, dtype=bool)
        wall[inside] = self.occupied.reshape(-1)[a[inside] * self.ny + b[inside]]
        cells = zip(i[~wall].tolist(), j[~wall].tolist(), strict=True)
        self.moved.update(zip(cells, itertools.repeat(self.pulse)))

    def moved_unseen(self, unhit: int) -> npt.NDArray[np.bool_]:
        """(nx * ny,) the window's cells where a moving echo lay within `moved_keep` scans
        and no echo has hit for more than `unhit` scans: something moving stood there, and
        the sonar has not seen it there since."""
        out = np.zeros(self.nx * self.ny, dtype=bool)
        old = self.pulse - self.moved_keep
        for (i, j), t in self.moved.items():
            a, b = i - self.i0, j - self.j0
            if t >= old and 0 <= a < self.nx and 0 <= b < self.ny:
                out[a * self.ny + b] = True
        out &= self.hit_at.reshape(-1) < self.pulse - unhit
        return out
