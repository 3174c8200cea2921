"""The static map as line segments, circles and convex quads, and disc clearance against it.

Model: rectangles and thick polyline walls are convex quads; their edges are segments (what
sonar rays hit and what robot discs keep clear of) and their interiors are solid (a centre
inside one is a collision). Zero-thickness walls are bare segments. The bounds rectangle is
a wall: its four edges are segments, its inside is free and everything outside it is solid.
Robots and movers are discs supplied per call.

Broad phase: ``BoxGrid`` bins axis-aligned boxes on a uniform grid so that the clearance
check here and the sonar cast (world/sonar.py) test each robot only against what is near it
(about linear in robots and obstacles). The culled paths give bit-for-bit the results of the
brute-force ones (``culling=False``): the same per-pair arithmetic, and only pairs that cannot
be the minimum are skipped (tests/test_scale.py checks the equality on random maps).

Not modelled: joints of thick polylines are not mitred or rounded (each piece is its own
rectangle, so a small wedge is missing on the outside of a bend), and shapes do not move.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
T = TypeVar("T")

RectSpec = tuple[ArrayLike, ArrayLike, float]  # center (2,) [m], size (2,) [w, h] [m], angle [rad]
WallSpec = tuple[ArrayLike, float]  # points (P, 2) [m], thickness [m]
CircleSpec = tuple[ArrayLike, float]  # center (2,) [m], radius [m]


@dataclass(frozen=True, eq=False)  # eq on ndarray fields is ambiguous; identity instead
class StaticMap:
    """Everything that does not move. Arrays are read-only."""

    segments: FloatArray  # (M, 4) x0 y0 x1 y1 [m]: bounds edges, rect and wall edges
    circles: FloatArray  # (C, 3) cx cy r [m]: static circles
    polygons: FloatArray  # (P, 4, 2) [m]: convex quads (rects and thick walls), solid inside
    bounds: FloatArray  # (4,) xmin ymin xmax ymax [m]
    # broad-phase structures of the static shapes, built on first use (``cached``)
    _cache: dict[Any, Any] = field(default_factory=dict, init=False, repr=False)

    def cached(self, key: Any, build: Callable[[], T]) -> T:
        """``build()`` once per key for this map (its arrays never change)."""
        if key not in self._cache:
            self._cache[key] = build()
        value: T = self._cache[key]
        return value


def rect_corners(center: ArrayLike, size: ArrayLike, angle: float) -> FloatArray:
    """Corners (4, 2) [m] of a rectangle, counter-clockwise.

    center: (2,) [m]; size: (2,) [w, h] [m], w along the rotated x axis; angle: [rad].
    """
    c = np.asarray(center, dtype=np.float64).reshape(2)
    half_w, half_h = 0.5 * np.asarray(size, dtype=np.float64).reshape(2)
    local = np.array([[-half_w, -half_h], [half_w, -half_h], [half_w, half_h], [-half_w, half_h]])
    cos_a, sin_a = np.cos(angle), np.sin(angle)
    rot = np.array([[cos_a, -sin_a], [sin_a, cos_a]])
    corners: FloatArray = local @ rot.T + c
    return corners


def wall_polygons(points: ArrayLike, thickness: float) -> list[FloatArray]:
    """Each piece of a polyline as a rectangle (4, 2) [m] of the given thickness, CCW.

    points: (P, 2) [m], P >= 2; thickness: [m], >= 0 (0 gives a degenerate rectangle, as does
    a zero-length piece). Returns P - 1 quads.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if thickness < 0:
        raise ValueError(f"wall thickness must be >= 0, got {thickness}")
    p0, p1 = pts[:-1], pts[1:]  # (P - 1, 2) each
    d = p1 - p0
    length = np.hypot(d[:, 0], d[:, 1])[:, None]
    normal = np.column_stack([-d[:, 1], d[:, 0]]) / np.where(length > 0, length, 1.0)
    off = 0.5 * thickness * normal  # zero for zero-length pieces
    quads = np.stack([p0 - off, p1 - off, p1 + off, p0 + off], axis=1)  # (P - 1, 4, 2)
    return list(quads)


def _polygon_edges(polygon: FloatArray) -> FloatArray:
    """Edges (4, 4) x0 y0 x1 y1 of a quad (4, 2)."""
    return np.concatenate([polygon, np.roll(polygon, -1, axis=0)], axis=1)


def _readonly(a: FloatArray) -> FloatArray:
    a.setflags(write=False)
    return a


def build_static_map(
    bounds: ArrayLike,
    rects: Sequence[RectSpec] = (),
    walls: Sequence[WallSpec] = (),
    circles: Sequence[CircleSpec] = (),
) -> StaticMap:
    """Assemble the static map.

    bounds: (4,) xmin ymin xmax ymax [m]; rects: (center (2,) [m], size (2,) [m], angle [rad]);
    walls: (points (P, 2) [m], thickness [m]); circles: (center (2,) [m], radius [m]).
    Zero-thickness walls contribute their centre line only (no polygon).
    """
    b = np.asarray(bounds, dtype=np.float64).reshape(4).copy()
    xmin, ymin, xmax, ymax = b
    if not (xmin < xmax and ymin < ymax):
        raise ValueError(f"bounds must be xmin < xmax, ymin < ymax, got {b.tolist()}")
    box = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]])
    segments: list[FloatArray] = [_polygon_edges(box)]
    polygons: list[FloatArray] = []
    for center, size, angle in rects:
        if np.any(np.asarray(size, dtype=np.float64) < 0):
            raise ValueError(f"rect size must be >= 0, got {size!r}")
        quad = rect_corners(center, size, angle)
        polygons.append(quad)
        segments.append(_polygon_edges(quad))
    for points, thickness in walls:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if thickness > 0:
            for quad in wall_polygons(pts, thickness):
                polygons.append(quad)
                segments.append(_polygon_edges(quad))
        else:
            segments.append(np.concatenate([pts[:-1], pts[1:]], axis=1))
    circle_rows = np.zeros((0, 3))
    if circles:
        circle_rows = np.array(
            [[*np.asarray(c, dtype=np.float64).reshape(2), float(r)] for c, r in circles]
        )
        if np.any(circle_rows[:, 2] < 0):
            raise ValueError("circle radius must be >= 0")
    segs = np.concatenate(segments, axis=0)
    # Zero-length edges (degenerate rects, repeated polyline points) hit nothing; drop them.
    segs = segs[np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]) > 0]
    polys = np.stack(polygons) if polygons else np.zeros((0, 4, 2))
    return StaticMap(
        segments=_readonly(np.ascontiguousarray(segs)),
        circles=_readonly(circle_rows),
        polygons=_readonly(polys),
        bounds=_readonly(b),
    )


def point_segment_distance(points: ArrayLike, segments: ArrayLike) -> FloatArray:
    """Distance (N, M) [m] from each point (N, 2) [m] to each segment (M, 4) x0 y0 x1 y1 [m]."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    s = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    ex, ey = s[:, 2] - s[:, 0], s[:, 3] - s[:, 1]
    return _segment_distance(p[:, 0:1], p[:, 1:2], s[:, 0], s[:, 1], ex, ey, ex * ex + ey * ey)


def _segment_distance(
    px: FloatArray,
    py: FloatArray,
    ax: FloatArray,
    ay: FloatArray,
    ex: FloatArray,
    ey: FloatArray,
    len2: FloatArray,
) -> FloatArray:
    """Distance [m] from points (px, py) to segments a + u e, u in [0, 1]; len2 = |e|^2.
    Elementwise on arrays that broadcast: the brute-force (N, 1) x (M,) and the culled
    per-pair (K,) paths share this arithmetic, so they agree bit for bit."""
    apx, apy = px - ax, py - ay
    dot = apx * ex + apy * ey
    # pieces shorter than 1e-12 m are points: u = 0 (no 1/length blow-up)
    long = len2 > 1e-24
    u = np.where(long, np.clip(dot / np.where(long, len2, 1.0), 0.0, 1.0), 0.0)
    dist: FloatArray = np.hypot(apx - u * ex, apy - u * ey)
    return dist


def point_in_polygons(
    points: ArrayLike, polygons: ArrayLike, *, culling: bool | None = None
) -> NDArray[np.bool_]:
    """True (N,) where a point (N, 2) [m] is strictly inside any convex polygon (P, V, 2) [m].

    Works for either winding; degenerate (zero-area) polygons contain nothing. ``culling``:
    True tests each point only against polygons whose box holds it, False against every
    polygon, None picks by problem size; the answers are identical.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    poly = np.asarray(polygons, dtype=np.float64)
    if poly.size == 0:
        return np.zeros(p.shape[0], dtype=bool)
    poly = poly.reshape(poly.shape[0], -1, 2)
    if use_culling(culling, p.shape[0], poly.shape[0] * poly.shape[1], p, poly, cached=False):
        qi, _ = _inside_pairs(p, _polygon_index(poly))
        found = np.zeros(p.shape[0], dtype=bool)
        found[qi] = True
        return found
    result: NDArray[np.bool_] = np.any(_inside_each(p, poly), axis=1)
    return result


def inside_polygons(
    points: ArrayLike, static_map: StaticMap, *, culling: bool | None = None
) -> NDArray[np.bool_]:
    """``point_in_polygons`` against the map's polygons, with the broad phase built once per
    map. points: (N, 2) [m], or (N, G, 2) [m]: N groups of G nearby points (a robot's
    sonars), each group looked up through one box; returns (N,) or (N, G)."""
    m = static_map
    pts = np.asarray(points, dtype=np.float64)
    groups = pts if pts.ndim == 3 else pts.reshape(-1, 1, 2)  # (N, G, 2)
    n, g = groups.shape[0], groups.shape[1]
    found = np.zeros((n, g), dtype=bool)
    if m.polygons.shape[0] == 0 or found.size == 0:
        return found.reshape(pts.shape[:-1])
    edges = m.polygons.shape[0] * m.polygons.shape[1]  # the brute-force test's work per point
    if not (use_culling(culling, n * g, edges, groups) and moderate_map(m)):
        return point_in_polygons(groups.reshape(-1, 2), m.polygons, culling=False).reshape(
            pts.shape[:-1]
        )
    polys, grid, layer, edge = m.cached("polygons", lambda: _polygon_index(m.polygons))
    box_lo, box_hi = _fold(groups, np.minimum), _fold(groups, np.maximum)
    for qi, pi in layer.pairs(grid.query(box_lo, box_hi)):
        rel = groups[qi, :, None, :] - polys[pi, None]  # (K, G, V, 2)
        e = edge[pi, None]
        cross = e[..., 0] * rel[..., 1] - e[..., 1] * rel[..., 0]
        inside = np.all(cross > 0, axis=-1) | np.all(cross < 0, axis=-1)  # (K, G)
        k, j = np.nonzero(inside)
        found[qi.take(k), j] = True
    return found.reshape(pts.shape[:-1])


def _fold(a: FloatArray, op: np.ufunc) -> FloatArray:
    """``op`` (np.minimum / np.maximum) over axis 1 of a (N, G, 2), as log2(G) elementwise
    calls: numpy's reductions over a short middle axis pay a loop setup per row."""
    while a.shape[1] > 1:
        h = a.shape[1] // 2
        folded = op(a[:, :h], a[:, h : 2 * h])
        a = folded if a.shape[1] % 2 == 0 else np.concatenate([folded, a[:, 2 * h :]], axis=1)
    result: FloatArray = a[:, 0]
    return result


def expand_groups(
    qi_group: np.ndarray, gi: np.ndarray, members: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Broad-phase (query, group) pairs -> (query, segment) pairs. qi_group, gi: (K,) int;
    members: (G, per_group) segment indices of each group, -1 = padding."""
    mem = members.take(gi, axis=0).ravel()  # (K * per_group,) the groups' segments
    flat = np.flatnonzero(mem >= 0)
    return qi_group.take(flat // members.shape[1]), mem.take(flat)


def clearance(
    centers: ArrayLike,
    radii: ArrayLike,
    static_map: StaticMap,
    discs: ArrayLike | None = None,
    disc_owner: ArrayLike | None = None,
    *,
    culling: bool | None = None,
) -> FloatArray:
    """Smallest gap (N,) [m] between each robot disc and anything else; negative = overlap.

    centers: (N, 2) [m]; radii: (N,) [m]; discs: (D, 3) cx cy r [m] (other robots, movers);
    disc_owner: (D,) int, the robot index a disc belongs to (ignored for that robot), -1 for
    movers. A centre inside a polygon or outside the bounds scores minus (its depth + radius).
    ``culling``: True measures each robot against what lies near it (a ``BoxGrid`` search that
    widens until the nearest thing is provably found), False against everything, None picks
    by problem size; the results are identical.
    """
    c = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
    r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (c.shape[0],))
    d = np.zeros((0, 3)) if discs is None else np.asarray(discs, dtype=np.float64).reshape(-1, 3)
    owner = (
        np.full(d.shape[0], -1)
        if disc_owner is None
        else np.asarray(disc_owner).reshape(d.shape[0])
    )
    m = static_map
    n_shapes = m.segments.shape[0] + m.circles.shape[0] + d.shape[0]
    if use_culling(culling, c.shape[0], n_shapes, c, r, d) and moderate_map(m):
        gap = _near_gaps(c, r, m, d, owner)
    else:
        gap = _all_gaps(c, r, m, d, owner, np.arange(c.shape[0]))
    polys = m.polygons
    if polys.shape[0]:
        if use_culling(culling, c.shape[0], polys.shape[0] * polys.shape[1], c) and moderate_map(m):
            qi, pi = _inside_pairs(c, m.cached("polygons", lambda: _polygon_index(polys)))
            nxt = np.roll(polys, -1, axis=1)
            ax, ay = polys[pi, :, 0], polys[pi, :, 1]  # (K, V) the inside pairs' edges
            ex, ey = nxt[pi, :, 0] - ax, nxt[pi, :, 1] - ay
            depth = _segment_distance(c[qi, 0:1], c[qi, 1:2], ax, ay, ex, ey, ex * ex + ey * ey)
            np.minimum.at(gap, qi, -(depth.min(axis=1) + r[qi]))
        else:
            inside = _inside_each(c, polys)  # (N, P)
            edges = np.concatenate([polys, np.roll(polys, -1, axis=1)], axis=2)  # (P, 4, 4)
            depth = point_segment_distance(c, edges.reshape(-1, 4)).reshape(c.shape[0], -1, 4)
            buried = np.where(inside, -(depth.min(axis=2) + r[:, None]), np.inf)
            gap = np.minimum(gap, buried.min(axis=1))
    xmin, ymin, xmax, ymax = m.bounds
    outside = (c[:, 0] < xmin) | (c[:, 0] > xmax) | (c[:, 1] < ymin) | (c[:, 1] > ymax)
    if np.any(outside):
        wall = np.min(point_segment_distance(c, m.segments[:4]), axis=1)
        gap = np.where(outside, np.minimum(gap, -(wall + r)), gap)
    result: FloatArray = gap
    return result


def _all_gaps(
    c: FloatArray, r: FloatArray, m: StaticMap, d: FloatArray, owner: ArrayLike, index: IntArray
) -> FloatArray:
    """Brute force: smallest gap (K,) [m] of discs c (K, 2), r (K,) (robot ``index`` (K,)) to
    every segment, static circle and disc d (D, 3) not owned by that robot."""
    gap = np.min(point_segment_distance(c, m.segments), axis=1, initial=np.inf) - r
    if m.circles.shape[0]:
        gap = np.minimum(gap, _disc_gaps(c, r, m.circles).min(axis=1))
    own = np.asarray(owner)[None, :] == index[:, None]  # (K, D)
    gaps = np.where(own, np.inf, _disc_gaps(c, r, d))
    result: FloatArray = np.minimum(gap, np.min(gaps, axis=1, initial=np.inf))
    return result


def _disc_gaps(centers: FloatArray, radii: FloatArray, discs: FloatArray) -> FloatArray:
    """Gap (N, D) [m] between discs (centers (N, 2), radii (N,)) and discs (D, 3)."""
    diff = centers[:, None, :] - discs[None, :, 0:2]
    gaps: FloatArray = np.hypot(diff[..., 0], diff[..., 1]) - radii[:, None] - discs[None, :, 2]
    return gaps


def _inside_each(points: FloatArray, polygons: FloatArray) -> NDArray[np.bool_]:
    """(N, P) strict inside test of points (N, 2) against convex polygons (P, V, 2)."""
    edge = np.roll(polygons, -1, axis=1) - polygons
    rel = points[:, None, None, :] - polygons[None]
    cross = edge[None, ..., 0] * rel[..., 1] - edge[None, ..., 1] * rel[..., 0]
    inside: NDArray[np.bool_] = np.all(cross > 0, axis=-1) | np.all(cross < 0, axis=-1)
    return inside


# --- broad phase ----------------------------------------------------------------------------

CULL_MIN_WORK = 1 << 14  # queries x shapes below which brute force is faster (measured)
CULL_MIN_QUERIES = 8  # fewer queries than this: building a grid costs more than it saves
_GRID_MAX_CELLS = 1 << 18  # a grid over a larger extent gets coarser cells
_PAIR_BATCH = 1 << 14  # candidate pairs per batch: temporaries stay in cache
_DENSE_RANGE = 16  # cell ranges up to this many cells are expanded as a dense block
_MODERATE = 1e100  # [m] beyond this squares could overflow: brute force (same results anyway)
# Box slack [m]: boxes are grown by SLACK_ABS + SLACK_REL * |largest coordinate| so that float
# rounding in the exact tests can never reach outside them.
SLACK_ABS = 1e-6
SLACK_REL = 1e-12
_CLEARANCE_CELL = 2.0  # [m] grid cell of the clearance search
_CLEARANCE_REACH = 1.5  # [m] first search reach beyond the largest robot radius
_BRUTE_REST = 1 << 15  # robots x shapes left unsettled by the search: brute force them
_POLYGON_CELL = 2.0  # [m] grid cell of the point-in-polygon broad phase


class BoxGrid:
    """A uniform grid frame for broad-phase culling: cells of side ``cell`` [m] from
    ``origin`` (2,) [m], ``shape`` (2,) cells. Points and boxes outside are clamped to the
    border cells, which keeps every overlapping pair (clamping is monotone) at some cost.
    Boxes are registered in layers (``layer``); ``query`` bins query boxes once for any
    number of layers. It finds boxes, not shapes: the exact test is the caller's."""

    def __init__(self, lo: ArrayLike, hi: ArrayLike, cell: float) -> None:
        """A frame over the extent of boxes lo, hi (B, 2) [m] (or the unit square if B = 0)."""
        lo_a = np.asarray(lo, dtype=np.float64).reshape(-1, 2)
        hi_a = np.asarray(hi, dtype=np.float64).reshape(-1, 2)
        self.origin = lo_a.min(axis=0) if lo_a.size else np.zeros(2)
        top = hi_a.max(axis=0) if hi_a.size else np.ones(2)
        span = np.maximum(top - self.origin, 0.0)
        sx, sy = float(span[0]), float(span[1])
        # no finer than _GRID_MAX_CELLS cells: (sx / cell + 1) (sy / cell + 1) <= max
        floor = max(math.sqrt(sx * sy / _GRID_MAX_CELLS), max(sx, sy) / _GRID_MAX_CELLS, 1e-9)
        cell = max(float(cell), floor)
        while (sx / cell + 1.0) * (sy / cell + 1.0) > _GRID_MAX_CELLS:
            cell *= 1.5
        self.cell = cell
        self.shape = (np.floor(span / cell) + 1).astype(np.intp)
        self._last = (self.shape - 1).astype(np.float64)

    def cells(self, points: FloatArray) -> IntArray:
        """Cell (N, 2) [ix, iy] of each point (N, 2) [m], clamped to the grid."""
        rel = np.minimum(np.maximum((points - self.origin) / self.cell, 0.0), self._last)
        cells: IntArray = rel.astype(np.intp)
        return cells

    def layer(self, lo: FloatArray, hi: FloatArray) -> BoxLayer:
        """Register boxes lo, hi (S, 2) [m] (finite, lo <= hi) in every cell they touch."""
        box, cell, flag = _cell_ranges(self.cells(lo), self.cells(hi), int(self.shape[0]))
        order = np.argsort(cell, kind="stable")
        count = np.bincount(cell, minlength=int(self.shape[0] * self.shape[1]))
        return BoxLayer(lo, hi, box[order], flag[order], count, np.cumsum(count) - count)

    def query(self, lo: FloatArray, hi: FloatArray) -> BoxQuery:
        """Bin query boxes lo, hi (Q, 2) [m] (finite, lo <= hi)."""
        owner, cell, flag = _cell_ranges(self.cells(lo), self.cells(hi), int(self.shape[0]))
        return BoxQuery(
            lo[:, 0].copy(), lo[:, 1].copy(), hi[:, 0].copy(), hi[:, 1].copy(), owner, cell, flag
        )


@dataclass(frozen=True)
class BoxQuery:
    lo_x: FloatArray  # (Q,) [m] query boxes, one array per coordinate (fast gathers)
    lo_y: FloatArray
    hi_x: FloatArray
    hi_y: FloatArray
    owner: IntArray  # (E,) query of each registration, non-decreasing
    cell: IntArray  # (E,) its cell id
    flag: NDArray[np.uint8]  # (E,) bit 0: first column of the query's range, bit 1: first row


class BoxLayer:
    """Boxes registered in every cell they touch, grouped by cell (CSR)."""

    def __init__(
        self,
        lo: FloatArray,
        hi: FloatArray,
        box: IntArray,
        flag: NDArray[np.uint8],
        count: IntArray,
        start: IntArray,
    ) -> None:
        self.lo_x, self.lo_y = lo[:, 0].copy(), lo[:, 1].copy()
        self.hi_x, self.hi_y = hi[:, 0].copy(), hi[:, 1].copy()
        self._box, self._flag, self._count, self._start = box, flag, count, start

    def __len__(self) -> int:
        return self.lo_x.size

    def pairs(self, q: BoxQuery, exact: bool = True) -> Iterator[tuple[IntArray, IntArray]]:
        """Batches of (query index (K,), box index (K,)), non-decreasing in the query index.

        Every pair of overlapping boxes comes exactly once: a pair is reported only in the
        lowest cell of the intersection of the two cell ranges (where the query's or the
        box's first column meets the query's or the box's first row). With ``exact`` False,
        pairs whose boxes only share a cell come too.
        """
        if self._box.size == 0 or q.cell.size == 0:
            return
        cnt = self._count[q.cell]
        busy = np.flatnonzero(cnt)
        if busy.size == 0:
            return
        cnt = cnt[busy]
        owner, flag = q.owner[busy], q.flag[busy]
        cum = np.cumsum(cnt)
        # per entry: position of its first pair in the layer minus its first pair overall
        offset = self._start[q.cell[busy]] - (cum - cnt)
        cuts = np.searchsorted(cum, np.arange(_PAIR_BATCH, int(cum[-1]), _PAIR_BATCH))
        edges = [0, *np.unique(cuts).tolist(), cnt.size]
        for e0, e1 in itertools.pairwise(edges):
            if e1 <= e0:
                continue
            n = cnt[e0:e1]
            base = int(cum[e0] - n[0])
            qi = np.repeat(owner[e0:e1], n)
            pos = np.arange(base, base + qi.size) + np.repeat(offset[e0:e1], n)
            si = self._box.take(pos)
            keep = (np.repeat(flag[e0:e1], n) | self._flag.take(pos)) == 3
            if exact:
                keep &= q.lo_x.take(qi) <= self.hi_x.take(si)
                keep &= self.lo_x.take(si) <= q.hi_x.take(qi)
                keep &= q.lo_y.take(qi) <= self.hi_y.take(si)
                keep &= self.lo_y.take(si) <= q.hi_y.take(qi)
            idx = np.flatnonzero(keep)
            yield qi.take(idx), si.take(idx)


def _cell_ranges(
    c0: IntArray, c1: IntArray, nx: int
) -> tuple[IntArray, IntArray, NDArray[np.uint8]]:
    """Every cell of each cell range [c0, c1] (n, 2): (range index (E,), cell id (E,), flags
    (E,): bit 0 = the range's first column, bit 1 = its first row), by range index."""
    w = c1 - c0 + 1
    if w.size == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0, np.uint8)
    wx_max, wy_max = int(w[:, 0].max()), int(w[:, 1].max())
    if wx_max * wy_max <= _DENSE_RANGE:
        # small ranges (rays, discs): a dense (n, wx_max * wy_max) block, then the valid ones
        ky, kx = np.divmod(np.arange(wx_max * wy_max), wx_max)
        valid = (kx < w[:, 0:1]) & (ky < w[:, 1:2])
        flat = np.flatnonzero(valid)
        owner, k = np.divmod(flat, wx_max * wy_max)
        kx, ky = kx.take(k), ky.take(k)
    else:
        cnt = w[:, 0] * w[:, 1]
        owner = np.repeat(np.arange(c0.shape[0]), cnt)
        k = np.arange(owner.size) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        ky, kx = np.divmod(k, w[:, 0].take(owner))
    cells = (c0[:, 1].take(owner) + ky) * nx + c0[:, 0].take(owner) + kx
    flags = (kx == 0).view(np.uint8) | ((ky == 0).view(np.uint8) << 1)
    return owner, cells, flags


def group_boxes(
    lo: FloatArray, hi: FloatArray, size: int = 4, extent: float = 1.5
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Consecutive boxes lo, hi (S, 2) [m] merged into groups of up to ``size`` whose union
    spans at most ``extent`` [m] along each axis (a rectangle's four edges become one box):
    (members (G, size), -1 padded; union lo (G, 2); union hi (G, 2)). A pair with a group is
    a pair with each member, so the broad phase handles a quarter of the boxes."""
    rows: list[list[int]] = []
    x0 = y0 = x1 = y1 = 0.0
    for i, (a, b, c, d) in enumerate(np.concatenate([lo, hi], axis=1).tolist()):
        if rows and len(rows[-1]) < size:
            u0, v0, u1, v1 = min(x0, a), min(y0, b), max(x1, c), max(y1, d)
            if u1 - u0 <= extent and v1 - v0 <= extent:
                rows[-1].append(i)
                x0, y0, x1, y1 = u0, v0, u1, v1
                continue
        rows.append([i])
        x0, y0, x1, y1 = a, b, c, d
    members = np.full((len(rows), size), -1, dtype=np.intp)
    for g, row in enumerate(rows):
        members[g, : len(row)] = row
    safe = np.where(members >= 0, members, members[:, :1])  # pad with the first member
    return members, lo[safe].min(axis=1), hi[safe].max(axis=1)


def use_culling(
    culling: bool | None, queries: int, shapes: int, *arrays: ArrayLike, cached: bool = True
) -> bool:
    """Whether to take the culled path: asked for (or, if None, worth it for ``queries`` x
    ``shapes`` pairs, and, when the grid is not ``cached`` but built for this call, enough
    queries to pay for it) and every input finite and moderate (else brute force, whose
    results the culled path would only reproduce)."""
    if culling is False:
        return False
    if culling is None and (
        queries * shapes < CULL_MIN_WORK or (not cached and queries < CULL_MIN_QUERIES)
    ):
        return False
    return all(_moderate(a) for a in arrays)


def moderate_map(m: StaticMap) -> bool:
    """Every coordinate of the map finite and moderate (checked once per map)."""
    return m.cached(
        "moderate", lambda: all(_moderate(a) for a in (m.segments, m.circles, m.polygons))
    )


def _moderate(a: ArrayLike) -> bool:
    x = np.asarray(a, dtype=np.float64)
    return x.size == 0 or bool(np.all(np.abs(x) < _MODERATE))


def slack(*arrays: ArrayLike) -> float:
    """[m] Box growth that float rounding in the exact tests cannot exceed (see SLACK_*)."""
    scale = max((float(np.abs(a).max()) for a in arrays if np.size(a)), default=0.0)
    return SLACK_ABS + SLACK_REL * scale


def static_boxes(m: StaticMap) -> tuple[FloatArray, FloatArray]:
    """Boxes lo, hi (M + C + P, 2) [m] of the map's segments, circles and polygons."""
    segs, circ, polys = m.segments, m.circles, m.polygons
    lo = np.concatenate(
        [
            np.minimum(segs[:, 0:2], segs[:, 2:4]),
            circ[:, 0:2] - circ[:, 2:3],
            polys.min(axis=1, initial=np.inf),
        ]
    )
    hi = np.concatenate(
        [
            np.maximum(segs[:, 0:2], segs[:, 2:4]),
            circ[:, 0:2] + circ[:, 2:3],
            polys.max(axis=1, initial=-np.inf),
        ]
    )
    return lo, hi


PolygonIndex = tuple[FloatArray, BoxGrid, "BoxLayer", FloatArray]


def _polygon_index(polys: FloatArray) -> PolygonIndex:
    """Convex polygons (P, V, 2) [m], a grid and layer of their boxes (grown by the slack)
    and their edges (P, V, 2) [m]."""
    grow = slack(polys)
    lo, hi = polys.min(axis=1) - grow, polys.max(axis=1) + grow
    grid = BoxGrid(lo, hi, _POLYGON_CELL)
    return polys, grid, grid.layer(lo, hi), np.roll(polys, -1, axis=1) - polys


def _inside_pairs(points: FloatArray, index: PolygonIndex) -> tuple[IntArray, IntArray]:
    """(point index, polygon index) of every point (N, 2) strictly inside one of the indexed
    convex polygons, from the polygons whose (grown) box holds the point."""
    polys, grid, layer, edge = index
    out_q, out_p = [], []
    for qi, pi in layer.pairs(grid.query(points, points)):
        rel = points[qi, None, :] - polys[pi]  # (K, V, 2)
        e = edge[pi]
        cross = e[..., 0] * rel[..., 1] - e[..., 1] * rel[..., 0]
        inside = np.flatnonzero(np.all(cross > 0, axis=-1) | np.all(cross < 0, axis=-1))
        out_q.append(qi.take(inside))
        out_p.append(pi.take(inside))
    if not out_q:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    return np.concatenate(out_q), np.concatenate(out_p)


SegmentLayer = tuple[BoxGrid, "BoxLayer", IntArray, tuple[FloatArray, ...]]


def _segment_layer(m: StaticMap) -> SegmentLayer:
    """Grid over the whole map and layer of its segments in groups (``group_boxes``, grown
    by the slack) for the clearance search, the groups' members, and the segments' a, e and
    |e|^2 arrays."""
    segs = m.segments
    grid = BoxGrid(*static_boxes(m), _CLEARANCE_CELL)
    grow = slack(segs)
    members, lo, hi = group_boxes(
        np.minimum(segs[:, 0:2], segs[:, 2:4]) - grow, np.maximum(segs[:, 0:2], segs[:, 2:4]) + grow
    )
    ax, ay = segs[:, 0].copy(), segs[:, 1].copy()
    ex, ey = segs[:, 2] - ax, segs[:, 3] - ay
    return grid, grid.layer(lo, hi), members, (ax, ay, ex, ey, ex * ex + ey * ey)


def _near_gaps(
    c: FloatArray, r: FloatArray, m: StaticMap, d: FloatArray, owner: IntArray
) -> FloatArray:
    """Smallest gap (N,) [m] of each disc to the segments, static circles and discs ``d``
    (not ``owner``'s own), by a widening search: robot i looks at the boxes within reach
    rho of its centre; anything outside is farther than rho, so a gap found below
    rho - r_i (less the rounding slack) is the minimum. Robots not settled look again at
    twice the reach, until the reach covers every box or so few are left that brute force
    is cheaper. Same arithmetic as the brute-force path, so the same numbers."""
    grid, seg_layer, members, (ax, ay, ex, ey, len2) = m.cached(
        "clearance", lambda: _segment_layer(m)
    )
    rings = np.concatenate([m.circles, d], axis=0)  # (C + D, 3) static circles, then discs
    ring_owner = np.concatenate([np.full(m.circles.shape[0], -1), owner]).astype(np.intp)
    # rounding in a pair's distance is bounded by the slack of both sides' coordinates: the
    # static boxes carry the map's, the threshold below carries the robots'
    margin = slack(c, rings)
    grow = max(margin, m.cached("slack", lambda: slack(m.segments, m.circles)))
    ring_lo = rings[:, 0:2] - (rings[:, 2:3] + grow)
    ring_hi = rings[:, 0:2] + (rings[:, 2:3] + grow)
    ring_layer = grid.layer(ring_lo, ring_hi)
    rx, ry, rr = rings[:, 0].copy(), rings[:, 1].copy(), rings[:, 2].copy()
    # the far corners of everything: a reach beyond them covers every box
    lo_all = np.array(
        [
            min(seg_layer.lo_x.min(initial=np.inf), ring_lo[:, 0].min(initial=np.inf)),
            min(seg_layer.lo_y.min(initial=np.inf), ring_lo[:, 1].min(initial=np.inf)),
        ]
    )
    hi_all = np.array(
        [
            max(seg_layer.hi_x.max(initial=-np.inf), ring_hi[:, 0].max(initial=-np.inf)),
            max(seg_layer.hi_y.max(initial=-np.inf), ring_hi[:, 1].max(initial=-np.inf)),
        ]
    )
    gap = np.full(c.shape[0], np.inf)
    todo = np.arange(c.shape[0])
    reach = _CLEARANCE_REACH + (float(r.max()) if r.size else 0.0)
    n_shapes = m.segments.shape[0] + rings.shape[0]
    while todo.size:
        cq, rq = c[todo], r[todo]
        if todo.size * n_shapes <= _BRUTE_REST:  # the few left far from everything
            gap[todo] = _all_gaps(cq, rq, m, d, owner, todo)
            break
        cx, cy = cq[:, 0].copy(), cq[:, 1].copy()
        query = grid.query(cq - reach, cq + reach)
        near_seg = np.full(todo.size, np.inf)
        near = np.full(todo.size, np.inf)
        for qi_group, gi in seg_layer.pairs(query):
            qi, si = expand_groups(qi_group, gi, members)
            dist = _segment_distance(
                cx.take(qi),
                cy.take(qi),
                ax.take(si),
                ay.take(si),
                ex.take(si),
                ey.take(si),
                len2.take(si),
            )
            np.minimum.at(near_seg, qi, dist)
        for qi, si in ring_layer.pairs(query):
            g = np.hypot(cx.take(qi) - rx.take(si), cy.take(qi) - ry.take(si)) - rq.take(qi)
            g = g - rr.take(si)
            np.minimum.at(near, qi, np.where(ring_owner.take(si) == todo.take(qi), np.inf, g))
        found = np.minimum(near_seg - rq, near)
        covers = np.all((cq - reach <= lo_all) & (cq + reach >= hi_all), axis=1)
        done = (found < reach - rq - margin) | covers
        gap[todo[done]] = found[done]
        todo = todo[~done]
        reach *= 2.0
    return gap
