"""The static map as line segments, circles and convex quads, and disc clearance against it.

Over 400 lines, for a reason: the clearance's three paths (brute force, the widening grid
search, the per-tick block lookup) must give the same gaps bit for bit, and they share the
per-pair distance and inside tests between them; kept in one module, a change to one path
is read beside the others it must still equal (tests/test_scale.py).

Model: rectangles and thick polyline walls are convex quads; their edges are segments (what
sonar rays hit and what robot discs keep clear of) and their interiors are solid (a centre
inside one is a collision). Zero-thickness walls are bare segments. The bounds rectangle is
a wall: its four edges are segments, its inside is free and everything outside it is solid.
Robots and movers are discs supplied per call.

Broad phase (world/broadphase.py, world/blocks.py): a uniform grid of boxes so that the
clearance check here and the sonar cast (world/sonar.py) test each robot only against what
is near it (about linear in robots and obstacles). The world's per-tick path
(``_gaps_blocks``) finds each robot's candidates with one ``BlockGrid`` lookup, sharing the
tick's disc registration with the next scan; the widening ``BoxGrid`` search settles the few
robots it leaves open. The culled paths give bit-for-bit the results of the brute-force ones
(``culling=False``): the same per-pair arithmetic, and only pairs that cannot be the minimum
are skipped (tests/test_scale.py checks the equality on random maps).

Not modelled: joints of thick polylines are not mitred or rounded (each piece is its own
rectangle, so a small wedge is missing on the outside of a bend), and shapes do not move.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vtpc.protocol.types import FloatArray, IntArray
from vtpc.world.blocks import (
    DISC_PAD,
    BlockGrid,
    Blocks,
    box4,
    disc_blocks,
    disc_boxes,
    filled,
    nonzero,
    overlap,
    query4,
)
from vtpc.world.broadphase import (
    BoxGrid,
    BoxLayer,
    expand_groups,
    fold,
    group_boxes,
    moderate,
    radii_of,
    slack,
    use_culling,
)
from vtpc.world.scenario_types import Scenario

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

    @classmethod
    def from_scenario(cls, sc: Scenario) -> StaticMap:
        """The static map of a scenario: its bounds, rectangles, walls and circles (the
        one constructor from a scenario: the world, validation, figures and viewer agree)."""
        return build_static_map(
            sc.bounds,
            [(r.center, r.size, r.angle) for r in sc.rects],
            [(w.points, w.thickness) for w in sc.walls],
            [(c.center, c.radius) for c in sc.circles],
        )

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


def nearest_point(smap: StaticMap, x: float, y: float) -> FloatArray:
    """(2,) [m] the point of the static map (edges and circle rims) nearest to (x, y)."""
    best, point = np.inf, np.array([x, y], dtype=float)
    s = smap.segments
    if len(s):
        ex, ey = s[:, 2] - s[:, 0], s[:, 3] - s[:, 1]
        len2 = ex * ex + ey * ey
        long = len2 > 1e-24
        u = np.where(
            long,
            np.clip(
                ((x - s[:, 0]) * ex + (y - s[:, 1]) * ey) / np.where(long, len2, 1.0), 0.0, 1.0
            ),
            0.0,
        )
        px, py = s[:, 0] + u * ex, s[:, 1] + u * ey
        d = np.hypot(px - x, py - y)
        k = int(np.argmin(d))
        best, point = float(d[k]), np.array([px[k], py[k]])
    for cx, cy, r in smap.circles:
        dc = float(np.hypot(x - cx, y - cy))
        if abs(dc - r) < best:
            best = abs(dc - r)
            point = (
                np.array([cx, cy])
                if dc == 0
                else np.array([cx + (x - cx) * r / dc, cy + (y - cy) * r / dc])
            )
    return point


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
    smap = static_map
    pts = np.asarray(points, dtype=np.float64)
    groups = pts if pts.ndim == 3 else pts.reshape(-1, 1, 2)  # (N, G, 2)
    n, g = groups.shape[0], groups.shape[1]
    found = np.zeros((n, g), dtype=bool)
    if smap.polygons.shape[0] == 0 or found.size == 0:
        return found.reshape(pts.shape[:-1])
    edges = smap.polygons.shape[0] * smap.polygons.shape[1]  # the brute-force test's work per point
    if not (use_culling(culling, n * g, edges, groups) and moderate_map(smap)):
        return point_in_polygons(groups.reshape(-1, 2), smap.polygons, culling=False).reshape(
            pts.shape[:-1]
        )
    polys, grid, layer, edge = smap.cached("polygons", lambda: _polygon_index(smap.polygons))
    box_lo, box_hi = fold(groups, np.minimum), fold(groups, np.maximum)
    for qi, pi in layer.pairs(grid.query(box_lo, box_hi)):
        rel = groups[qi, :, None, :] - polys[pi, None]  # (K, G, V, 2)
        e = edge[pi, None]
        cross = e[..., 0] * rel[..., 1] - e[..., 1] * rel[..., 0]
        inside = np.all(cross > 0, axis=-1) | np.all(cross < 0, axis=-1)  # (K, G)
        k, j = np.nonzero(inside)
        found[qi.take(k), j] = True
    return found.reshape(pts.shape[:-1])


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
    r = radii_of(radii, c.shape[0])
    d = np.zeros((0, 3)) if discs is None else np.asarray(discs, dtype=np.float64).reshape(-1, 3)
    owner = (
        np.full(d.shape[0], -1)
        if disc_owner is None
        else np.asarray(disc_owner).reshape(d.shape[0])
    )
    smap = static_map
    polys = smap.polygons
    n_shapes = smap.segments.shape[0] + smap.circles.shape[0] + d.shape[0]
    inside: tuple[IntArray, IntArray] | None = None  # (robot, polygon) of centres inside
    if use_culling(culling, c.shape[0], n_shapes, c, r, d) and moderate_map(smap):
        gap, inside = _gaps_blocks(c, r, smap, d, owner)
    else:
        gap = _all_gaps(c, r, smap, d, owner, np.arange(c.shape[0]))
        if not polys.shape[0]:
            pass
        elif use_culling(culling, c.shape[0], polys.shape[0] * polys.shape[1], c) and moderate_map(
            smap
        ):
            inside = _inside_pairs(c, smap.cached("polygons", lambda: _polygon_index(polys)))
        else:
            buried = _inside_each(c, polys)  # (N, P)
            edges = np.concatenate([polys, np.roll(polys, -1, axis=1)], axis=2)  # (P, 4, 4)
            depth = point_segment_distance(c, edges.reshape(-1, 4)).reshape(c.shape[0], -1, 4)
            depth = np.where(buried, -(depth.min(axis=2) + r[:, None]), np.inf)
            gap = np.minimum(gap, depth.min(axis=1))
    if inside is not None and inside[0].size:
        qi, pi = inside
        nxt = np.roll(polys, -1, axis=1)
        ax, ay = polys[pi, :, 0], polys[pi, :, 1]  # (K, V) the inside pairs' edges
        ex, ey = nxt[pi, :, 0] - ax, nxt[pi, :, 1] - ay
        depth = _segment_distance(c[qi, 0:1], c[qi, 1:2], ax, ay, ex, ey, ex * ex + ey * ey)
        np.minimum.at(gap, qi, -(depth.min(axis=1) + r[qi]))
    outside = outside_bounds(c[:, 0], c[:, 1], smap.bounds)
    if np.any(outside):
        wall = np.min(point_segment_distance(c, smap.segments[:4]), axis=1)
        gap = np.where(outside, np.minimum(gap, -(wall + r)), gap)
    result: FloatArray = gap
    return result


def outside_bounds(x: FloatArray, y: FloatArray, bounds: FloatArray) -> NDArray[np.bool_]:
    """Whether each point x, y (any shape) [m] lies outside the bounds rectangle."""
    xmin, ymin, xmax, ymax = bounds
    outside: NDArray[np.bool_] = (x < xmin) | (x > xmax) | (y < ymin) | (y > ymax)
    return outside


def _all_gaps(
    c: FloatArray, r: FloatArray, smap: StaticMap, d: FloatArray, owner: ArrayLike, index: IntArray
) -> FloatArray:
    """Brute force: smallest gap (K,) [m] of discs c (K, 2), r (K,) (robot ``index`` (K,)) to
    every segment, static circle and disc d (D, 3) not owned by that robot."""
    gap = np.min(point_segment_distance(c, smap.segments), axis=1, initial=np.inf) - r
    if smap.circles.shape[0]:
        gap = np.minimum(gap, _disc_gaps(c, r, smap.circles).min(axis=1))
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

_CLEARANCE_CELL = 2.0  # [m] grid cell of the clearance search
_CLEARANCE_REACH = 1.5  # [m] first search reach beyond the largest robot radius
_BRUTE_REST = 1 << 15  # robots x shapes left unsettled by the search: brute force them
_POLYGON_CELL = 2.0  # [m] grid cell of the point-in-polygon broad phase


def moderate_map(smap: StaticMap) -> bool:
    """Every coordinate of the map finite and moderate (checked once per map)."""
    return smap.cached(
        "moderate", lambda: all(moderate(a) for a in (smap.segments, smap.circles, smap.polygons))
    )


def static_boxes(smap: StaticMap) -> tuple[FloatArray, FloatArray]:
    """Boxes lo, hi (M + C + P, 2) [m] of the map's segments, circles and polygons."""
    segs, circ, polys = smap.segments, smap.circles, smap.polygons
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


def group_segments(
    segs: FloatArray, grow: FloatArray | float
) -> tuple[IntArray, FloatArray, FloatArray]:
    """``group_boxes`` of the segments' (M, 4) boxes, each grown by ``grow`` [m] (a float
    or one per segment, (M,))."""
    g = grow[:, None] if isinstance(grow, np.ndarray) else grow
    lo = np.minimum(segs[:, 0:2], segs[:, 2:4]) - g
    return group_boxes(lo, np.maximum(segs[:, 0:2], segs[:, 2:4]) + g)


SegmentLayer = tuple[BoxGrid, "BoxLayer", IntArray, tuple[FloatArray, ...]]


def _segment_layer(smap: StaticMap) -> SegmentLayer:
    """Grid over the whole map and layer of its segments in groups (``group_boxes``, grown
    by the slack) for the clearance search, the groups' members, and the segments' a, e and
    |e|^2 arrays."""
    segs = smap.segments
    grid = BoxGrid(*static_boxes(smap), _CLEARANCE_CELL)
    members, lo, hi = group_segments(segs, slack(segs))
    ax, ay = segs[:, 0].copy(), segs[:, 1].copy()
    ex, ey = segs[:, 2] - ax, segs[:, 3] - ay
    return grid, grid.layer(lo, hi), members, (ax, ay, ex, ey, ex * ex + ey * ey)


def _near_gaps(
    c: FloatArray,
    r: FloatArray,
    smap: StaticMap,
    d: FloatArray,
    owner: IntArray,
    index: IntArray | None = None,
) -> FloatArray:
    """Smallest gap (N,) [m] of each disc to the segments, static circles and discs ``d``
    (not ``owner``'s own; the discs c, r are robots ``index`` (N,), default 0..N-1), by a
    widening search: robot i looks at the boxes within reach
    rho of its centre; anything outside is farther than rho, so a gap found below
    rho - r_i (less the rounding slack) is the minimum. Robots not settled look again at
    twice the reach, until the reach covers every box or so few are left that brute force
    is cheaper. Same arithmetic as the brute-force path, so the same numbers."""
    grid, seg_layer, members, (ax, ay, ex, ey, len2) = smap.cached(
        "clearance", lambda: _segment_layer(smap)
    )
    rings = np.concatenate([smap.circles, d], axis=0)  # (C + D, 3) static circles, then discs
    ring_owner = np.concatenate([np.full(smap.circles.shape[0], -1), owner]).astype(np.intp)
    # rounding in a pair's distance is bounded by the slack of both sides' coordinates: the
    # static boxes carry the map's, the threshold below carries the robots'
    margin = slack(c, rings)
    grow = max(margin, smap.cached("slack", lambda: slack(smap.segments, smap.circles)))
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
    ids = todo if index is None else index
    reach = _CLEARANCE_REACH + (float(r.max()) if r.size else 0.0)
    n_shapes = smap.segments.shape[0] + rings.shape[0]
    while todo.size:
        cq, rq = c[todo], r[todo]
        if todo.size * n_shapes <= _BRUTE_REST:  # the few left far from everything
            gap[todo] = _all_gaps(cq, rq, smap, d, owner, ids.take(todo))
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
            own = ring_owner.take(si) == ids.take(todo.take(qi))
            np.minimum.at(near, qi, np.where(own, np.inf, g))
        found = np.minimum(near_seg - rq, near)
        covers = np.all((cq - reach <= lo_all) & (cq + reach >= hi_all), axis=1)
        done = (found < reach - rq - margin) | covers
        gap[todo[done]] = found[done]
        todo = todo[~done]
        reach *= 2.0
    return gap


# --- the block path of ``clearance`` ---------------------------------------------------------

_BLOCK_CELL = 2.0 * (1.0 + 1e-6)  # [m] block grid of the clearance (sonar's too at 4 m range)
_BLOCK_SPAN = 3  # cells per block side
_BLOCK_REACH = 1.8  # [m] reach of the one lookup: 2 * 1.8 m < 2 cells, one block


@dataclass(frozen=True, eq=False)
class StaticBlocks:
    """The map's segment groups (``group_boxes``) and polygons (grown by their slack) on a
    ``BlockGrid``: blocks, ``box4`` boxes and the exact tests' arrays. A group's missing
    members point at a NaN segment (index M), which no exact test counts (fmin minima)."""

    grid: BlockGrid
    seg_blocks: Blocks
    seg_box: FloatArray  # (G, 4)
    members: IntArray  # (G, 4) segment indices, M = padding
    seg: tuple[FloatArray, ...]  # ax, ay, ex, ey, |e|, |e|^2 (M + 1,)
    poly_blocks: Blocks
    poly_box: FloatArray  # (P, 4)
    polys: FloatArray  # (P, V, 2)
    edge: FloatArray  # (P, V, 2) polygon edge vectors


def block_grid(smap: StaticMap, cell: float, span: int) -> BlockGrid:
    """One ``BlockGrid`` per map, cell and span (the sonar and the clearance share it, and
    with it the discs registered in a tick)."""
    return smap.cached(
        ("block grid", cell, span), lambda: BlockGrid(*static_boxes(smap), cell, span)
    )


def static_blocks(smap: StaticMap, grid: BlockGrid, seg_grow: FloatArray) -> StaticBlocks:
    """The map on ``grid``, each segment's box grown by seg_grow (M,) [m]."""
    segs = smap.segments
    members, lo, hi = group_segments(segs, seg_grow)
    ax, ay = segs[:, 0], segs[:, 1]
    ex, ey = segs[:, 2] - ax, segs[:, 3] - ay
    arrays = (ax, ay, ex, ey, np.hypot(ex, ey), ex * ex + ey * ey)
    pad = np.full(1, np.nan)
    polys = smap.polygons
    p_grow = slack(polys)
    p_lo = polys.min(axis=1, initial=np.inf) - p_grow
    p_hi = polys.max(axis=1, initial=-np.inf) + p_grow
    seg_box = np.concatenate([lo, hi], axis=1).T
    poly_box = np.concatenate([p_lo, p_hi], axis=1).T
    return StaticBlocks(
        grid,
        grid.register(seg_box),
        box4(seg_box),
        np.where(members >= 0, members, segs.shape[0]),
        tuple(np.concatenate([a, pad]) for a in arrays),
        grid.register(poly_box),
        box4(poly_box),
        polys,
        np.roll(polys, -1, axis=1) - polys,
    )


def _gap_index(smap: StaticMap) -> StaticBlocks:
    return static_blocks(
        smap,
        block_grid(smap, _BLOCK_CELL, _BLOCK_SPAN),
        np.full(smap.segments.shape[0], slack(smap.segments)),
    )


def _gaps_blocks(
    c: FloatArray, r: FloatArray, smap: StaticMap, d: FloatArray, owner: IntArray
) -> tuple[FloatArray, tuple[IntArray, IntArray]]:
    """``_near_gaps`` with its first round as one block lookup per robot (reach
    ``_BLOCK_REACH``: every box that round would see, and more, so the same minima and the
    same settling rule), the robots not settled by it searched as ``_near_gaps`` does; and
    the (robot, polygon) pairs (K,) of centres strictly inside a polygon, from the same
    blocks."""
    idx = smap.cached("gap blocks", lambda: _gap_index(smap))
    grid, n = idx.grid, c.shape[0]
    rings = np.concatenate([smap.circles, d], axis=0)  # (C + D, 3) static circles, then discs
    ring_owner = np.concatenate([np.full(smap.circles.shape[0], -1), owner]).astype(np.intp)
    margin = slack(c, rings)
    reach = _BLOCK_REACH
    ct = c.T
    q_box = np.empty((4, n))
    np.subtract(ct, reach, out=q_box[:2])
    np.add(ct, reach, out=q_box[2:])
    block, fits = grid.blocks(q_box)
    q4 = query4(q_box)
    # segments: (K, 4) pairs of a robot and a group's members
    qi, gi = idx.seg_blocks.gather(block)
    k = nonzero(overlap(idx.seg_box, q4, qi, gi))
    qi = qi.take(k)
    mem = idx.members.take(gi.take(k), axis=0)
    ax, ay, ex, ey, _, len2 = (a.take(mem) for a in idx.seg)
    p = c.take(qi, axis=0)
    dist = _segment_distance(p[:, 0:1], p[:, 1:2], ax, ay, ex, ey, len2)  # (K, 4)
    near_seg = filled(n, np.inf)
    np.fmin.at(
        near_seg, qi, np.fmin(np.fmin(dist[:, 0], dist[:, 1]), np.fmin(dist[:, 2], dist[:, 3]))
    )
    # rings: a robot's own skipped
    near = filled(n, np.inf)
    if rings.shape[0]:
        grow = max(margin, smap.cached("slack", lambda: slack(smap.segments, smap.circles)))
        if grow <= DISC_PAD:  # the tick's shared registration
            ring_blocks, ring_box = disc_blocks(grid, rings)
        else:
            box = disc_boxes(rings, grow)
            ring_blocks, ring_box = grid.register(box), box4(box)
        qi, si = ring_blocks.gather(block)
        keep = overlap(ring_box, q4, qi, si)
        keep &= ring_owner.take(si) != qi
        k = nonzero(keep)
        qi, si = qi.take(k), si.take(k)
        p, q = c.take(qi, axis=0), rings.take(si, axis=0)
        g = np.hypot(p[:, 0] - q[:, 0], p[:, 1] - q[:, 1]) - r.take(qi)
        np.minimum.at(near, qi, g - q[:, 2])
    gap = np.minimum(near_seg - r, near)
    late = gap >= reach - r - margin  # not settled: the widening search
    if fits is not None:
        late |= ~fits
    rest = nonzero(late)
    if rest.size and rest.size * (smap.segments.shape[0] + rings.shape[0]) <= _BRUTE_REST:
        gap[rest] = _all_gaps(c[rest], r[rest], smap, d, owner, rest)  # as _near_gaps would
    elif rest.size:
        gap[rest] = _near_gaps(c[rest], r[rest], smap, d, owner, rest)
    # polygons holding a centre: in the centre's query block (or, for a robot whose box does
    # not fit one, in the generic index)
    if idx.polys.shape[0] == 0:
        return gap, (rest[:0], rest[:0])
    qi, pi = idx.poly_blocks.gather(block)
    pt4 = np.empty((n, 4))
    pt4[:, :2] = c
    np.negative(c, out=pt4[:, 2:])
    k = nonzero(overlap(idx.poly_box, pt4, qi, pi))
    qi, pi = qi.take(k), pi.take(k)
    rel = c[qi, None, :] - idx.polys[pi]  # (K, V, 2)
    e = idx.edge[pi]
    cross = e[..., 0] * rel[..., 1] - e[..., 1] * rel[..., 0]
    k = nonzero(np.all(cross > 0, axis=-1) | np.all(cross < 0, axis=-1))
    qi, pi = qi.take(k), pi.take(k)
    if fits is not None:
        bad = nonzero(~fits)
        qi, pi = qi[fits[qi]], pi[fits[qi]]
        q2, p2 = _inside_pairs(
            c[bad], smap.cached("polygons", lambda: _polygon_index(smap.polygons))
        )
        qi, pi = np.concatenate([qi, bad[q2]]), np.concatenate([pi, p2])
    return gap, (qi, pi)
