"""The robot's occupancy grid from its own sonar: evidence, the walls' covers and the window
they live in (not in the paper).

The grid of agents/nav/route.py's `SonarRoute`, which searches it with D* Lite (and
agents/nav/sight.py's straight-way tests on its covers). The robot knows only its task and
its scans: no map, no bounds.

What we chose:

- Grid: `resolution` = 0.2 m cells; each cell's entry weight (`_weights`) comes from the
  cover counts below, and the route hears of every cell whose weight may have changed.
- Occupancy from sonar. A beam's reading is the nearest echo inside its cone (the `ray`
  model: on its axis). Every cell the beam's cone passes (sampled every resolution/2 along
  `rays` sub-rays spread over the beam width; one sub-ray, the axis, for an ideal ray) up to
  one cell before its reading — or to the full range with no echo — gets one "miss"; the
  cell of the echo gets one "hit" of weight 3 (which cells, and what a far echo may place:
  agents/nav/beams.py; an ideal ray's echo is on its axis). Nothing lies nearer than
  the reading anywhere in the cone, so the whole cone is free up to it; where the echo lies
  across the cone is not known, and the axis is the likeliest place (a wider beam's
  neighbours carve the rest). Evidence is kept in [0, 8] and a cell is occupied at >= 2. One
  echo marks a cell at once; two to three beams through it clear it, so the trail of another
  robot fades once the sonars see through it. Misses are applied before hits within a scan.
- Inflation: a cell is blocked when an occupied cell's centre lies within `hard` (the robot
  radius unless given: the 5-cell cross at 0.2 m cells) of its centre, in the margin when
  one lies within radius + `inflation` (the 21-cell disc of radius 2.25 cells at 0.2 m).
  Entering a margin cell costs `SOFT_WEIGHT` times its length: allowed but dear. A hard
  margin would wall two robots in forever once they stop face to face, each inside the
  other's margin. With `near` > 0
  (`vtpc-nav`: 0.1 m) the margin's inner part, within radius + `near`, costs `NEAR_WEIGHT`:
  through a gap the route keeps to the middle where it can, not to the soft edge of a wall
  end that the robot then rounds 0.1 m off (and is held by). With `hard` under the radius
  the cells between the two are inner margin too: a cell's centre is up to 0.14 m from
  where the robot is in it, and a neck 0.65-0.75 m wide holds no row of centres 0.25 m
  from both sides. `hard_transient` does the same for transient cells only (`vtpc-nav`:
  0.15 m, the radius less half a cell): two robots passing in a corridor keep a route
  between them, while a fence of posts, whose echoes lie on the posts' faces 0.5-1 m
  apart, stays closed.
- Transient cells (`transient_scans` > 0, `vtpc-nav`): a cell that becomes occupied
  though some beam saw it empty within the last `transient_scans` scans taken in holds something
  that came there — a robot waiting in a corridor, a mover that stopped — not a wall no
  beam ever passed. Its hard disc weighs `TRANSIENT_WEIGHT` instead of ∞: the route still
  goes through (dearly) when that is the only way, and the robots meet there, where the
  traffic rule and the governor decide, instead of the route giving up. What stays there
  for `transient_hold` scans taken in is no longer passing by: it becomes a wall like any
  other (a corner or wall end first seen empty from afar would else keep a robot circling
  it, each lap through the 20x cells it keeps hitting).
- Extent: the search window is the box around start and goal grown by `margin` = 4 m (the
  sonar range) on every side, never beyond the task's `bounds` (the site's fence) when it
  has them: cells whose centre lies within the robot radius of the fence are blocked from
  the start (and within radius + inflation in the margin), so no route leaves the site or
  squeezes between the fence and a wall that meets it. The route grows the window (its
  margin doubles when no path exists inside it); `_window` then copies the evidence into
  the larger grid and counts every cover afresh.
- Unknown space (`unknown_weight` > 1, `vtpc-nav`): entering a cell no beam has carved or
  hit costs that much more, so of two ways the route takes the one the sonar has seen
  open — back through a door it saw, rather than round a wall end it never looked behind.
- Forgetting (`_forget_cells`, which the route calls when it has had no way out for a
  while): walls younger than a number of scans, and walls on cells some beam once saw
  empty, farther than a distance from the robot go back to unknown, their evidence,
  carving and covers with them.
- Moving echoes (`moved_keep` > 0, `vtpc-nav`: 60 s): where the planner's moving echoes
  lay is noted (agents/nav/moved.py), and every hit notes its scan (`hit_at`), so that the
  route can forget the walls where something moving stood and that the sonar has not seen
  since (agents/nav/route.py, "No headway").
"""

from __future__ import annotations

import collections
import math
from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

from vtpc.agents.nav.beams import CENTRE_SLACK, GridBeams, echo_arc, sub_rays
from vtpc.agents.nav.dstar_lite import INF
from vtpc.agents.nav.moved import GridMoved
from vtpc.agents.nav.readings import clipped
from vtpc.agents.nav.sight import GridSight

# Occupancy evidence and inflation (module docstring).
_HIT, _MISS, _EVIDENCE_MAX, _OCCUPIED = 3, 1, 8, 2
SOFT_WEIGHT = 5.0  # [-] entering a cell of the inflation margin costs 5x its length
NEAR_WEIGHT = 15.0  # [-] ... of its inner part (`near`), where the body all but touches
_NEVER = -(1 << 40)  # `carved` of a cell no beam has passed
TRANSIENT_WEIGHT = 20.0  # [-] entering a cell blocked only by transient cells


def _disc(r_cells: float) -> list[tuple[int, int]]:
    """Cell offsets (di, dj) with centres within `r_cells` [cells] of the centre cell."""
    reach = math.floor(r_cells)
    return [
        (di, dj)
        for di in range(-reach, reach + 1)
        for dj in range(-reach, reach + 1)
        if di * di + dj * dj <= r_cells * r_cells
    ]


class SonarGrid(GridBeams, GridMoved, GridSight):
    """The robot's occupancy grid and its walls' covers (module docstring)."""

    def __init__(
        self,
        start: npt.ArrayLike,
        goal: npt.ArrayLike,
        radius: float,
        sonar_poses: npt.ArrayLike,
        max_range: float,
        beam_width: float = 0.0,  # [rad] full cone width; 0 = ideal rays
        resolution: float = 0.2,  # [m] cell size
        inflation: float = 0.2,  # [m] added to the robot radius
        margin: float = 4.0,  # [m] the window around start and goal
        rays: int = 5,  # sub-rays per cone
        transient_scans: int = 0,  # [scans] see module docstring; 0 = every wall is hard
        transient_hold: int = 0,  # [scans] a transient cell occupied this long turns hard
        bounds: npt.ArrayLike | None = None,  # [m] xmin, ymin, xmax, ymax: the site's fence
        unknown_weight: float = 1.0,  # [-] entering a cell no beam has reached costs this
        exact: bool = False,  # draw a wall cell's discs round where its echo lay
        sure_range: float = 0.0,  # [m] a cone echo farther than this only confirms walls
        near: float = 0.0,  # [m] beyond the radius: the inner margin, dearer (0: none)
        hard: float | None = None,  # [m] blocked within this of an echo (None: `radius`)
        hard_transient: float | None = None,  # [m] ... of a transient one (None: `hard`)
        moved_keep: int = 0,  # [scans] where moving echoes lay is kept this long (0: not)
    ) -> None:
        self.moved_keep = moved_keep
        self._notes = collections.deque()  # where moving echoes lay, a note a scan (moved.py)
        self.sure_range = float(sure_range)
        self.near = float(near)
        self.exact = exact
        self.unknown_weight = float(unknown_weight)
        self.fence = None if bounds is None else np.asarray(bounds, dtype=float).reshape(4)
        self.transient_scans = transient_scans
        self.transient_hold = transient_hold
        self.goal = np.array(goal, dtype=float).reshape(2)
        self.start = np.array(start, dtype=float).reshape(-1)[:2].copy()
        self.sonar_poses = np.array(sonar_poses, dtype=float).reshape(-1, 3)
        self._sonar_cols = tuple(np.ascontiguousarray(self.sonar_poses.T))  # x, y, heading
        self.max_range = float(max_range)
        self.res = float(resolution)
        self.margin = float(margin)
        self.beam_width = float(beam_width)
        self._offsets = sub_rays(beam_width, rays)
        self._arc = echo_arc(self.beam_width, self.max_range, self.res)
        step = 0.5 * self.res
        self._t = step * np.arange(0, math.ceil(self.max_range / step) + 1)
        self.radius, self.inflation = float(radius), float(inflation)
        self.hard_r = float(radius if hard is None else hard)
        self.hard_tr = float(self.hard_r if hard_transient is None else hard_transient)
        self._hard = _disc(self.hard_r / self.res)  # centre there: the disc touches the echo
        self._hard_tr = _disc(self.hard_tr / self.res)
        self._soft = _disc((radius + inflation) / self.res)
        self._near = _disc((radius + near) / self.res) if near > 0.0 else []
        self.i0 = self.j0 = self.nx = self.ny = 0  # the window: first cell, size [cells]
        self.evidence = np.zeros((0, 0), dtype=np.int8)
        self.carved = np.zeros((0, 0), dtype=np.int64)  # pulse of each cell's last miss
        self.transient = np.zeros((0, 0), dtype=bool)  # occupied where seen empty shortly before
        self.since = np.zeros((0, 0), dtype=np.int64)  # scan at which a transient cell filled
        self.hit_at = np.zeros((0, 0), dtype=np.int64)  # scan of each cell's last hit
        self.seen = np.zeros((0, 0), dtype=bool)  # some beam has carved or hit the cell
        self.echo_x = np.zeros((0, 0))  # [m] where the echo lay that made each cell a wall
        self.echo_y = np.zeros((0, 0))
        self.pulse = 0  # scans integrated so far
        self._window(self.start)

    # -- the grid window -----------------------------------------------------------------------

    def _window(self, pos: npt.NDArray[np.float64]) -> None:
        """(Re)build the window around start, goal and `pos` (2,) [m] with the current margin,
        keeping the evidence gathered so far, and count every cover afresh."""
        lo = np.minimum(np.minimum(self.start, self.goal), pos) - self.margin
        hi = np.maximum(np.maximum(self.start, self.goal), pos) + self.margin
        i0, j0 = (int(v) for v in np.floor(lo / self.res))
        i1, j1 = (int(v) for v in np.ceil(hi / self.res))
        if self.fence is not None:  # the window ends one cell outside the fence
            f0 = np.floor(self.fence[:2] / self.res).astype(int) - 1
            f1 = np.ceil(self.fence[2:] / self.res).astype(int) + 1
            i0, j0 = max(i0, int(f0[0])), max(j0, int(f0[1]))
            i1, j1 = min(i1, int(f1[0])), min(j1, int(f1[1]))
        onx, ony = self.evidence.shape
        if self.evidence.size:  # the new window always holds the old one
            i0, j0 = min(i0, self.i0), min(j0, self.j0)
            i1, j1 = max(i1, self.i0 + onx), max(j1, self.j0 + ony)
        # the sides (low x, low y, high x, high y) the fence does not close
        self._open_sides = (
            (True, True, True, True)
            if self.fence is None
            else (i0 > int(f0[0]), j0 > int(f0[1]), i1 < int(f1[0]), j1 < int(f1[1]))
        )
        nx, ny = i1 - i0, j1 - j0
        ev = np.zeros((nx, ny), dtype=np.int8)
        carved = np.full((nx, ny), _NEVER, dtype=np.int64)
        transient = np.zeros((nx, ny), dtype=bool)
        since = np.zeros((nx, ny), dtype=np.int64)
        hit_at = np.full((nx, ny), _NEVER, dtype=np.int64)
        seen = np.zeros((nx, ny), dtype=bool)
        echo_x, echo_y = np.zeros((nx, ny)), np.zeros((nx, ny))
        if self.evidence.size:  # copy the old window's evidence into the new one
            oi, oj = self.i0 - i0, self.j0 - j0
            ev[oi : oi + onx, oj : oj + ony] = self.evidence
            carved[oi : oi + onx, oj : oj + ony] = self.carved
            transient[oi : oi + onx, oj : oj + ony] = self.transient
            since[oi : oi + onx, oj : oj + ony] = self.since
            hit_at[oi : oi + onx, oj : oj + ony] = self.hit_at
            seen[oi : oi + onx, oj : oj + ony] = self.seen
            echo_x[oi : oi + onx, oj : oj + ony] = self.echo_x
            echo_y[oi : oi + onx, oj : oj + ony] = self.echo_y
        self.transient = transient
        self.since = since
        self.hit_at = hit_at
        self.seen = seen
        self._seen = self.seen.reshape(-1)
        self.echo_x, self.echo_y = echo_x, echo_y
        self._px, self._py = echo_x.reshape(-1), echo_y.reshape(-1)
        self.i0, self.j0, self.nx, self.ny = i0, j0, nx, ny
        self.evidence = ev
        self.carved = carved
        self.occupied: npt.NDArray[np.bool_] = np.asarray(ev >= _OCCUPIED)
        n = nx * ny
        self.hard = [0] * n  # occupied cells whose hard disc covers each cell
        self.hard_t = [0] * n  # ... transient occupied cells whose hard disc does
        self.soft = [0] * n  # ... whose soft disc does
        self.close = [0] * n  # ... whose inner margin (`near`) does
        for i, j in zip(*np.nonzero(self.occupied), strict=True):
            self._cover(int(i), int(j), +1, bool(self.transient[i, j]))
        self._fence()

    def at_edge(self, cell: int, band: int) -> bool:
        """Whether `cell` lies within `band` cells of a side of the window that the fence does
        not close: beyond it lies room the grid does not hold, which no route can use."""
        i, j = divmod(cell, self.ny)
        lo_i, lo_j, hi_i, hi_j = self._open_sides
        return (
            (lo_i and i <= band)
            or (lo_j and j <= band)
            or (hi_i and i >= self.nx - 1 - band)
            or (hi_j and j >= self.ny - 1 - band)
        )

    def _fence(self) -> None:
        """Cover the cells whose centre lies within `hard_r` of the fence (or beyond it) as
        hard, within radius + inflation as soft: walls from the start, that no scan undoes.
        Exact to the cell centre, so a wall that meets the fence leaves no gap."""
        if self.fence is None:
            return
        x0, y0, x1, y1 = self.fence
        xs = (np.arange(self.nx) + self.i0 + 0.5) * self.res  # cell centres [m]
        ys = (np.arange(self.ny) + self.j0 + 0.5) * self.res
        gap = np.minimum.outer(np.minimum(xs - x0, x1 - xs), np.minimum(ys - y0, y1 - ys))
        rings = [(self.hard, self.hard_r), (self.soft, self.radius + self.inflation)]
        if self.near > 0.0:
            rings.append((self.close, self.radius + self.near))
        for cover, reach in rings:
            for c in np.flatnonzero(gap.reshape(-1) < reach).tolist():
                cover[c] += 1

    def _cell(self, xy: tuple[float, float] | npt.NDArray[np.float64]) -> int:
        i = min(max(math.floor(float(xy[0]) / self.res) - self.i0, 0), self.nx - 1)
        j = min(max(math.floor(float(xy[1]) / self.res) - self.j0, 0), self.ny - 1)
        return i * self.ny + j

    def _inside(self, xy: tuple[float, float] | npt.NDArray[np.float64]) -> bool:
        i = math.floor(float(xy[0]) / self.res) - self.i0
        j = math.floor(float(xy[1]) / self.res) - self.j0
        return 0 <= i < self.nx and 0 <= j < self.ny

    def _centre(self, c: int) -> tuple[float, float]:
        i, j = divmod(c, self.ny)
        return ((i + self.i0 + 0.5) * self.res, (j + self.j0 + 0.5) * self.res)

    def _weights(self, cells: Iterable[int]) -> list[float]:
        """Entry weight of each of `cells`: ∞ inside a hard disc, TRANSIENT_WEIGHT inside
        only transient ones, NEAR_WEIGHT inside an inner margin, SOFT_WEIGHT inside a soft
        one; times `unknown_weight` where no
        beam has been yet. One loop over all (not a method call per cell): a scan flips
        ~100 cells, a rebuild asks for every one."""
        hard, hard_t, soft, close, seen, unknown = (
            self.hard,
            self.hard_t,
            self.soft,
            self.close,
            self._seen,
            self.unknown_weight,
        )
        out = []
        for c in cells:
            if hard[c]:
                out.append(INF)
                continue
            if hard_t[c]:
                w = TRANSIENT_WEIGHT
            elif close[c]:
                w = NEAR_WEIGHT
            elif soft[c]:
                w = SOFT_WEIGHT
            else:
                w = 1.0
            out.append(w if seen[c] else w * unknown)
        return out

    def _cover(self, i: int, j: int, delta: int, transient: bool = False) -> list[int]:
        """Add `delta` (±1) to the cover counts of the hard (or, `transient`, hard_t) and
        soft discs around cell (i, j); returns the cells whose count went from 0 to 1 or back
        (their weight may change)."""
        flips = []
        ny, nx = self.ny, self.nx
        hard = self.hard_t if transient else self.hard
        if self.exact:
            return self._cover_point(i, j, delta, hard)
        inner = self._hard_tr if transient else self._hard
        for disc, cover in ((inner, hard), (self._soft, self.soft), (self._near, self.close)):
            for di, dj in disc:
                a, b = i + di, j + dj
                if 0 <= a < nx and 0 <= b < ny:
                    c = a * ny + b
                    before = cover[c]
                    cover[c] = before + delta
                    if (before == 0) != (cover[c] == 0):
                        flips.append(c)
        return flips

    def _cover_point(self, i: int, j: int, delta: int, hard: list[int]) -> list[int]:
        """`_cover` with `exact`: the discs are drawn round where the echo lay in cell (i, j),
        not round the cell's centre; a cell is covered when its centre lies within `hard_r`
        (hard; `hard_tr` for a transient cell's, `hard` is `hard_t`), radius + `near` (inner
        margin) or radius + inflation (soft) of that point."""
        c0 = i * self.ny + j
        px, py = float(self._px[c0]), float(self._py[c0])
        res, ny, nx = self.res, self.ny, self.nx
        r_hard = self.hard_tr if hard is self.hard_t else self.hard_r
        r_soft = self.radius + self.inflation
        r_near2 = (self.radius + self.near) ** 2 if self.near > 0.0 else -1.0
        reach = math.ceil(r_soft / res) + 1
        flips = []
        for a in range(max(i - reach, 0), min(i + reach + 1, nx)):
            dx = (a + self.i0 + 0.5) * res - px
            for b in range(max(j - reach, 0), min(j + reach + 1, ny)):
                dy = (b + self.j0 + 0.5) * res - py
                d2 = dx * dx + dy * dy
                if d2 > r_soft * r_soft:
                    continue
                c = a * ny + b
                covers = (
                    (hard, self.soft)
                    if d2 <= r_hard * r_hard
                    else (self.soft, self.close)
                    if d2 <= r_near2
                    else (self.soft,)
                )
                for cover in covers:
                    before = cover[c]
                    cover[c] = before + delta
                    if (before == 0) != (cover[c] == 0):
                        flips.append(c)
        return flips

    # -- sonar -> grid -------------------------------------------------------------------------

    def integrate(
        self,
        pose: npt.NDArray[np.float64],
        ranges: npt.ArrayLike,
        static: npt.NDArray[np.bool_] | None = None,
    ) -> set[int]:
        """Misses along every cone, hits at every echo (only at the beams `static` (S,)
        marks, when given: an echo of something moving is no wall). Returns the cells whose
        weight may have changed (empty when none did)."""
        x, y, th = np.asarray(pose, dtype=float).reshape(3).tolist()
        sx, sy, sh = self._sonar_cols
        c, s = math.cos(th), math.sin(th)
        xy = np.empty((2, sx.size))  # each beam's origin, x and y side by side
        xy[0] = x + c * sx - s * sy
        xy[1] = y + s * sx + c * sy
        heading = th + sh
        r = clipped(ranges, self.max_range, self.max_range)
        echo = r < self.max_range
        free_len = np.where(echo, r - self.res, r)  # stop one cell short of an echo
        hit = echo if static is None else echo & static
        t = self._t  # (T,) sample distances along a beam
        along = t[None, :] <= free_len[:, None]  # (S, T)
        ang = heading[None, :] + self._offsets[:, None]  # (R, S) sub-ray headings
        # the samples short of each beam's free length, x and y side by side: (2, R, N)
        rows, cols = along.nonzero()  # each sample's beam and distance
        o = xy.take(rows, axis=1)  # (2, N) its beam's origin
        trig = np.empty((2, *ang.shape))
        np.cos(ang, out=trig[0])
        np.sin(ang, out=trig[1])
        f = o[:, None, :] + trig.take(rows, axis=2) * t[cols]
        n = self.nx * self.ny
        mark = np.zeros(n, dtype=bool)
        if self._arc.size == 1:
            mark[self._cells(f[0].ravel(), f[1].ravel())] = True
        else:
            hc = np.empty((2, heading.size))  # the beam axes' cos and sin, per sample
            np.cos(heading, out=hc[0])
            np.sin(heading, out=hc[1])
            reach = (r - CENTRE_SLACK).take(rows)
            mark[self._free_cells(f, o, hc.take(rows, axis=1), reach)] = True
        hit_cells, where = self._hit_cells(xy[:, hit], heading[hit], r[hit])
        touched_mask = mark.copy()
        touched_mask[hit_cells] = True
        mark[hit_cells] = False  # a hit wins within one scan
        self.pulse += 1
        if self.moved_keep > 0 and static is not None:
            self._note_moving(xy, heading, r, echo & ~static)
        free = mark.nonzero()[0]  # unique and sorted, as np.unique would give
        self.carved.reshape(-1)[free] = self.pulse
        hits = (touched_mask & ~mark).nonzero()[0]
        self.hit_at.reshape(-1)[hits] = self.pulse
        ev = self.evidence.reshape(-1)
        ev[free] = np.maximum(ev[free] - _MISS, 0)
        ev[hits] = np.minimum(ev[hits] + _HIT, _EVIDENCE_MAX)
        touched = touched_mask.nonzero()[0]
        occ = self.occupied.reshape(-1)
        now = ev[touched] >= _OCCUPIED
        changed = touched[now != occ[touched]]
        tr = self.transient.reshape(-1)
        since = self.since.reshape(-1)
        settled = np.zeros(0, dtype=np.int64)
        if self.transient_hold > 0:
            held = tr.nonzero()[0]  # few cells: test their age only
            settled = held[since[held] <= self.pulse - self.transient_hold]
        newly = np.zeros(0, dtype=np.int64)
        if self.unknown_weight != 1.0:
            newly = touched[~self._seen[touched]]
            self._seen[newly] = True
        if changed.size == 0 and settled.size == 0 and newly.size == 0:
            return set()
        occ[changed] = ~occ[changed]
        flipped: set[int] = set(newly.tolist())
        carved = self.carved.reshape(-1)
        recent = self.pulse - self.transient_scans
        for cell in changed.tolist():
            i, j = divmod(cell, self.ny)
            if occ[cell]:  # newly occupied: transient if seen empty not long ago
                tr[cell] = self.transient_scans > 0 and bool(carved[cell] >= recent)
                since[cell] = self.pulse
                if self.exact:
                    self._px[cell], self._py[cell] = where.get(cell, self._centre(cell))
                flipped.update(self._cover(i, j, +1, bool(tr[cell])))
            else:
                flipped.update(self._cover(i, j, -1, bool(tr[cell])))
                tr[cell] = False
        for cell in settled.tolist():
            if tr[cell] and occ[cell]:  # still there: a wall after all
                i, j = divmod(cell, self.ny)
                flipped.update(self._cover(i, j, -1, True))
                flipped.update(self._cover(i, j, +1, False))
                tr[cell] = False
        return flipped

    def _forget_cells(
        self,
        pos: npt.NDArray[np.float64],
        young_scans: int,
        near: float,
        only: npt.NDArray[np.bool_] | None = None,
    ) -> set[int]:
        """Cells occupied in the last `young_scans` scans, and cells some beam once saw empty
        (whatever stands there came after the sonar saw through it) — or, given `only`
        (nx * ny,), the occupied cells it marks — farther than `near` [m] from `pos`, go
        back to unknown (module docstring, "Forgetting"). Returns the cells whose weight may
        have changed (empty when nothing was forgotten)."""
        occ = self.occupied.reshape(-1)
        if only is not None:
            cells = np.flatnonzero(occ & only)
        else:
            young = self.since.reshape(-1) > self.pulse - young_scans
            came = self.carved.reshape(-1) > _NEVER  # some beam once saw the cell empty
            cells = np.flatnonzero(occ & (young | came))
        if cells.size == 0:
            return set()
        i, j = np.divmod(cells, self.ny)
        cx = (i + self.i0 + 0.5) * self.res - float(pos[0])
        cy = (j + self.j0 + 0.5) * self.res - float(pos[1])
        far = cells[np.hypot(cx, cy) > near]
        if far.size == 0:
            return set()
        self.evidence.reshape(-1)[far] = 0
        self._seen[far] = False
        self.carved.reshape(-1)[far] = _NEVER
        flipped: set[int] = set(far.tolist())
        tr = self.transient.reshape(-1)
        for cell in far.tolist():
            occ[cell] = False
            a, b = divmod(cell, self.ny)
            flipped.update(self._cover(a, b, -1, bool(tr[cell])))
            tr[cell] = False
        return flipped
