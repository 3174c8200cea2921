"""Which cells of the sonar grid one scan speaks for: the cells a cone sees empty and the
cell of each echo (not in the paper).

A mixin of agents/nav/grid.py's `SonarGrid`, whose `integrate` applies misses to the first
and hits to the second (its docstring, "Occupancy from sonar"). Every method reads only the
window (`res`, `i0`, `j0`, `nx`, `ny`), the beam model (`beam_width`, the echo arc `_arc`,
`sure_range`) and the evidence so far (`occupied`, `carved`, `pulse`).

What we chose:

- Carving: an ideal ray carves every cell its samples fall in. A cone carves a sub-ray
  sample's cell only when the cell's *centre* lies inside the beam's cone and nearer than
  the reading less `CENTRE_SLACK` (`_free_cells`): a sample near a wall seen at a grazing
  angle may share a cell with it, and would wear the wall away.
- Placing an echo (`_hit_cells`): an ideal ray's echo lies on its axis. A cone's echo lies
  somewhere on its arc: it credits the arc's occupied cells when it has any (a wall already
  on the map), else the arc cell nearest the axis that no beam has seen empty in the last
  `RECENT` scans (none if every one has: something moving).
- Far echoes (`sure_range` > 0, `vtpc-nav`): a cone echo farther than `sure_range` only
  confirms cells already occupied on its arc and places no new wall. A far arc is wide
  (0.63 m at 1.2 m for 30°), and in a corridor the front cones' echo is the side walls at
  the cone's edge, 1.9 m ahead in a 1.6 m corridor: put on the axis, it was a wall across
  the corridor, a step ahead of the robot at every pulse. Walls are placed as the robot
  comes within `sure_range` of them, where the arc is narrow.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from vtpc.protocol.types import FloatArray

RECENT = 40  # [scans taken in] a cell seen empty this recently holds no new wall
CENTRE_SLACK = 0.05  # [m] a cone carves cells whose centre is this much nearer than its echo


def sub_rays(beam_width: float, rays: int) -> FloatArray:
    """(R,) [rad] heading offsets of the sub-rays that carve one beam's cone: `rays` spread
    evenly over [-beam_width/2, beam_width/2], or the axis alone for an ideal ray."""
    if beam_width <= 0.0 or rays <= 1:
        return np.zeros(1)
    return np.linspace(-0.5 * beam_width, 0.5 * beam_width, rays)


def echo_arc(beam_width: float, max_range: float, resolution: float) -> FloatArray:
    """(A,) [rad] heading offsets of the points an echo may lie at across its cone, at most
    half a cell apart at full range, sorted nearest the axis first (the axis alone for an
    ideal ray)."""
    n_arc = math.ceil(max_range * beam_width / (0.5 * resolution)) + 1 if beam_width else 1
    arc = np.linspace(-0.5 * beam_width, 0.5 * beam_width, n_arc) if n_arc > 1 else np.zeros(1)
    out: FloatArray = arc[np.argsort(np.abs(arc), kind="stable")]
    return out


class GridBeams:
    """The cells a scan carves and hits (module docstring)."""

    res: float
    i0: int
    j0: int
    nx: int
    ny: int
    beam_width: float  # [rad] full cone width; 0 = ideal rays
    sure_range: float  # [m] a cone echo farther than this only confirms walls (0: none)
    _arc: FloatArray  # `echo_arc`
    occupied: npt.NDArray[np.bool_]  # (nx, ny)
    carved: npt.NDArray[np.int64]  # (nx, ny) scan of each cell's last miss
    pulse: int  # scans integrated so far

    def _free_cells(
        self,
        f: npt.NDArray[np.float64],
        o: npt.NDArray[np.float64],
        hc: npt.NDArray[np.float64],
        reach: npt.NDArray[np.float64],
    ) -> npt.NDArray[np.int64]:
        """The window cells under the cone samples `f` (2, R, N) [m] (sub-ray, sample) whose
        *centre* lies in the sample's cone (from `o` (2, N) [m], heading's cos and sin
        `hc` (2, N)) nearer than `reach` (N,) [m], its reading less `CENTRE_SLACK`: no
        obstacle's inside is ever there, while a sample near a wall seen at a grazing angle
        may share a cell with it (and would wear the wall away)."""
        fl = f / self.res
        np.floor(fl, out=fl)  # (2, R, N) each sample's cell, as floats (exact integers)
        c = fl + 0.5  # (the same numbers as the int64 cell + 0.5)
        c *= self.res
        c -= o[:, None, :]  # (2, R, N) cell centre from the origin
        cx, cy = c[0], c[1]
        ch, sh = hc[0], hc[1]
        along = cx * ch + cy * sh
        across = np.abs(cy * ch - cx * sh)
        free = (np.hypot(cx, cy) < reach) & (across <= along * math.tan(0.5 * self.beam_width))
        i = fl[0][free].astype(np.int64)  # the free samples' cells
        i -= self.i0
        j = fl[1][free].astype(np.int64)
        j -= self.j0
        ok = (i.view(np.uint64) < self.nx) & (j.view(np.uint64) < self.ny)
        out: npt.NDArray[np.int64] = i[ok] * self.ny + j[ok]
        return out

    def _hit_cells(
        self,
        o: npt.NDArray[np.float64],
        heading: npt.NDArray[np.float64],
        r: npt.NDArray[np.float64],
    ) -> tuple[npt.NDArray[np.int64], dict[int, tuple[float, float]]]:
        """Cells to credit with a hit for echoes at range `r` of beams from `o` (2, H) [m]
        along `heading` (module docstring, "Occupancy"): the axis cell of an ideal ray; for
        a cone, the occupied cells of the echo's arc when it has any (the echo is one already
        on the map), else the arc cell nearest the axis that no beam has seen empty in the
        last `RECENT` pulses (none if every one has: something moving). Also where in each
        newly credited cell the echo lies [m] (the point that cell's discs are drawn round).

        x and y go through one (2, H, A) array each step, and array methods stand for the
        numpy functions that wrap them: at 16 x 22 points a call costs more than its
        arithmetic (the numbers are the same)."""
        ox, oy = o[0], o[1]
        if self._arc.size == 1:
            ex, ey = ox + np.cos(heading) * r, oy + np.sin(heading) * r
            i = np.floor(ex / self.res).astype(np.int64) - self.i0
            j = np.floor(ey / self.res).astype(np.int64) - self.j0
            ok = (i >= 0) & (i < self.nx) & (j >= 0) & (j < self.ny)
            flat1: npt.NDArray[np.int64] = i[ok] * self.ny + j[ok]
            where = dict(
                zip(flat1.tolist(), zip(ex[ok].tolist(), ey[ok].tolist(), strict=True), strict=True)
            )
            return flat1, where
        ang = heading[:, None] + self._arc[None, :]  # (H, A), arc offsets sorted by |offset|
        e = np.empty((2, *ang.shape))  # (2, H, A) the arcs' points: origin + r (cos, sin)
        np.cos(ang, out=e[0])
        np.sin(ang, out=e[1])
        e *= r[:, None]
        e += o[:, :, None]
        fl = e / self.res
        np.floor(fl, out=fl)
        ij = fl.astype(np.int64)
        ij -= np.array([self.i0, self.j0]).reshape(2, 1, 1)
        inside = ij.view(np.uint64) < np.array([self.nx, self.ny], dtype=np.uint64).reshape(2, 1, 1)
        ok = inside[0] & inside[1]  # 0 <= i < nx, 0 <= j < ny
        flat = ij[0] * self.ny
        flat += ij[1]
        flat[~ok] = 0
        occ = self.occupied.reshape(-1)[flat]
        occ &= ok
        known = occ.any(axis=1)  # (H,)
        cand = self.carved.reshape(-1)[flat] < self.pulse - RECENT  # not seen empty lately
        cand &= ok
        cand[known] = False
        if self.sure_range > 0.0:  # a far echo's arc is too wide to place a new wall on
            cand[r > self.sure_range] = False
        first = cand.argmax(axis=1)  # the candidate nearest the axis
        rows = cand.any(axis=1).nonzero()[0]
        at = first[rows]
        new = flat[rows, at]
        cells: npt.NDArray[np.int64] = np.concatenate((flat[occ], new))  # known rows' first
        px, py = e[:, rows, at].tolist()
        return cells, dict(zip(new.tolist(), zip(px, py, strict=True), strict=True))

    def _cells(
        self, xs: npt.NDArray[np.float64], ys: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.int64]:
        """Flat indices (repeats kept) of the cells holding points (xs, ys) [m] inside the
        window."""
        i = np.floor(xs / self.res).astype(np.int64) - self.i0
        j = np.floor(ys / self.res).astype(np.int64) - self.j0
        ok = (i >= 0) & (i < self.nx) & (j >= 0) & (j < self.ny)
        flat: npt.NDArray[np.int64] = i[ok] * self.ny + j[ok]
        return flat
