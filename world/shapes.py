"""The static map as line segments, circles and convex quads, and disc clearance against it.

Model: rectangles and thick polyline walls are convex quads; their edges are segments (what
sonar rays hit and what robot discs keep clear of) and their interiors are solid (a centre
inside one is a collision). Zero-thickness walls are bare segments. The bounds rectangle is
a wall: its four edges are segments, its inside is free and everything outside it is solid.
Robots and movers are discs supplied per call.

Not modelled: joints of thick polylines are not mitred or rounded (each piece is its own
rectangle, so a small wedge is missing on the outside of a bend), and shapes do not move.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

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
    a = s[None, :, 0:2]
    e = s[None, :, 2:4] - a  # (1, M, 2)
    ap = p[:, None, :] - a  # (N, M, 2)
    len2 = np.sum(e * e, axis=-1)
    dot = np.sum(ap * e, axis=-1)
    # pieces shorter than 1e-12 m are points: u = 0 (no 1/length blow-up)
    u = np.where(len2 > 1e-24, np.clip(dot / np.where(len2 > 1e-24, len2, 1.0), 0.0, 1.0), 0.0)
    diff = ap - u[..., None] * e
    dist: FloatArray = np.hypot(diff[..., 0], diff[..., 1])
    return dist


def point_in_polygons(points: ArrayLike, polygons: ArrayLike) -> NDArray[np.bool_]:
    """True (N,) where a point (N, 2) [m] is strictly inside any convex polygon (P, V, 2) [m].

    Works for either winding; degenerate (zero-area) polygons contain nothing.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    poly = np.asarray(polygons, dtype=np.float64)
    if poly.size == 0:
        return np.zeros(p.shape[0], dtype=bool)
    result: NDArray[np.bool_] = np.any(_inside_each(p, poly), axis=1)
    return result


def clearance(
    centers: ArrayLike,
    radii: ArrayLike,
    static_map: StaticMap,
    discs: ArrayLike | None = None,
    disc_owner: ArrayLike | None = None,
) -> FloatArray:
    """Smallest gap (N,) [m] between each robot disc and anything else; negative = overlap.

    centers: (N, 2) [m]; radii: (N,) [m]; discs: (D, 3) cx cy r [m] (other robots, movers);
    disc_owner: (D,) int, the robot index a disc belongs to (ignored for that robot), -1 for
    movers. A centre inside a polygon or outside the bounds scores minus (its depth + radius).
    """
    c = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
    r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (c.shape[0],))
    gap = np.min(point_segment_distance(c, static_map.segments), axis=1, initial=np.inf) - r
    if static_map.circles.shape[0]:
        gap = np.minimum(gap, _disc_gaps(c, r, static_map.circles).min(axis=1))
    if discs is not None:
        d = np.asarray(discs, dtype=np.float64).reshape(-1, 3)
        owner = (
            np.full(d.shape[0], -1)
            if disc_owner is None
            else np.asarray(disc_owner).reshape(d.shape[0])
        )
        own = owner[None, :] == np.arange(c.shape[0])[:, None]  # (N, D)
        gaps = np.where(own, np.inf, _disc_gaps(c, r, d))
        gap = np.minimum(gap, np.min(gaps, axis=1, initial=np.inf))
    polys = static_map.polygons
    if polys.shape[0]:
        inside = _inside_each(c, polys)  # (N, P)
        edges = np.concatenate([polys, np.roll(polys, -1, axis=1)], axis=2)  # (P, 4, 4)
        depth = point_segment_distance(c, edges.reshape(-1, 4)).reshape(c.shape[0], -1, 4)
        buried = np.where(inside, -(depth.min(axis=2) + r[:, None]), np.inf)
        gap = np.minimum(gap, buried.min(axis=1))
    xmin, ymin, xmax, ymax = static_map.bounds
    outside = (c[:, 0] < xmin) | (c[:, 0] > xmax) | (c[:, 1] < ymin) | (c[:, 1] > ymax)
    if np.any(outside):
        wall = np.min(point_segment_distance(c, static_map.segments[:4]), axis=1)
        gap = np.where(outside, np.minimum(gap, -(wall + r)), gap)
    result: FloatArray = gap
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
