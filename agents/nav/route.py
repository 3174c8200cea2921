"""A route from the robot's own sonar: an occupancy grid built online and D* Lite on it.

(About 600 lines, over the project's ~400: the grid's evidence, its cover counts and the D*
Lite graph share one window that grows and is rebuilt as a whole, and every rule below
changes weights through the same cover counts. Splitting the grid from the route means
passing that window between them; it is the next step, not done yet.)

Used by `dstar` (which drives the route with the fuzzy controller) and by `vtpc-nav` (whose
route way-point becomes VTPC's variable target). The robot knows only its task and its
scans: no map, no bounds.

What we chose:

- Grid: `resolution` = 0.2 m cells; D* Lite (agents/nav/dstar_lite.py) searches it from the
  goal to the robot and repairs incrementally as cells change.
- Occupancy from sonar. A beam's reading is the nearest echo inside its cone (the `ray`
  model: on its axis). Every cell the beam's cone passes (sampled every resolution/2 along
  `rays` sub-rays spread over the beam width; one sub-ray, the axis, for an ideal ray) up to
  one cell before its reading — or to the full range with no echo — gets one "miss"; the
  cell of the echo on the beam's axis gets one "hit" of weight 3. Nothing lies nearer than
  the reading anywhere in the cone, so the whole cone is free up to it; where the echo lies
  across the cone is not known, and the axis is the likeliest place (a wider beam's
  neighbours carve the rest). Evidence is kept in [0, 4] and a cell is occupied at >= 2. One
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
  squeezes between the fence and a wall that meets it. If the robot leaves the window, the
  window grows to take it in; if no path exists inside it, the margin doubles (once per
  pulse, up to 16 m). Either way the evidence is copied into the larger grid and D* Lite
  restarts from scratch on it (incremental repair only holds on a fixed graph).
- Unknown space (`unknown_weight` > 1, `vtpc-nav`): entering a cell no beam has carved or
  hit costs that much more, so of two ways the route takes the one the sonar has seen
  open — back through a door it saw, rather than round a wall end it never looked behind.
- Far echoes (`sure_range` > 0, `vtpc-nav`): a cone echo farther than `sure_range` only
  confirms cells already occupied on its arc and places no new wall. A far arc is wide
  (0.63 m at 1.2 m for 30°), and in a corridor the front cones' echo is the side walls at
  the cone's edge, 1.9 m ahead in a 1.6 m corridor: put on the axis, it was a wall across
  the corridor, a step ahead of the robot at every pulse. Walls are placed as the robot
  comes within `sure_range` of them, where the arc is narrow.
- Forgetting (`forget_young` > 0, `vtpc-nav`): with no way out on the largest window,
  walls younger than `forget_young` scans and farther than `forget_near` from the robot
  go back to unknown (once per `forget_young` scans), once no way out has lasted
  `forget_wait` scans: a cone's arc across a gap seen from afar closes it for a moment,
  until the robot, driving on along its last route, comes near enough to see through.
  In a site where every goal can be
  reached, no way out means something that came lately blocks it — robots met in a
  corridor the robot then backed out of — and the robot must go and look again.
- Way-point: the point `lookahead` along the path from the robot, the exact goal when the
  path ends closer than that; cell centres are path vertices, the goal replaces the last.
  With `sight` it stays where the robot can drive straight to (`in_sight`); with
  `sight_wide` (`vtpc-nav`) it first stays out of the soft margins too, so that round a
  wall end the robot does not cut the corner. With `aim` (`vtpc-nav`), where the next
  `aim` metres of path keep out of every margin, it lies towards the farthest path vertex
  in sight within them instead, not on the staircase of cell centres itself.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

from vtpc.agents.nav.dstar_lite import INF, DStarLite
from vtpc.agents.nav.readings import clipped
from vtpc.protocol.types import FloatArray

# Occupancy evidence and inflation (module docstring).
_HIT, _MISS, _EVIDENCE_MAX, _OCCUPIED = 3, 1, 8, 2
SOFT_WEIGHT = 5.0  # [-] entering a cell of the inflation margin costs 5x its length
NEAR_WEIGHT = 15.0  # [-] ... of its inner part (`near`), where the body all but touches
_NEVER = -(1 << 40)  # `carved` of a cell no beam has passed
RECENT = 40  # [scans taken in] a cell seen empty this recently holds no new wall
TRANSIENT_WEIGHT = 20.0  # [-] entering a cell blocked only by transient cells
SIGHT_MIN = 0.3  # [m] the shortest look-ahead `waypoint(sight=True)` shrinks to
CENTRE_SLACK = 0.05  # [m] a cone carves cells whose centre is this much nearer than its echo


def _disc(r_cells: float) -> list[tuple[int, int]]:
    """Cell offsets (di, dj) with centres within `r_cells` [cells] of the centre cell."""
    reach = math.floor(r_cells)
    return [
        (di, dj)
        for di in range(-reach, reach + 1)
        for dj in range(-reach, reach + 1)
        if di * di + dj * dj <= r_cells * r_cells
    ]


def sub_rays(beam_width: float, rays: int) -> FloatArray:
    """(R,) [rad] heading offsets of the sub-rays that carve one beam's cone: `rays` spread
    evenly over [-beam_width/2, beam_width/2], or the axis alone for an ideal ray."""
    if beam_width <= 0.0 or rays <= 1:
        return np.zeros(1)
    return np.linspace(-0.5 * beam_width, 0.5 * beam_width, rays)


class SonarRoute:
    """The robot's occupancy grid and D* Lite route to `goal` (module docstring)."""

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
        margin: float = 4.0,  # [m] first search window around start and goal
        max_margin: float = 16.0,  # [m] the window stops growing here
        rays: int = 5,  # sub-rays per cone
        transient_scans: int = 0,  # [scans] see module docstring; 0 = every wall is hard
        transient_hold: int = 0,  # [scans] a transient cell occupied this long turns hard
        bounds: npt.ArrayLike | None = None,  # [m] xmin, ymin, xmax, ymax: the site's fence
        unknown_weight: float = 1.0,  # [-] entering a cell no beam has reached costs this
        forget_young: int = 0,  # [scans] with no way out, forget walls this young (0: never)
        forget_near: float = 1.5,  # [m] ... that lie farther than this from the robot
        forget_wait: int = 0,  # [scans] ... once no way out has lasted this long
        exact: bool = False,  # draw a wall cell's discs round where its echo lay
        sure_range: float = 0.0,  # [m] a cone echo farther than this only confirms walls
        sight_wide: bool = False,  # `waypoint(sight=True)` keeps out of soft cover first
        near: float = 0.0,  # [m] beyond the radius: the inner margin, dearer (0: none)
        hard: float | None = None,  # [m] blocked within this of an echo (None: `radius`)
        hard_transient: float | None = None,  # [m] ... of a transient one (None: `hard`)
    ) -> None:
        self.sure_range = float(sure_range)
        self.sight_wide = sight_wide
        self.near = float(near)
        self.exact = exact
        self.forget_young, self.forget_near = forget_young, float(forget_near)
        self.forget_wait = forget_wait
        self._blocked: int | None = None  # scan since which no way out exists
        self._forgot = -(1 << 40)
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
        self.max_margin = float(max_margin)
        self.beam_width = float(beam_width)
        self._offsets = sub_rays(beam_width, rays)
        # the echo arc's sample offsets [rad], at most half a cell apart at full range,
        # sorted nearest the axis first
        n_arc = math.ceil(max_range * beam_width / (0.5 * resolution)) + 1 if beam_width else 1
        arc = np.linspace(-0.5 * beam_width, 0.5 * beam_width, n_arc) if n_arc > 1 else np.zeros(1)
        self._arc = arc[np.argsort(np.abs(arc), kind="stable")]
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
        self.seen = np.zeros((0, 0), dtype=bool)  # some beam has carved or hit the cell
        self.echo_x = np.zeros((0, 0))  # [m] where the echo lay that made each cell a wall
        self.echo_y = np.zeros((0, 0))
        self.pulse = 0  # scans integrated so far
        self._kept: list[tuple[float, float]] = []  # the last path's first metres
        self._build(self.start)

    # -- the grid window -----------------------------------------------------------------------

    def _build(self, pos: npt.NDArray[np.float64]) -> None:
        """(Re)build the window around start, goal and `pos` (2,) [m] with the current margin,
        keeping the evidence gathered so far, and restart D* Lite on it."""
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
        nx, ny = i1 - i0, j1 - j0
        ev = np.zeros((nx, ny), dtype=np.int8)
        carved = np.full((nx, ny), _NEVER, dtype=np.int64)
        transient = np.zeros((nx, ny), dtype=bool)
        since = np.zeros((nx, ny), dtype=np.int64)
        seen = np.zeros((nx, ny), dtype=bool)
        echo_x, echo_y = np.zeros((nx, ny)), np.zeros((nx, ny))
        if self.evidence.size:  # copy the old window's evidence into the new one
            oi, oj = self.i0 - i0, self.j0 - j0
            ev[oi : oi + onx, oj : oj + ony] = self.evidence
            carved[oi : oi + onx, oj : oj + ony] = self.carved
            transient[oi : oi + onx, oj : oj + ony] = self.transient
            since[oi : oi + onx, oj : oj + ony] = self.since
            seen[oi : oi + onx, oj : oj + ony] = self.seen
            echo_x[oi : oi + onx, oj : oj + ony] = self.echo_x
            echo_y[oi : oi + onx, oj : oj + ony] = self.echo_y
        self.transient = transient
        self.since = since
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
        weights = self._weights(range(n))
        start = self._cell(pos)
        goal = self._cell(self.goal)
        self.ds = DStarLite(nx, ny, self.res, start, goal, weights=weights)
        self.ds.compute_shortest_path()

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

    def _at(self, x: float, y: float) -> int:
        """`_cell` of (x, y) [m] where `_inside` holds, else -1: one floor per axis for both."""
        i = math.floor(x / self.res) - self.i0
        j = math.floor(y / self.res) - self.j0
        return i * self.ny + j if 0 <= i < self.nx and 0 <= j < self.ny else -1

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
    ) -> None:
        """Misses along every cone, hits at every echo (only at the beams `static` (S,)
        marks, when given: an echo of something moving is no wall); D* Lite hears of each
        flipped cell."""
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
        free = mark.nonzero()[0]  # unique and sorted, as np.unique would give
        self.carved.reshape(-1)[free] = self.pulse
        hits = (touched_mask & ~mark).nonzero()[0]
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
            return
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
        self._reweigh(flipped)

    def _reweigh(self, flipped: set[int]) -> None:
        """Tell D* Lite the new weight of every cell of `flipped`."""
        # sorted: the same update order in every process
        cells = sorted(flipped)
        self.ds.set_weights(zip(cells, self._weights(cells), strict=True))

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

    # -- one pulse -------------------------------------------------------------------------------

    def update(
        self,
        pose: npt.NDArray[np.float64],
        ranges: npt.ArrayLike,
        static: npt.NDArray[np.bool_] | None = None,
    ) -> None:
        """Take in this pulse's scan at `pose` (3,) and repair the route; `static` as in
        `integrate`."""
        pos = pose[:2]
        if not self._inside(pos):
            self._build(pos)
        self.ds.move_start(self._cell(pos))  # km first, then the changed cells (Fig. 4)
        self.integrate(pose, ranges, static)
        self.ds.compute_shortest_path()
        if self.ds.cost() == INF and self.margin < self.max_margin:
            # one doubling per pulse: a rebuild takes a while, and lockstep waits at most
            # --step-timeout for this pulse's command (the robot stands still meanwhile)
            self.margin *= 2.0
            self._build(pos)
        elif self.ds.cost() == INF and self.forget_young > 0:
            if self._blocked is None:
                self._blocked = self.pulse
            if self.pulse - self._blocked >= self.forget_wait:
                self._forget(pos)
        if self.ds.cost() < INF:
            self._blocked = None

    def _forget(self, pos: npt.NDArray[np.float64]) -> None:
        """No way out even on the largest window: something that came lately blocks every
        way — most likely other robots, and they move on. Cells occupied in the last
        `forget_young` scans, and cells some beam once saw empty (whatever stands there
        came after the sonar saw through it: robots that stood in a corridor long enough
        to turn into walls, then left while the robot was out of range), farther than
        `forget_near` [m] from `pos` (out of the sonar's sure reach) go back to unknown,
        so the route leads there to look again; at most once every `forget_young` scans,
        and what the robot sees near it stays."""
        if self.pulse - self._forgot < self.forget_young:
            return
        self._forgot = self.pulse
        occ = self.occupied.reshape(-1)
        since = self.since.reshape(-1)
        young = since > self.pulse - self.forget_young
        came = self.carved.reshape(-1) > _NEVER  # some beam once saw the cell empty
        cells = np.flatnonzero(occ & (young | came))
        if cells.size == 0:
            return
        i, j = np.divmod(cells, self.ny)
        cx = (i + self.i0 + 0.5) * self.res - float(pos[0])
        cy = (j + self.j0 + 0.5) * self.res - float(pos[1])
        far = cells[np.hypot(cx, cy) > self.forget_near]
        if far.size == 0:
            return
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
        self._reweigh(flipped)
        self.ds.compute_shortest_path()

    def follow(self, pose: npt.NDArray[np.float64]) -> None:
        """Move the route's start to the robot at `pose` (3,) without taking in a scan."""
        pos = pose[:2]
        if not self._inside(pos):
            self._build(pos)
        self.ds.move_start(self._cell(pos))
        self.ds.compute_shortest_path()

    def waypoint(
        self,
        pos: npt.NDArray[np.float64],
        lookahead: float,
        keep: float = 0.0,
        sight: bool = False,
        aim: float = 0.0,
    ) -> FloatArray | None:
        """The point `lookahead` [m] along the path from `pos` (2,) [m]; None with no path.
        With `sight`, the look-ahead shrinks by half cells, down to `SIGHT_MIN`, until the
        straight way to the point crosses no hard or transient cover (`in_sight`): round a
        wall end the target stays where the robot can drive straight to, not behind the end.
        When no such point is that near, the full look-ahead's point is kept (a target at
        the robot's feet would stop it).
        With `keep` > 0 the first `keep` [m] of the path are kept, and while no path exists
        the way-point follows that last one from its point nearest the robot (the way is
        most likely blocked only for a while, by other robots): None only if there never
        was a path.
        With `sight` and `aim` > `lookahead`, where the look-ahead's point is in sight out of
        the soft margins and the path's first `aim` [m] keep out of them too, the point lies
        `lookahead` along the straight way to the farthest path vertex within `aim` along
        the path that is in sight (`_aimed`): on open ground the path is a staircase of cell
        centres, and the point `lookahead` along it swung by up to 0.3 rad each time the
        robot crossed into a new cell (the fuzzy controller slows for every such swing).
        Near a door or a wall end (soft cover ahead) the route's own point stands: aimed
        past one, robots came at doors askew and were held at the jamb."""
        if self.ds.cost() == INF:
            if keep <= 0.0 or not self._kept:
                return None
            return _along(self._from_nearest(pos), lookahead)
        reach = max(lookahead, keep, aim if sight else 0.0)
        cells = self.ds.path(max_len=math.ceil(reach / self.res) + 2)
        pts = [self._centre(c) for c in cells[1:]]
        if cells[-1] == self.ds.goal:
            pts[-1:] = [(float(self.goal[0]), float(self.goal[1]))]
        if not pts:
            return self.goal.copy()
        here = (float(pos[0]), float(pos[1]))
        path = [here, *pts]
        if keep > 0.0:
            self._kept = path
        point = _along(path, lookahead)
        if not sight:
            return point
        # out of the soft margins first, where the route itself keeps out of them that far
        # (round a wall end), not where it leads through one (into a door, a channel)
        first_wide = self.sight_wide and not self._soft_ahead(cells, lookahead)
        for wide in (True, False) if first_wide else (False,):
            if self.in_sight(here, point, wide):
                if wide and aim > lookahead and not self._soft_ahead(cells, aim):
                    return self._aimed(path, lookahead, aim, point)
                return point
            reach = lookahead - 0.5 * self.res
            while reach >= SIGHT_MIN - 1e-9:
                nearer = _along(path, reach)
                if self.in_sight(here, nearer, wide):
                    return nearer
                reach -= 0.5 * self.res
        return point

    def _aimed(
        self, path: list[tuple[float, float]], lookahead: float, aim: float, point: FloatArray
    ) -> FloatArray:
        """The point `lookahead` [m] from `path`'s first point (the robot) towards the
        farthest of its vertices within `aim` [m] along it whose straight way from the robot
        is `in_sight` out of the soft margins; `point` (the one `lookahead` along `path`)
        when no vertex beyond `lookahead` is, or when the path ends within `lookahead`."""
        here = path[0]
        along = 0.0
        beyond: list[tuple[float, float]] = []  # vertices past `lookahead`, within `aim`
        for a, b in itertools.pairwise(path):
            along += math.dist(a, b)
            if along > aim:
                break
            if along > lookahead:
                beyond.append(b)
        for v in reversed(beyond):
            if self.in_sight(here, v, True):
                d = math.dist(here, v)
                return np.array(
                    (
                        here[0] + lookahead * (v[0] - here[0]) / d,
                        here[1] + lookahead * (v[1] - here[1]) / d,
                    )
                )
        return point

    def _soft_ahead(self, cells: list[int], length: float) -> bool:
        """Whether any of the path's `cells` (the robot's first) within `length` [m] along it
        lies under soft cover."""
        soft = self.soft
        left = length
        prev = self._centre(cells[0])
        for c in cells[1:]:
            q = self._centre(c)
            left -= math.dist(prev, q)
            if left < 0.0:
                return False
            if soft[c]:
                return True
            prev = q
        return False

    def lane(
        self,
        pos: npt.NDArray[np.float64],
        point: npt.NDArray[np.float64],
        offset: float,
        channel: float = 1.6,
        behind: float = 1.0,
    ) -> FloatArray:
        """`point` (2,) [m] moved to the right of the way from `pos` (2,) to it, by up to
        `offset` [m] in steps of half a cell, as long as the straight way from `pos` to the
        moved point stays on cells clear of every wall's margin (no hard, transient or soft
        cover, the fence's included); unmoved unless the way to `point` itself is clear and
        the robot is in a channel: walls within `channel` [m] on both sides, square to the
        way, at `point`, at `pos` and `behind` [m] back from it (a corridor, not the short
        gap of a door or a slalom, and not open ground, where robots have room to sort
        themselves out and a lane only makes the way longer).

        A standing keep-right lane: in a corridor the cones see another robot only 1.9 m
        ahead (the side walls fill their edges beyond), too late to sort out who goes where
        at 1 m/s closing speed; robots that already drive right of their routes pass each
        other left shoulder to left shoulder without having to see each other first. In a
        door, or on the way into one, the way crosses the margin and the point stays: the
        lane never makes the robot cut a corner."""
        here = np.asarray(pos, dtype=float).reshape(2)
        best = np.array(point, dtype=float).reshape(2)
        d = best - here
        n = math.hypot(*d)
        if n == 0.0 or offset <= 0.0 or not self._clear(here, best):
            return best
        ahead = d / n
        right = np.array([ahead[1], -ahead[0]])
        if not all(self._walled(p, right, channel) for p in (best, here, here - behind * ahead)):
            return best
        step = 0.5 * self.res
        for _ in range(math.floor(offset / step + 1e-9)):
            q = best + step * right
            if not self._clear(here, q):
                break
            best = q
        return best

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

    def _from_nearest(self, pos: npt.NDArray[np.float64]) -> list[tuple[float, float]]:
        """The kept path from its vertex nearest `pos` on, starting at `pos`."""
        px, py = float(pos[0]), float(pos[1])
        k = min(
            range(len(self._kept)),
            key=lambda i: (self._kept[i][0] - px) ** 2 + (self._kept[i][1] - py) ** 2,
        )
        return [(px, py), *self._kept[k + 1 :]] if k + 1 < len(self._kept) else [(px, py)]


def _xy(p: npt.ArrayLike) -> tuple[float, float]:
    """A point (2,) [m] as two plain floats."""
    a = np.asarray(p, dtype=float).reshape(2)
    return float(a[0]), float(a[1])


def _along(pts: list[tuple[float, float]], length: float) -> FloatArray:
    """The point `length` [m] along the polyline `pts` (its last point if shorter)."""
    left = length
    px, py = pts[0]
    for qx, qy in pts[1:]:
        seg = math.hypot(qx - px, qy - py)
        if seg >= left:
            f = left / seg
            return np.array([px + f * (qx - px), py + f * (qy - py)])
        left -= seg
        px, py = qx, qy
    return np.array([px, py])  # the path (and so the goal) ends within the look-ahead
