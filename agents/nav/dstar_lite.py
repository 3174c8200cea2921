"""D* Lite: an incremental shortest path on an 8-connected grid (the search under `dstar`
and `vtpc-nav`'s route, agents/nav/route.py).

Reference: Koenig & Likhachev, "D* Lite", AAAI 2002 (the optimised version, Fig. 4: keys
[min(g, rhs) + h(s_start, s) + km; min(g, rhs)], km grows by h(s_last, s_start) as the robot
moves, so queued keys stay lower bounds without re-keying the queue). The search runs from
the goal to the robot; when cells change only their neighbours' rhs values are updated and
`compute_shortest_path` repairs g incrementally.

What the reference leaves open, and what we chose:

- Graph: moves of 1 and √2 cells. Entering cell v costs the move's length [m] times v's
  weight (1 free, in between = allowed but dear, ∞ blocked); leaving a cell costs nothing
  extra, so a robot whose own cell got blocked can still drive out, and the goal cell always
  weighs 1. The heuristic is the octile distance (consistent: every weight is >= 1).
  Diagonal moves between two blocked cells are allowed (an inflation margin keeps paths
  away from them).
- Keys are rounded to 1e-9 m: the same costs summed in another order differ by an ulp, and
  an exact comparison can then rank a key that ties with the start's just above it and stop
  the search one expansion early (hypothesis found two such cases; tests/test_planners.py).
- Path extraction follows argmin c(s, s') + g(s'); ties go to the cell nearest the straight
  line from the start to the goal, so the path is a staircase along it rather than an L.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from heapq import heappop, heappush

INF = math.inf
SQRT2 = math.sqrt(2.0)
_DIAG = SQRT2 - 1.0  # [cells] what a diagonal step adds to a straight one (octile distance)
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
        self._nbrs = _neighbour_table(nx, ny, res)
        self._reweighed = 0  # set_weights calls that changed a weight
        self._memo: tuple[int, int, int, int | None] | None = None  # what `_path` was for
        self._path: list[int] = []

    # -- the reference's primitives ----------------------------------------------------------

    def h(self, a: int, b: int) -> float:
        """Octile distance [m] between cells `a` and `b`: consistent, as every weight >= 1."""
        di = abs(a // self.ny - b // self.ny)
        dj = abs(a % self.ny - b % self.ny)
        return self.res * (max(di, dj) + (SQRT2 - 1.0) * min(di, dj))

    def key(self, s: int) -> Key:
        g, rhs = self.g[s], self.rhs[s]
        m = rhs if rhs < g else g  # min(g, rhs)
        ny = self.ny  # h(start, s) inline (the hottest call of a search)
        di = abs(self.start // ny - s // ny)
        dj = abs(self.start % ny - s % ny)
        h = self.res * ((di if di >= dj else dj) + _DIAG * (dj if di >= dj else di))
        return (round(m + h + self.km, _KEY_DIGITS), round(m, _KEY_DIGITS))

    def _push(self, s: int) -> None:
        k = self.key(s)
        self._open[s] = k
        heappush(self._heap, (k, s))

    def update_vertex(self, u: int) -> None:
        rhs = self.rhs
        if u != self.goal:
            g, weight = self.g, self.weight
            best = INF
            for d, c in self._nbrs[u]:
                v = c * weight[u + d] + g[u + d]
                if v < best:
                    best = v
            rhs[u] = best
        self._open.pop(u, None)
        if self.g[u] != rhs[u]:
            self._push(u)

    def compute_shortest_path(self) -> None:
        g, rhs, open_, weight = self.g, self.rhs, self._open, self.weight
        heap, nbrs, goal, start, key = self._heap, self._nbrs, self.goal, self.start, self.key
        ny, res, km = self.ny, self.res, self.km
        si, sj = start // ny, start % ny
        # key(start) changes only with g[start] and rhs[start] (km and the start are fixed
        # here): kept with the two values it was taken from
        seen: tuple[float, float] | None = None
        k_start: Key = (INF, INF)
        while True:
            while heap:  # the top of the queue, past stale entries
                k_old, u = heap[0]
                if open_.get(u) == k_old:
                    break
                heappop(heap)  # stale entry (removed or re-keyed)
            else:
                break
            now = (g[start], rhs[start])
            if now != seen:
                seen, k_start = now, key(start)
            if not (k_old < k_start or now[1] != now[0]):
                break
            k_new = key(u)
            if k_old < k_new:
                open_[u] = k_new
                heappush(heap, (k_new, u))
                continue
            self.expanded += 1
            del open_[u]
            if g[u] > rhs[u]:
                g[u] = gu = rhs[u]
                wu = weight[u]
                if wu == INF:
                    continue  # nothing may enter u: its predecessors gain nothing from it
                for d, c in nbrs[u]:
                    s = u + d
                    v = c * wu + gu
                    if s != goal and v < rhs[s]:
                        rhs[s] = v
                        open_.pop(s, None)
                        gs = g[s]
                        if gs != v:  # push s with key(s), inline (rhs[s] = v)
                            m = v if v < gs else gs
                            di, dj = abs(si - s // ny), abs(sj - s % ny)
                            h = res * ((di if di >= dj else dj) + _DIAG * (dj if di >= dj else di))
                            k = (round(m + h + km, _KEY_DIGITS), round(m, _KEY_DIGITS))
                            open_[s] = k
                            heappush(heap, (k, s))
            else:
                g[u] = INF
                self.update_vertex(u)
                for d, _c in self._nbrs[u]:
                    self.update_vertex(u + d)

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
        return self.set_weights((c, weight) for c in cells)

    def set_weights(self, weights: Iterable[tuple[int, float]]) -> list[int]:
        """Give each cell of the (cell, weight) pairs its entry weight; returns the cells
        that changed. The goal keeps weight 1. One call for many weights repairs each
        neighbour of the changed cells once, where one call per weight would repeat those
        next to cells of two weights (the same result: rhs depends on the final weights)."""
        changed = []
        before: dict[int, float] = {}  # each changed cell's weight before this call
        for c, weight in weights:
            if c != self.goal and self.weight[c] != weight:
                before.setdefault(c, self.weight[c])
                self.weight[c] = weight
                changed.append(c)
        if changed:
            self._reweighed += 1
        self._repair(before)
        return changed

    def _repair(self, before: dict[int, float]) -> None:
        """Bring every neighbour u of the cells of `before` (cell -> its weight before they
        changed) up to date: rhs and its place in the open list, each u once, in order of
        first appearance (`update_vertex` inline).

        rhs[u] is always exactly min over u's neighbours v of len(u, v)·weight[v] + g[v]
        (every step of the search keeps it so), and a min is exact in any order. So a
        neighbour whose weight fell only lowers its term: rhs[u] = min(rhs[u], new term),
        the same number as the 8-neighbour scan; one whose weight rose changes nothing
        when its old term lay above rhs[u]. Only when a risen term was the minimum is rhs[u]
        scanned afresh (most changes are cells seen for the first time, whose weight
        falls)."""
        nbrs, g, rhs, w, open_, goal = (
            self._nbrs,
            self.g,
            self.rhs,
            self.weight,
            self._open,
            self.goal,
        )
        # u -> the least new term of its fallen neighbours, or None: scan u afresh
        low: dict[int, float | None] = {}
        for c, was in before.items():
            now, gc = w[c], g[c]
            for d, ln in nbrs[c]:
                u = c + d
                m = low.get(u, INF)
                if m is None:
                    continue
                if now < was:
                    v = ln * now + gc
                    low[u] = v if v < m else m
                elif ln * was + gc > rhs[u]:  # rose, but was not the minimum
                    low[u] = m
                else:
                    low[u] = None
        heap, ny, res, km = self._heap, self.ny, self.res, self.km
        si, sj = self.start // ny, self.start % ny
        for u, m in low.items():
            if u != goal:
                if m is None:
                    best = INF
                    for d, ln in nbrs[u]:
                        v = ln * w[u + d] + g[u + d]
                        if v < best:
                            best = v
                    rhs[u] = best
                elif m < rhs[u]:
                    rhs[u] = m
            open_.pop(u, None)
            gu, ru = g[u], rhs[u]
            if gu != ru:  # `_push(u)` inline
                mk = ru if ru < gu else gu
                di, dj = abs(si - u // ny), abs(sj - u % ny)
                h = res * ((di if di >= dj else dj) + _DIAG * (dj if di >= dj else di))
                k = (round(mk + h + km, _KEY_DIGITS), round(mk, _KEY_DIGITS))
                open_[u] = k
                heappush(heap, (k, u))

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
        from the start to the goal, then to the first in neighbour order. The last answer
        is kept: it holds until the start, a g value (an expansion) or a weight changes."""
        memo = (self.start, self.expanded, self._reweighed, max_len)
        if memo != self._memo:
            self._memo, self._path = memo, self._extract(max_len)
        return list(self._path)

    def _extract(self, max_len: int | None) -> list[int]:
        """`path` computed afresh."""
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
            for d, c in self._nbrs[s]:
                t = s + d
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


def _neighbour_table(nx: int, ny: int, res: float) -> list[tuple[tuple[int, float], ...]]:
    """For each cell of an nx x ny grid, its (neighbour - cell, length [m]) pairs for the
    neighbours inside the grid, in `_NEIGHBOURS` order. Offsets, not cells: the cells of
    one border class (inside, each edge, each corner) share one tuple, so the table is a
    list of references (8 bytes a cell) rather than a tuple of pairs per cell."""
    shared: dict[tuple[bool, bool, bool, bool], tuple[tuple[int, float], ...]] = {}

    def pairs(i: int, j: int) -> tuple[tuple[int, float], ...]:
        cls = (i == 0, i == nx - 1, j == 0, j == ny - 1)
        if cls not in shared:
            shared[cls] = tuple(
                (di * ny + dj, ln * res)
                for (di, dj), ln in zip(_NEIGHBOURS, _LENGTHS, strict=True)
                if 0 <= i + di < nx and 0 <= j + dj < ny
            )
        return shared[cls]

    table: list[tuple[tuple[int, float], ...]] = []
    for i in range(nx):
        inner = [pairs(i, 1)] * (ny - 2) if ny > 2 else []
        table.extend([pairs(i, 0), *inner, *([pairs(i, ny - 1)] if ny > 1 else [])])
    return table
