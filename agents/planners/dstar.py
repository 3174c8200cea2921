"""D* Lite on an occupancy grid built online from the sonar echoes; fuzzy control on its path.

Reference: Koenig & Likhachev, "D* Lite", AAAI 2002 (the optimised version, Fig. 4: keys
[min(g, rhs) + h(s_start, s) + km; min(g, rhs)], km grows by h(s_last, s_start) as the robot
moves, so queued keys stay lower bounds without re-keying the queue). The search runs from
the goal to the robot; when cells change only their neighbours' rhs values are updated and
`compute_shortest_path` repairs g incrementally. The robot tracks a look-ahead point on the
resulting path with the paper's Sugeno controller (agents/fuzzy.py).

What the reference leaves open, and what we chose:

- Graph: an 8-connected grid of `resolution` = 0.2 m cells, moves of 1 and √2 cells. Entering
  cell v costs the move's length [m] times v's weight: 1 free, 5 in the inflation margin
  (allowed but dear), ∞ blocked; leaving a cell costs nothing extra, so a robot whose own cell
  got blocked (another robot passing close by) can still drive out, and the goal cell always
  weighs 1. The heuristic is the octile distance (consistent: every weight is >= 1). Diagonal
  moves between two blocked cells are allowed (the margin keeps paths away from them).
- Keys are rounded to 1e-9 m: the same costs summed in another order differ by an ulp, and
  an exact comparison can then rank a key that ties with the start's just above it and stop
  the search one expansion early (hypothesis found two such cases; tests/test_planners.py).
- Occupancy from sonar: each beam is an exact ray (world/sonar.py), so the cells it passes
  (sampled every resolution/2, up to one cell before its echo, or to the full range when it
  has none) get one "miss" and the echo's cell one "hit" of weight 3; evidence is kept in
  [0, 4] and a cell is occupied at >= 2. One echo marks a cell at once; two to three beams
  through it clear it, so the trail of another robot fades once the sonars see through it.
  Misses are applied before hits within a scan.
- Inflation: a cell is blocked when an occupied cell's centre lies within the robot radius of
  its centre (the 5-cell cross at 0.2 m cells), in the margin when one lies within radius +
  0.2 m (the 21-cell disc of radius 2.25 cells). A hard margin would wall two robots in
  forever once they stop face to face, each inside the other's margin (seen on Fig. 13).
- Extent: the agent does not know the map bounds. The search window is the box around start
  and goal grown by `margin` = 4 m (the sonar range) on every side; outside it the grid does
  not exist (the planner never plans there). If the robot leaves the window, the window grows
  to take it in; if no path exists inside it, the margin doubles (once per pulse, up to
  16 m). Either way the evidence is copied into the larger grid and D* Lite restarts from
  scratch on it (incremental repair only holds on a fixed graph). With no path even then, the
  robot stops and waits for cells to clear.
- Tracking: the way-point is the point `lookahead` = 0.6 m along the path from the robot (the
  VTPC way-point spacing), the exact goal when the path ends closer than that; cell centres
  are path vertices, the goal replaces the last one. Extraction follows argmin c(s, s') +
  g(s'); ties (many equal-cost grid paths) go to the cell nearest the straight line from the
  robot to the goal, so the path is a staircase along it rather than an L (deterministic).

`PlanResult`: forces are zero; points are this scan's echoes, all `relevant` (every one
goes into the grid).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable

import numpy as np

from agents import fuzzy, vtpc
from agents.planners import register
from protocol.messages import Task

INF = math.inf
SQRT2 = math.sqrt(2.0)
# neighbour offsets (di, dj) and their lengths in cells, in a fixed order (deterministic ties)
_NEIGHBOURS = ((1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1))
_LENGTHS = (1.0, 1.0, 1.0, 1.0, SQRT2, SQRT2, SQRT2, SQRT2)

Key = tuple[float, float]
_TIE = 1e-9  # [m] path costs this close are a tie
_KEY_DIGITS = 9  # keys are rounded to 1e-9 m: sums of the same costs in another order differ
# by an ulp, and an exact comparison would then order a key that ties with the start's
# above it and stop the search one expansion early


class DStarLite:
    """D* Lite on an nx x ny 8-connected grid of `res` [m] cells; cells are flat indices
    i·ny + j. Entering cell v costs the move's length [m] times `weight[v]` (1 = free,
    ∞ = blocked, in between = allowed but dear); g values are in metres."""

    def __init__(
        self,
        nx: int,
        ny: int,
        res: float,
        start: int,
        goal: int,
        blocked: Iterable[int] = (),
        weights: list[float] | None = None,
    ) -> None:
        self.nx, self.ny, self.res = nx, ny, res
        n = nx * ny
        self.weight = list(weights) if weights is not None else [1.0] * n
        for c in blocked:
            self.weight[c] = INF
        self.goal = goal
        self.weight[goal] = 1.0
        self.start = start
        self.last = start
        self.km = 0.0
        self.g = [INF] * n
        self.rhs = [INF] * n
        self.rhs[goal] = 0.0
        self._open: dict[int, Key] = {goal: self.key(goal)}
        self._heap: list[tuple[Key, int]] = [(self._open[goal], goal)]
        self.expanded = 0  # [-] vertices expanded so far (for tests and traces)
        # neighbour table: for each cell, its (neighbour, length [m]) pairs inside the grid
        self._nbrs: list[tuple[tuple[int, float], ...]] = []
        for i in range(nx):
            for j in range(ny):
                self._nbrs.append(
                    tuple(
                        ((i + di) * ny + (j + dj), ln * res)
                        for (di, dj), ln in zip(_NEIGHBOURS, _LENGTHS, strict=True)
                        if 0 <= i + di < nx and 0 <= j + dj < ny
                    )
                )

    # -- the reference's primitives ----------------------------------------------------------

    def h(self, a: int, b: int) -> float:
        """Octile distance [m] between cells `a` and `b`: consistent, as every weight >= 1."""
        di = abs(a // self.ny - b // self.ny)
        dj = abs(a % self.ny - b % self.ny)
        return self.res * (max(di, dj) + (SQRT2 - 1.0) * min(di, dj))

    def key(self, s: int) -> Key:
        m = min(self.g[s], self.rhs[s])
        return (round(m + self.h(self.start, s) + self.km, _KEY_DIGITS), round(m, _KEY_DIGITS))

    def _push(self, s: int) -> None:
        k = self.key(s)
        self._open[s] = k
        heapq.heappush(self._heap, (k, s))

    def _top(self) -> tuple[Key, int] | None:
        heap, open_ = self._heap, self._open
        while heap:
            k, s = heap[0]
            if open_.get(s) == k:
                return k, s
            heapq.heappop(heap)  # stale entry (removed or re-keyed)
        return None

    def update_vertex(self, u: int) -> None:
        if u != self.goal:
            g, weight = self.g, self.weight
            best = INF
            for s, c in self._nbrs[u]:
                v = c * weight[s] + g[s]
                if v < best:
                    best = v
            self.rhs[u] = best
        self._open.pop(u, None)
        if self.g[u] != self.rhs[u]:
            self._push(u)

    def compute_shortest_path(self) -> None:
        g, rhs, open_, weight = self.g, self.rhs, self._open, self.weight
        while True:
            top = self._top()
            if top is None:
                break
            k_old, u = top
            k_start = self.key(self.start)
            if not (k_old < k_start or rhs[self.start] != g[self.start]):
                break
            k_new = self.key(u)
            if k_old < k_new:
                open_[u] = k_new
                heapq.heappush(self._heap, (k_new, u))
                continue
            self.expanded += 1
            del open_[u]
            if g[u] > rhs[u]:
                g[u] = rhs[u]
                wu = weight[u]
                if wu == INF:
                    continue  # nothing may enter u: its predecessors gain nothing from it
                for s, c in self._nbrs[u]:
                    v = c * wu + g[u]
                    if s != self.goal and v < rhs[s]:
                        rhs[s] = v
                        open_.pop(s, None)
                        if g[s] != rhs[s]:
                            self._push(s)
            else:
                g[u] = INF
                self.update_vertex(u)
                for s, _c in self._nbrs[u]:
                    self.update_vertex(s)

    # -- the robot's side ----------------------------------------------------------------------

    def move_start(self, s: int) -> None:
        """The robot is now in cell `s` (km grows by the heuristic distance moved)."""
        if s != self.start:
            self.km += self.h(self.last, s)
            self.last = s
            self.start = s

    def set_weight(self, cells: Iterable[int], weight: float) -> list[int]:
        """Give `cells` the entry weight `weight` (>= 1, ∞ = blocked); returns those that
        changed. The goal keeps weight 1."""
        changed = []
        for c in cells:
            if c != self.goal and self.weight[c] != weight:
                self.weight[c] = weight
                changed.append(c)
        # an edge u -> c changed for every neighbour u of a changed cell c
        for c in changed:
            for u, _ in self._nbrs[c]:
                self.update_vertex(u)
        return changed

    def set_blocked(self, cells: Iterable[int], value: bool) -> list[int]:
        """Block (weight ∞) or free (weight 1) `cells`; returns those that changed."""
        return self.set_weight(cells, INF if value else 1.0)

    def cost(self) -> float:
        """Cost [m] of the shortest path from the start to the goal (∞ if there is none)."""
        return self.g[self.start]

    def path(self, max_len: int | None = None) -> list[int]:
        """Cells from the start towards the goal by argmin c(s, s') + g(s'), at most `max_len`
        cells (all the way by default); [start] alone when there is no path. Ties (an
        8-connected grid has many equal-cost paths) go to the cell nearest the straight line
        from the start to the goal, then to the first in neighbour order."""
        out = [self.start]
        if self.g[self.start] == INF:
            return out
        limit = max_len if max_len is not None else self.nx * self.ny
        ny = self.ny
        si, sj = divmod(self.start, ny)
        gi, gj = divmod(self.goal, ny)
        di, dj = gi - si, gj - sj
        s = self.start
        g, weight = self.g, self.weight
        while s != self.goal and len(out) <= limit:
            best, nxt, off = INF, -1, INF
            for t, c in self._nbrs[s]:
                v = c * weight[t] + g[t]
                if v < best - _TIE:
                    best, nxt, off = v, t, abs((t // ny - si) * dj - (t % ny - sj) * di)
                elif v <= best + _TIE and v < INF:
                    o = abs((t // ny - si) * dj - (t % ny - sj) * di)  # |cross| ∝ offset
                    if o < off:
                        best, nxt, off = min(best, v), t, o
            if nxt < 0:
                break
            out.append(nxt)
            s = nxt
        return out


# Occupancy evidence and inflation (module docstring).
_HIT, _MISS, _EVIDENCE_MAX, _OCCUPIED = 3, 1, 4, 2
SOFT_WEIGHT = 5.0  # [-] entering a cell of the inflation margin costs 5x its length


def _disc(r_cells: float) -> list[tuple[int, int]]:
    """Cell offsets (di, dj) with centres within `r_cells` [cells] of the centre cell."""
    reach = math.floor(r_cells)
    return [
        (di, dj)
        for di in range(-reach, reach + 1)
        for dj in range(-reach, reach + 1)
        if di * di + dj * dj <= r_cells * r_cells
    ]


@register("dstar")
class DStarPlanner:
    """D* Lite path on the sonar grid + the Sugeno controller on a look-ahead point."""

    name = "dstar"

    def __init__(
        self,
        task: Task,
        resolution: float = 0.2,  # [m] cell size
        inflation: float = 0.2,  # [m] added to the robot radius
        margin: float = 4.0,  # [m] first search window around start and goal
        max_margin: float = 16.0,  # [m] the window stops growing here
        lookahead: float | None = None,  # [m] default: the task's (VTPC) look-ahead
    ) -> None:
        self.goal = np.array(task.goal, dtype=float)
        self.start = np.array(task.start[:2], dtype=float)
        self.sonar_poses = np.array(task.sonar_poses, dtype=float).reshape(-1, 3)
        self.max_range = float(task.sonar_range)
        self.tol = float(task.goal_tolerance)
        self.res = float(resolution)
        self.margin = float(margin)
        self.max_margin = float(max_margin)
        self.lookahead = float(task.params.lookahead if lookahead is None else lookahead)
        self.controller = fuzzy.FuzzyController(task.max_wheel_speed)
        self._hard = _disc(task.radius / self.res)  # centre there: the disc touches the echo
        self._soft = _disc((task.radius + inflation) / self.res)
        self.i0 = self.j0 = self.nx = self.ny = 0  # the window: first cell, size [cells]
        self.evidence = np.zeros((0, 0), dtype=np.int8)
        self._build(self.start)

    # -- the grid window -----------------------------------------------------------------------

    def _build(self, pos: np.ndarray) -> None:
        """(Re)build the window around start, goal and `pos` (2,) [m] with the current margin,
        keeping the evidence gathered so far, and restart D* Lite on it."""
        lo = np.minimum(np.minimum(self.start, self.goal), pos) - self.margin
        hi = np.maximum(np.maximum(self.start, self.goal), pos) + self.margin
        i0, j0 = (int(v) for v in np.floor(lo / self.res))
        i1, j1 = (int(v) for v in np.ceil(hi / self.res))
        onx, ony = self.evidence.shape
        if self.evidence.size:  # the new window always holds the old one
            i0, j0 = min(i0, self.i0), min(j0, self.j0)
            i1, j1 = max(i1, self.i0 + onx), max(j1, self.j0 + ony)
        nx, ny = i1 - i0, j1 - j0
        ev = np.zeros((nx, ny), dtype=np.int8)
        if self.evidence.size:  # copy the old window's evidence into the new one
            oi, oj = self.i0 - i0, self.j0 - j0
            ev[oi : oi + onx, oj : oj + ony] = self.evidence
        self.i0, self.j0, self.nx, self.ny = i0, j0, nx, ny
        self.evidence = ev
        self.occupied = ev >= _OCCUPIED
        n = nx * ny
        self.hard = [0] * n  # occupied cells whose hard disc covers each cell
        self.soft = [0] * n  # ... whose soft disc does
        for i, j in zip(*np.nonzero(self.occupied), strict=True):
            self._cover(int(i), int(j), +1)
        weights = [self._weight(c) for c in range(n)]
        start = self._cell(pos)
        goal = self._cell(self.goal)
        self.ds = DStarLite(nx, ny, self.res, start, goal, weights=weights)
        self.ds.compute_shortest_path()

    def _cell(self, xy: np.ndarray) -> int:
        i = min(max(math.floor(xy[0] / self.res) - self.i0, 0), self.nx - 1)
        j = min(max(math.floor(xy[1] / self.res) - self.j0, 0), self.ny - 1)
        return i * self.ny + j

    def _inside(self, xy: np.ndarray) -> bool:
        i = math.floor(xy[0] / self.res) - self.i0
        j = math.floor(xy[1] / self.res) - self.j0
        return 0 <= i < self.nx and 0 <= j < self.ny

    def _centre(self, c: int) -> tuple[float, float]:
        i, j = divmod(c, self.ny)
        return ((i + self.i0 + 0.5) * self.res, (j + self.j0 + 0.5) * self.res)

    def _weight(self, c: int) -> float:
        """Entry weight of cell `c`: ∞ inside a hard disc, SOFT_WEIGHT inside a soft one."""
        return INF if self.hard[c] else (SOFT_WEIGHT if self.soft[c] else 1.0)

    def _cover(self, i: int, j: int, delta: int) -> list[int]:
        """Add `delta` (±1) to the cover counts of the hard and soft discs around cell (i, j);
        returns the cells whose count went from 0 to 1 or back (their weight may change)."""
        flips = []
        ny, nx = self.ny, self.nx
        for disc, cover in ((self._hard, self.hard), (self._soft, self.soft)):
            for di, dj in disc:
                a, b = i + di, j + dj
                if 0 <= a < nx and 0 <= b < ny:
                    c = a * ny + b
                    before = cover[c]
                    cover[c] = before + delta
                    if (before == 0) != (cover[c] == 0):
                        flips.append(c)
        return flips

    # -- sonar -> grid -------------------------------------------------------------------------

    def _integrate(self, pose: np.ndarray, ranges: np.ndarray) -> None:
        """Misses along every beam, hits at every echo; D* Lite hears of each flipped cell."""
        x, y, th = (float(v) for v in pose)
        sp = self.sonar_poses
        c, s = math.cos(th), math.sin(th)
        ox = x + c * sp[:, 0] - s * sp[:, 1]
        oy = y + s * sp[:, 0] + c * sp[:, 1]
        heading = th + sp[:, 2]
        dx, dy = np.cos(heading), np.sin(heading)
        r = np.minimum(
            np.nan_to_num(np.asarray(ranges, dtype=float), nan=self.max_range), self.max_range
        )
        hit = r < self.max_range
        free_len = np.where(hit, r - self.res, r)  # stop one cell short of an echo
        step = 0.5 * self.res
        t = step * np.arange(0, math.ceil(self.max_range / step) + 1)  # (T,)
        along = t[None, :] <= free_len[:, None]  # (S, T)
        fx = (ox[:, None] + dx[:, None] * t[None, :])[along]
        fy = (oy[:, None] + dy[:, None] * t[None, :])[along]
        free = self._flat(fx, fy)
        hits = self._flat(ox[hit] + dx[hit] * r[hit], oy[hit] + dy[hit] * r[hit])
        free = np.setdiff1d(free, hits)  # unique, sorted: a hit wins within one scan
        ev = self.evidence.reshape(-1)
        ev[free] = np.maximum(ev[free] - _MISS, 0)
        ev[hits] = np.minimum(ev[hits] + _HIT, _EVIDENCE_MAX)
        touched = np.union1d(free, hits)
        occ = self.occupied.reshape(-1)
        now = ev[touched] >= _OCCUPIED
        changed = touched[now != occ[touched]]
        if changed.size == 0:
            return
        occ[changed] = ~occ[changed]
        flipped: set[int] = set()
        for cell in changed.tolist():
            i, j = divmod(cell, self.ny)
            flipped.update(self._cover(i, j, +1 if occ[cell] else -1))
        by_weight: dict[float, list[int]] = {}
        for c in sorted(flipped):  # sorted: the same update order in every process
            by_weight.setdefault(self._weight(c), []).append(c)
        for weight, cells in sorted(by_weight.items()):
            self.ds.set_weight(cells, weight)

    def _flat(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Unique flat indices of the cells holding points (xs, ys) [m] inside the window."""
        i = np.floor(xs / self.res).astype(np.int64) - self.i0
        j = np.floor(ys / self.res).astype(np.int64) - self.j0
        ok = (i >= 0) & (i < self.nx) & (j >= 0) & (j < self.ny)
        return np.unique(i[ok] * self.ny + j[ok])

    # -- one pulse -------------------------------------------------------------------------------

    def step(self, pose: np.ndarray, ranges: np.ndarray) -> tuple[float, float, vtpc.PlanResult]:
        pose = np.asarray(pose, dtype=float).reshape(3)
        pos = pose[:2]
        points = vtpc.echo_points(pose, ranges, self.sonar_poses, self.max_range)
        zeros = np.zeros(2)
        relevant = np.ones(points.shape[0], dtype=bool)
        if not self._inside(pos):
            self._build(pos)
        self.ds.move_start(self._cell(pos))  # km first, then the changed cells (Fig. 4)
        self._integrate(pose, ranges)
        self.ds.compute_shortest_path()
        if self.ds.cost() == INF and self.margin < self.max_margin:
            # one doubling per pulse: a rebuild takes a while, and lockstep waits at most
            # --step-timeout for this pulse's command (the robot stands still meanwhile)
            self.margin *= 2.0
            self._build(pos)
        waypoint = self._waypoint(pos)
        if waypoint is None or math.hypot(*(self.goal - pos)) <= self.tol:
            return 0.0, 0.0, vtpc.PlanResult(pos.copy(), zeros, zeros, zeros, points, relevant)
        vr, vl = self.controller.control(pose, waypoint)
        return vr, vl, vtpc.PlanResult(waypoint, zeros, zeros, zeros, points, relevant)

    def _waypoint(self, pos: np.ndarray) -> np.ndarray | None:
        """The point `lookahead` [m] along the path from `pos` (2,) [m]; None with no path."""
        if self.ds.cost() == INF:
            return None
        cells = self.ds.path(max_len=math.ceil(self.lookahead / self.res) + 2)
        pts = [self._centre(c) for c in cells[1:]]
        if cells[-1] == self.ds.goal:
            pts[-1:] = [(float(self.goal[0]), float(self.goal[1]))]
        if not pts:
            return self.goal.copy()
        left = self.lookahead
        px, py = float(pos[0]), float(pos[1])
        for qx, qy in pts:
            seg = math.hypot(qx - px, qy - py)
            if seg >= left:
                f = left / seg
                return np.array([px + f * (qx - px), py + f * (qy - py)])
            left -= seg
            px, py = qx, qy
        return np.array([px, py])  # the path (and so the goal) ends within the look-ahead
