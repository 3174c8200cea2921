"""A route from the robot's own sonar: D* Lite on the occupancy grid of agents/nav/grid.py,
and the way-point along it (not in the paper).

The grid — evidence, covers, the window — is agents/nav/grid.py's `SonarGrid`, which
`SonarRoute` extends, and its straight-way tests are agents/nav/sight.py's: the three share
one window that grows and is rebuilt as a whole, and every rule changes weights through the
same cover counts, so they are one object in three modules.

Used by `dstar` (which drives the route with the fuzzy controller) and by `vtpc-nav` (whose
route way-point becomes VTPC's variable target). The robot knows only its task and its
scans: no map, no bounds.

What we chose:

- Search: D* Lite (agents/nav/dstar_lite.py) from the goal to the robot on the grid's
  8-connected cells, each entered at its weight; it repairs incrementally as the grid
  reports cells whose weight may have changed.
- Extent: if the robot leaves the window, the window grows to take it in; if no path
  exists inside it, or the robot has stood within `edge_cells` of a side the fence does
  not close for `edge_wait` scans (`vtpc-nav`: 2 cells, 5 s), the margin doubles (once per
  pulse, up to `max_margin` = 16 m). Either
  way the grid copies its evidence into the larger window and D* Lite restarts from
  scratch on it (incremental repair only holds on a fixed graph).
- Forgetting (`forget_young` > 0, `vtpc-nav`): with no way out on the largest window,
  walls younger than `forget_young` scans and farther than `forget_near` from the robot
  go back to unknown (once per `forget_young` scans), once no way out has lasted
  `forget_wait` scans: a cone's arc across a gap seen from afar closes it for a moment,
  until the robot, driving on along its last route, comes near enough to see through.
  In a site where every goal can be
  reached, no way out means something that came lately blocks it — robots met in a
  corridor the robot then backed out of — and the robot must go and look again.
- No headway (`stuck_scans` > 0, `vtpc-nav`: 30 s): when the route's cost has not once
  fallen `stuck_drop` (0.5 m) below where it stood `stuck_scans` scans before, the walls on
  cells where a moving echo lay within `moved_keep` scans (60 s; agents/nav/moved.py: the
  planner's moving echoes and the cells round them, where no wall stood already) and that
  no echo has hit for `unhit_scans` (5 s) go back to unknown when farther than
  `forget_near`, and the count starts again. Robots that met head-on in a corridor stood
  long enough to become each other's walls, backed out, and toured their rooms for
  60-100 s, the route leading round through the unknown space behind the corridor's
  walls: no way out never came (corridors 9408, 9455, 9468). Forgetting what no way out
  forgets instead (young walls and walls some beam once saw empty) cost door swaps and
  slaloms: real walls went too, and the robot drove to look at them again; forgetting
  robots the sonar still sees (no `unhit_scans`) cost corridor 9031, four robots jammed
  in the corridor driving into each other's places for 150 s.
- Way-point: the point `lookahead` along the path from the robot, the exact goal when the
  path ends closer than that; cell centres are path vertices, the goal replaces the last.
  With `sight` it stays where the robot can drive straight to (`in_sight`); with
  `sight_wide` (`vtpc-nav`) it first stays out of the soft margins too, so that round a
  wall end the robot does not cut the corner. With `aim` (`vtpc-nav`), where the next
  `aim` metres of path keep out of every margin, it lies towards the farthest path vertex
  in sight within them instead, not on the staircase of cell centres itself.
"""

from __future__ import annotations

import collections
import itertools
import math

import numpy as np
import numpy.typing as npt

from vtpc.agents.nav.dstar_lite import INF, DStarLite
from vtpc.agents.nav.grid import SonarGrid
from vtpc.protocol.types import FloatArray

SIGHT_MIN = 0.3  # [m] the shortest look-ahead `waypoint(sight=True)` shrinks to


class SonarRoute(SonarGrid):
    """The robot's occupancy grid (`SonarGrid`) and D* Lite route to `goal` (module
    docstring)."""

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
        transient_scans: int = 0,  # [scans] see grid.py; 0 = every wall is hard
        transient_hold: int = 0,  # [scans] a transient cell occupied this long turns hard
        bounds: npt.ArrayLike | None = None,  # [m] xmin, ymin, xmax, ymax: the site's fence
        unknown_weight: float = 1.0,  # [-] entering a cell no beam has reached costs this
        forget_young: int = 0,  # [scans] with no way out, forget walls this young (0: never)
        forget_near: float = 1.5,  # [m] ... that lie farther than this from the robot
        forget_wait: int = 0,  # [scans] ... once no way out has lasted this long
        stuck_scans: int = 0,  # [scans] no headway this long forgets walls that moved (0: not)
        stuck_drop: float = 0.5,  # [m] headway: the cost fell this much below where it was
        moved_keep: int = 0,  # [scans] ... walls where a moving echo lay this lately
        unhit_scans: int = 0,  # [scans] ... and that no echo has hit for longer than this
        exact: bool = False,  # draw a wall cell's discs round where its echo lay
        sure_range: float = 0.0,  # [m] a cone echo farther than this only confirms walls
        sight_wide: bool = False,  # `waypoint(sight=True)` keeps out of soft cover first
        near: float = 0.0,  # [m] beyond the radius: the inner margin, dearer (0: none)
        hard: float | None = None,  # [m] blocked within this of an echo (None: `radius`)
        hard_transient: float | None = None,  # [m] ... of a transient one (None: `hard`)
        edge_cells: int = 0,  # [cells] a robot this near an open window side ...
        edge_wait: int = 0,  # [scans] ... for this long grows the window (0 cells: never)
    ) -> None:
        self.sight_wide = sight_wide
        self.edge_cells, self.edge_wait = edge_cells, edge_wait
        self._edge_since: int | None = None  # scan since which the robot stands at the edge
        self.forget_young, self.forget_near = forget_young, float(forget_near)
        self.forget_wait = forget_wait
        self._blocked: int | None = None  # scan since which no way out exists
        self.stuck_scans, self.stuck_drop = stuck_scans, float(stuck_drop)
        self.unhit_scans = unhit_scans
        self._costs: collections.deque[float] = collections.deque(maxlen=stuck_scans + 1)
        self._forgot = -(1 << 40)
        self.max_margin = float(max_margin)
        self._kept: list[tuple[float, float]] = []  # the last path's first metres
        super().__init__(
            start,
            goal,
            radius,
            sonar_poses,
            max_range,
            beam_width=beam_width,
            resolution=resolution,
            inflation=inflation,
            margin=margin,
            rays=rays,
            transient_scans=transient_scans,
            transient_hold=transient_hold,
            bounds=bounds,
            unknown_weight=unknown_weight,
            exact=exact,
            sure_range=sure_range,
            near=near,
            hard=hard,
            hard_transient=hard_transient,
            moved_keep=moved_keep,
        )
        self._search(self.start)

    def _build(self, pos: npt.NDArray[np.float64]) -> None:
        """(Re)build the window around start, goal and `pos` (2,) [m] with the current margin,
        keeping the evidence gathered so far, and restart D* Lite on it."""
        self._window(pos)
        self._search(pos)

    def _search(self, pos: npt.NDArray[np.float64]) -> None:
        """D* Lite afresh on the whole window, from the robot at `pos` (2,) [m]."""
        weights = self._weights(range(self.nx * self.ny))
        start = self._cell(pos)
        goal = self._cell(self.goal)
        self.ds = DStarLite(self.nx, self.ny, self.res, start, goal, weights=weights)
        self.ds.compute_shortest_path()

    def integrate(
        self,
        pose: npt.NDArray[np.float64],
        ranges: npt.ArrayLike,
        static: npt.NDArray[np.bool_] | None = None,
    ) -> set[int]:
        """`SonarGrid.integrate`; D* Lite hears of each cell whose weight may have changed."""
        flipped = super().integrate(pose, ranges, static)
        if flipped:
            self._reweigh(flipped)
        return flipped

    def _reweigh(self, flipped: set[int]) -> None:
        """Tell D* Lite the new weight of every cell of `flipped`."""
        # sorted: the same update order in every process
        cells = sorted(flipped)
        self.ds.set_weights(zip(cells, self._weights(cells), strict=True))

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
        elif self.margin < self.max_margin and self._hugs_edge():
            self.margin *= 2.0  # as for no path, one doubling per pulse
            self._build(pos)
        elif self.ds.cost() == INF and self.forget_young > 0:
            if self._blocked is None:
                self._blocked = self.pulse
            if self.pulse - self._blocked >= self.forget_wait:
                self._forget(pos)
        if self.ds.cost() < INF:
            self._blocked = None
        if self.stuck_scans > 0 and self._no_headway():
            self._costs.clear()  # the count starts again
            stale = self.moved_unseen(self.unhit_scans)
            flipped = self._forget_cells(pos, 0, self.forget_near, stale)
            if flipped:
                self._reweigh(flipped)
                self.ds.compute_shortest_path()

    def _no_headway(self) -> bool:
        """Whether the route's cost, this scan's included, has not once fallen `stuck_drop`
        below where it stood `stuck_scans` scans ago (module docstring, "No headway")."""
        costs = self._costs
        costs.append(self.ds.cost())
        if len(costs) <= self.stuck_scans:
            return False
        return min(itertools.islice(costs, 1, None)) >= costs[0] - self.stuck_drop

    def _hugs_edge(self) -> bool:
        """Whether the robot has stood within `edge_cells` cells of a window side the fence
        does not close for `edge_wait` scans after the first there. The window's edge is no
        wall, but the route treats the room beyond it as if it were (door swap 8601: a
        1.1 m door near the fence, 0.35 m of it inside the window; the route led along the
        jamb and the robot, held there, never left the window, which only then would have
        grown). A robot that only passes the edge (backing off in a corridor's mouth) keeps
        its window: a larger one holds more unknown room for the route to try."""
        if self.edge_cells <= 0 or not self.at_edge(self.ds.start, self.edge_cells):
            self._edge_since = None
            return False
        if self._edge_since is None:
            self._edge_since = self.pulse
        if self.pulse - self._edge_since < self.edge_wait:
            return False
        self._edge_since = None
        return True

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
        flipped = self._forget_cells(pos, self.forget_young, self.forget_near)
        if not flipped:
            return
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

    def _from_nearest(self, pos: npt.NDArray[np.float64]) -> list[tuple[float, float]]:
        """The kept path from its vertex nearest `pos` on, starting at `pos`."""
        px, py = float(pos[0]), float(pos[1])
        k = min(
            range(len(self._kept)),
            key=lambda i: (self._kept[i][0] - px) ** 2 + (self._kept[i][1] - py) ** 2,
        )
        return [(px, py), *self._kept[k + 1 :]] if k + 1 < len(self._kept) else [(px, py)]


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
