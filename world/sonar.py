"""Sonar ring of the Pioneer 3-DX as ideal rays against segments and circles.

Model: each transducer returns the distance from its own position on the body along its
heading to the first segment or circle it meets, or `max_range` when there is none (DESIGN.md:
16 sonars at the ARIA poses, 4 m, echoes from walls, rectangles, circles, movers and other
robots). A robot's own disc is invisible to its own sonars; a transducer that is inside an
obstacle (robots in contact) reads 0.

Not modelled: the beam cone (about 15 degrees on the real ring), specular reflection and
missed echoes at grazing angles, cross-talk, the minimum range, firing order and timing, and
noise. Each reading is a single exact ray.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from world.shapes import StaticMap, point_in_polygons

FloatArray = NDArray[np.float64]

# ARIA p3dx.p: sonar x [mm], y [mm], heading [deg], front ring 0-7 then rear ring 8-15.
_P3DX_SONAR_MM_DEG = (
    (69, 136, 90), (114, 119, 50), (148, 78, 30), (166, 27, 10),
    (166, -27, -10), (148, -78, -30), (114, -119, -50), (69, -136, -90),
    (-157, -136, -90), (-203, -119, -130), (-237, -78, -150), (-255, -27, -170),
    (-255, 27, 170), (-237, 78, 150), (-203, 119, 130), (-157, 136, 90),
)  # fmt: skip


def _p3dx_sonar() -> FloatArray:
    raw = np.array(_P3DX_SONAR_MM_DEG, dtype=np.float64)
    poses = np.column_stack([raw[:, 0] / 1000.0, raw[:, 1] / 1000.0, np.deg2rad(raw[:, 2])])
    poses.setflags(write=False)
    return poses


P3DX_SONAR: FloatArray = _p3dx_sonar()  # (16, 3) x [m], y [m], heading [rad], body frame

# Tolerances: a ray through the exact corner of two edges must not slip between them.
_EDGE_EPS = 1e-9  # [segment fraction]
_PARALLEL_EPS = 1e-12  # |sin| between ray and segment below which they are parallel
_COLLINEAR_EPS = 1e-9  # [m] perpendicular offset below which a parallel segment is on the ray
_POINT_LEN = 1e-9  # [m] segments shorter than this are treated as points (no 1/length blow-up)
_CHUNK_ELEMENTS = 1 << 20  # rays x shapes per broadcast, bounds the temporary memory


def sensor_rays(poses: ArrayLike, sonar_poses: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """World-frame origins and unit directions of every robot's sonars.

    poses: (N, 3) [x m, y m, theta rad]; sonar_poses: (S, 3) [x m, y m, heading rad], body frame.
    Returns (origins (N, S, 2) [m], dirs (N, S, 2) unit).
    """
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    s = np.asarray(sonar_poses, dtype=np.float64).reshape(-1, 3)
    cos_t, sin_t = np.cos(p[:, 2])[:, None], np.sin(p[:, 2])[:, None]  # (N, 1)
    ox = p[:, 0:1] + cos_t * s[None, :, 0] - sin_t * s[None, :, 1]
    oy = p[:, 1:2] + sin_t * s[None, :, 0] + cos_t * s[None, :, 1]
    heading = p[:, 2:3] + s[None, :, 2]  # (N, S)
    return np.stack([ox, oy], axis=-1), np.stack([np.cos(heading), np.sin(heading)], axis=-1)


def cast(
    origins: ArrayLike,
    dirs: ArrayLike,
    segments: ArrayLike,
    circles: ArrayLike,
    max_range: float,
    ray_owner: ArrayLike | None = None,
    circle_owner: ArrayLike | None = None,
) -> FloatArray:
    """Distance (B,) [m] along each ray to its first segment or circle, `max_range` if none.

    origins: (B, 2) [m]; dirs: (B, 2) unit vectors; segments: (M, 4) x0 y0 x1 y1 [m];
    circles: (C, 3) cx cy r [m]; max_range: [m], >= 0; ray_owner: (B,) int and
    circle_owner: (C,) int: a circle is ignored by the rays of its owner (owners < 0 own
    nothing). A ray starting inside a circle it does not own reads 0. Results lie in
    [0, max_range] (a NaN candidate counts as no hit). Rays are broadcast against all
    segments and circles (B x M, B x C), in chunks of bounded size. It does not model a beam
    cone, specular reflection or noise: it is one exact ray per reading.
    """
    if not max_range >= 0:
        raise ValueError(f"max_range must be >= 0, got {max_range}")
    o = np.asarray(origins, dtype=np.float64).reshape(-1, 2)
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 2)
    segs = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    circ = np.asarray(circles, dtype=np.float64).reshape(-1, 3)
    n_rays = o.shape[0]
    r_own = None if ray_owner is None else np.asarray(ray_owner).reshape(n_rays)
    c_own = None if circle_owner is None else np.asarray(circle_owner).reshape(circ.shape[0])
    out = np.full(n_rays, float(max_range))
    chunk = max(1, _CHUNK_ELEMENTS // max(segs.shape[0] + circ.shape[0], 1))
    for lo in range(0, n_rays, chunk):
        sl = slice(lo, lo + chunk)
        best = out[sl]
        if segs.shape[0]:
            t_seg = _ray_segments(o[sl], d[sl], segs)
            best = np.fmin(best, np.fmin.reduce(t_seg, axis=1, initial=np.inf))
        if circ.shape[0]:
            t_circ = _ray_circles(o[sl], d[sl], circ)
            if r_own is not None and c_own is not None:
                own = (r_own[sl, None] == c_own[None, :]) & (r_own[sl, None] >= 0)
                t_circ = np.where(own, np.inf, t_circ)
            best = np.fmin(best, np.fmin.reduce(t_circ, axis=1, initial=np.inf))
        out[sl] = best
    ranges: FloatArray = np.clip(out, 0.0, max_range)
    return ranges


def _ray_segments(o: FloatArray, d: FloatArray, segs: FloatArray) -> FloatArray:
    """Hit distance (B, M) [m] of rays o (B, 2), d (B, 2) on segments (M, 4); inf = miss."""
    ox, oy, dx, dy = o[:, 0:1], o[:, 1:2], d[:, 0:1], d[:, 1:2]  # (B, 1) columns
    ex, ey = segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]  # (M,)
    aox, aoy = segs[:, 0] - ox, segs[:, 1] - oy  # (B, M): segment start seen from the origin
    # o + t d = a + s e  =>  t = (ao x e) / (d x e),  s = (ao x d) / (d x e)
    denom = dx * ey - dy * ex
    num_s = aox * dy - aoy * dx
    seg_len = np.hypot(ex, ey)
    parallel = (np.abs(denom) <= _PARALLEL_EPS * seg_len) | (seg_len < _POINT_LEN)
    safe = np.where(parallel, 1.0, denom)
    t = (aox * ey - aoy * ex) / safe
    s = num_s / safe
    hit = ~parallel & (t >= -_EDGE_EPS) & (s >= -_EDGE_EPS) & (s <= 1.0 + _EDGE_EPS)
    result: FloatArray = np.where(hit, np.maximum(t, 0.0), np.inf)
    # A segment lying on the ray's line is hit at its nearer end (0 if it covers the origin).
    on_line = parallel & (np.abs(num_s) <= _COLLINEAR_EPS)
    if np.any(on_line):
        t_a = aox * dx + aoy * dy
        t_b = t_a + (ex * dx + ey * dy)
        near, far = np.minimum(t_a, t_b), np.maximum(t_a, t_b)
        t_line = np.where(far < 0.0, np.inf, np.maximum(near, 0.0))
        result = np.where(on_line, t_line, result)
    return result


def _ray_circles(o: FloatArray, d: FloatArray, circ: FloatArray) -> FloatArray:
    """Hit distance (B, C) [m] of rays o (B, 2), d (B, 2) on circles (C, 3); inf = miss."""
    fx, fy = o[:, 0:1] - circ[:, 0], o[:, 1:2] - circ[:, 1]  # (B, C): centre to origin
    b = fx * d[:, 0:1] + fy * d[:, 1:2]
    c = fx * fx + fy * fy - circ[:, 2] * circ[:, 2]  # < 0: the origin is inside
    disc = b * b - c
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    hit = (disc >= 0.0) & (t >= 0.0)
    result: FloatArray = np.where(c < 0.0, 0.0, np.where(hit, t, np.inf))
    return result


def scan(
    poses: ArrayLike,
    radii: ArrayLike,
    sonar_poses: ArrayLike,
    static_map: StaticMap,
    movers: ArrayLike | None,
    max_range: float,
) -> FloatArray:
    """Every robot's sonar ranges (N, S) [m].

    poses: (N, 3) [x m, y m, theta rad]; radii: (N,) [m]; sonar_poses: (S, 3) body frame
    [m, m, rad]; movers: (K, 3) x y r [m] or None; max_range: [m]. Other robots are discs of
    their radius, a robot's own disc is excluded, movers and static circles are circles, and
    the map's segments are walls. A transducer inside a map polygon or outside the bounds
    reads 0.
    """
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    n = p.shape[0]
    r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (n,))
    mov = np.zeros((0, 3)) if movers is None else np.asarray(movers, dtype=np.float64)
    mov = mov.reshape(-1, 3)
    origins, dirs = sensor_rays(p, sonar_poses)
    n_sonars = origins.shape[1]
    robots = np.column_stack([p[:, 0], p[:, 1], r])
    circles = np.concatenate([static_map.circles, robots, mov], axis=0)
    circle_owner = np.concatenate(
        [np.full(static_map.circles.shape[0], -1), np.arange(n), np.full(mov.shape[0], -1)]
    )
    flat_o = origins.reshape(-1, 2)
    ranges = cast(
        flat_o,
        dirs.reshape(-1, 2),
        static_map.segments,
        circles,
        max_range,
        ray_owner=np.repeat(np.arange(n), n_sonars),
        circle_owner=circle_owner,
    )
    xmin, ymin, xmax, ymax = static_map.bounds
    outside = (
        (flat_o[:, 0] < xmin)
        | (flat_o[:, 0] > xmax)
        | (flat_o[:, 1] < ymin)
        | (flat_o[:, 1] > ymax)
    )
    buried = outside | point_in_polygons(flat_o, static_map.polygons)
    return np.where(buried, 0.0, ranges).reshape(n, n_sonars)
