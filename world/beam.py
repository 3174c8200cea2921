"""The sonar beam as a cone: the exact nearest point of a segment or a disc inside a sector.

A transducer at o with unit axis d and full beam width w (0 < w < pi) sees the sector of
points p with the angle between p - o and d at most w / 2. Its reading is the distance from
o to the nearest point of any shape inside that sector (the caller clips it to the range):
the echo of whatever the cone meets first, which is what a Pioneer's Polaroid transducer
reports (MobileSim's P3-DX sonar, ``sview [0.1 5.0 30]``: a 30 degree field of view; its
``projection_type "closest"`` approximates the same with sub-rays 6 degrees apart, which
leave gaps; this is exact).

The sector is the intersection of two half-planes through o: left of the right edge e1 (the
axis turned by -w/2) and right of the left edge e2 (turned by +w/2), convex because w < pi.

- Segment a + s e, s in [0, 1]: each half-plane keeps an interval of s (cross(e1, p - o)
  is linear in s), so the segment inside the sector is one sub-segment [lo, hi]; the
  distance to o is convex along it, so its minimum is at the foot of the perpendicular from
  o clamped to [lo, hi]. This covers the cases one would list (an edge ray's hit, an end
  point inside the sector, the foot inside the sector) in one formula.
- Disc (c, r): 0 if o is inside it; else, if the direction to c lies inside the sector,
  |c - o| - r (the nearest point of the whole disc is on that line); else the nearest point
  lies on the sector's boundary, on the edge angularly nearer to c (the hit distance along a
  ray grows with its angle to c - o, and a ray more than 90 degrees off c - o misses), so it
  is that edge ray's hit.

Not modelled: side lobes, the response falling off across the beam (every point of the
sector echoes equally), specular reflection (see ``noisy``'s miss probability) and the
minimum range (MobileSim's 0.1 m; we read distances down to 0).

Every function is elementwise on arrays that broadcast, so the brute-force (B, 1) x (M,)
cast and the culled per-pair (K,) cast run the same arithmetic and agree bit for bit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vtpc.protocol.types import FloatArray

_PARALLEL_EPS = 1e-12  # |cross| / |e| below which a segment runs parallel to an edge
_ON_EDGE_EPS = 1e-9  # [m] a segment parallel to an edge and this close to it is on it
_POINT_LEN = 1e-9  # [m] segments shorter than this are points (as in sonar.py)
_SONAR_STREAM = 1 << 32  # spawn key of the sonar's noise stream (movers use 0..K-1)


def edges(
    dx: FloatArray, dy: FloatArray, cos_h: FloatArray, sin_h: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The right edge e1 (the axis d turned by -h) and left edge e2 (turned by +h) of beams
    with unit axes dx, dy and half widths h given as cos h, sin h: (e1x, e1y, e2x, e2y)."""
    return (
        dx * cos_h + dy * sin_h,
        dy * cos_h - dx * sin_h,
        dx * cos_h - dy * sin_h,
        dy * cos_h + dx * sin_h,
    )


def sector_box(
    ox: FloatArray,
    oy: FloatArray,
    e1x: FloatArray,
    e1y: FloatArray,
    e2x: FloatArray,
    e2y: FloatArray,
    r: float,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Bounding box (lo_x, lo_y, hi_x, hi_y) [m] of the sectors of radius ``r`` [m] from o
    between the edges e1 (right) and e2 (left): the apex, the edges' ends, and the arc's
    extreme points toward +-x and +-y where those directions lie inside the sector."""
    x1, y1 = ox + r * e1x, oy + r * e1y
    x2, y2 = ox + r * e2x, oy + r * e2y
    lo_x = np.minimum(ox, np.minimum(x1, x2))
    lo_y = np.minimum(oy, np.minimum(y1, y2))
    hi_x = np.maximum(ox, np.maximum(x1, x2))
    hi_y = np.maximum(oy, np.maximum(y1, y2))
    # direction u inside the sector: cross(e1, u) >= 0 and cross(u, e2) >= 0; the box
    # holds the apex, so o -+ 0 changes nothing where u is outside
    hi_x = np.maximum(hi_x, ox + r * ((e1y <= 0.0) & (e2y >= 0.0)))  # u = +x
    lo_x = np.minimum(lo_x, ox - r * ((e1y >= 0.0) & (e2y <= 0.0)))  # u = -x
    hi_y = np.maximum(hi_y, oy + r * ((e1x >= 0.0) & (e2x <= 0.0)))  # u = +y
    lo_y = np.minimum(lo_y, oy - r * ((e1x <= 0.0) & (e2x >= 0.0)))  # u = -y
    return lo_x, lo_y, hi_x, hi_y


def segment_hits(
    ox: FloatArray,
    oy: FloatArray,
    e1x: FloatArray,
    e1y: FloatArray,
    e2x: FloatArray,
    e2y: FloatArray,
    ax: FloatArray,
    ay: FloatArray,
    ex: FloatArray,
    ey: FloatArray,
    seg_len: FloatArray,
    seg_len2: FloatArray,
) -> FloatArray:
    """Distance [m] from o to the nearest point of segment a + s e (s in [0, 1]; seg_len
    = |e|, seg_len2 = e.e) inside the sector between edges e1 and e2; inf if none."""
    wx, wy = ax - ox, ay - oy  # the segment's start seen from the apex
    point = seg_len < _POINT_LEN
    # half-plane k keeps s with c_k + s g_k >= 0: s >= -c_k / g_k if g_k > 0, else s <= it;
    # a segment parallel to an edge (g_k ~ 0) is wholly on one side (on the edge: inside)
    c1 = e1x * wy - e1y * wx  # cross(e1, w)
    c2 = wx * e2y - wy * e2x  # cross(w, e2)
    tiny = _PARALLEL_EPS * seg_len
    g1 = e1x * ey - e1y * ex  # cross(e1, e)
    g2 = ex * e2y - ey * e2x  # cross(e, e2)
    flat1 = (np.abs(g1) <= tiny) | point
    flat2 = (np.abs(g2) <= tiny) | point
    lo1, hi1 = _bounds(c1, np.where(flat1, 1.0, g1))  # sparse masks: np.where is fast
    lo2, hi2 = _bounds(c2, np.where(flat2, 1.0, g2))
    lo = np.maximum(np.maximum(lo1, lo2), 0.0)
    hi = np.minimum(np.minimum(hi1, hi2), 1.0)
    outside = (flat1 & (c1 < -_ON_EDGE_EPS)) | (flat2 & (c2 < -_ON_EDGE_EPS)) | (lo > hi)
    foot = -(wx * ex + wy * ey) / np.where(point, 1.0, seg_len2)  # nearest s on the line
    s = np.minimum(np.maximum(foot, lo), hi)
    px, py = wx + s * ex, wy + s * ey
    return np.sqrt(px * px + py * py) + inf_where(outside)


def _bounds(c: FloatArray, g: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The interval of s that c + s g >= 0 keeps, as (lower, upper) bounds that are only
    exact inside [0, 1] (the caller clips): s >= -c / g if g > 0, else s <= -c / g. Chosen
    by arithmetic, not ``np.where``, which is several times slower on unpredictable masks."""
    r = -c / g
    up = (g > 0.0) * 2.0  # 2 where g > 0, else 0
    return np.minimum(r, up), np.maximum(r, up - 1.0)


_INF_IF = np.array([0.0, np.inf])


def inf_where(mask: NDArray[np.bool_]) -> FloatArray:
    """inf where ``mask``, 0 elsewhere: added to distances it marks the misses, as
    ``np.where(mask, inf, d)`` does, several times faster on unpredictable masks."""
    pad: FloatArray = _INF_IF.take(mask.view(np.uint8))
    return pad


def circle_hits(
    ox: FloatArray,
    oy: FloatArray,
    e1x: FloatArray,
    e1y: FloatArray,
    e2x: FloatArray,
    e2y: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
    cr: FloatArray,
) -> FloatArray:
    """Distance [m] from o to the nearest point of the disc (c, cr) inside the sector
    between edges e1 and e2; 0 if o is inside the disc, inf if the sector misses it."""
    fx, fy = cx - ox, cy - oy  # the centre seen from the apex
    f2 = fx * fx + fy * fy
    c = f2 - cr * cr  # < 0: the apex is inside
    k1 = e1x * fy - e1y * fx  # cross(e1, f) >= 0: left of the right edge
    k2 = fx * e2y - fy * e2x  # cross(f, e2) >= 0: right of the left edge
    # otherwise the edge angularly nearer the centre (the larger projection of f on it)
    b = np.maximum(fx * e1x + fy * e1y, fx * e2x + fy * e2y)
    disc = b * b - c
    t = b - np.sqrt(np.maximum(disc, 0.0))
    edge = t + inf_where((disc < 0.0) | (t < 0.0))
    # centred, |f| - cr is the disc's nearest point overall, so no edge hit is nearer
    centred = np.sqrt(f2) - cr + inf_where((k1 < 0.0) | (k2 < 0.0))
    result: FloatArray = np.where(c < 0.0, 0.0, np.minimum(centred, edge))
    return result


def noisy(
    ranges: FloatArray,
    max_range: FloatArray,
    std: FloatArray,
    miss_prob: FloatArray,
    rng: np.random.Generator,
) -> FloatArray:
    """Readings (N, S) [m] with seeded errors: each echo (a reading below its robot's
    max_range (N,) [m]) plus Gaussian noise of std (N,) [m], clipped to [0, max_range], and
    then each reading, with probability miss_prob (N,), max_range: a missed echo (a
    transducer facing a smooth wall obliquely hears nothing back). Draws one normal and one
    uniform number per reading whatever the values, so the stream depends only on the shape.
    """
    z = rng.standard_normal(ranges.shape)
    u = rng.random(ranges.shape)
    top = max_range[:, None]
    echo = ranges < top
    out = np.where(echo, np.clip(ranges + std[:, None] * z, 0.0, top), ranges)
    result: FloatArray = np.where(u < miss_prob[:, None], top, out)
    return result


def noise_rng(seed: int, tick: int) -> np.random.Generator:
    """The sonar's random stream at ``tick`` in a scenario with ``seed`` (any int): a pure
    function of both, so lockstep runs, resumed runs and repeated scans of a tick agree."""
    entropy = seed & 0xFFFF_FFFF_FFFF_FFFF
    return np.random.default_rng(
        np.random.SeedSequence(entropy, spawn_key=(_SONAR_STREAM, int(tick)))
    )
