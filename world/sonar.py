"""Sonar ring of the Pioneer 3-DX: 16 beams, each the nearest echo inside its cone or along
its ray, against segments and circles.

Over 400 lines, for a reason: its three casts (brute force, ``cast``'s culled pairs, the
per-tick block path of ``scan``) must give the same ranges bit for bit, and they share the
per-pair hit arithmetic between them; kept in one module, a change to one path is read
beside the others it must still equal (tests/test_scale.py, tests/test_sonar.py).

Model (DESIGN.md, "Robot, sonar, world"): each transducer sits at its own position on the
body and returns the distance to the nearest point of any segment or circle inside its beam,
or ``max_range`` when there is none: 16 sonars at the ARIA poses, 4 m, echoes from walls,
rectangles, circles, movers and other robots. Two beam models, per reading:

- ``beam_width`` w > 0, a cone: the nearest point inside the sector of full width w, exact
  (world/beam.py). The real P3-DX transducer's field of view is about 30 degrees (MobileSim's
  P3-DX sonar, ``sview [0.1 5.0 30]``); the world's default (``sonar_model = "cone"``,
  ``beam_width = 0.5236``) is that.
- w = 0, one exact ray along the transducer's heading (``sonar_model = "ray"``, MobileSim's
  default ``projection_type "single"``): between neighbouring beams, 20-40 degrees apart,
  the ray model is blind.

Positions: the paper places every sonar at the robot's centre (§V: "all sensors are located
in this point with different orientations"); the ARIA positions on the body are our choice,
so that a transducer sees what the real ring would (a beam starts 0.07-0.26 m out from the
centre). A robot's own disc is invisible to its own sonars; a transducer that is inside an
obstacle (robots in contact) reads 0.

Not modelled here: side lobes, cross-talk, the minimum range (MobileSim's 0.1 m), firing order
and timing. Range noise and missed echoes (specular reflection) are options applied after
the cast (``beam.noisy``, seeded by the world).

At scale (``culling``): each beam is tested only against the shapes whose box overlaps the
beam's own box (the ray's, or the sector's) (grid broad phases, world/broadphase.py and
world/blocks.py:
``scan`` takes each beam's candidates from one ``BlockGrid`` block, ``cast`` pairs boxes on a
``BoxGrid``), which gives bit-for-bit the ranges of the brute-force cast: the same per-pair
arithmetic, minus pairs that cannot be hit in range.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vtpc.protocol.types import BoolArray, FloatArray, IntArray
from vtpc.world import beam
from vtpc.world.blocks import (
    DISC_PAD,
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
    radii_of,
    slack,
    use_culling,
)
from vtpc.world.shapes import (
    StaticBlocks,
    StaticMap,
    block_grid,
    group_segments,
    inside_polygons,
    moderate_map,
    outside_bounds,
    point_in_polygons,
    static_blocks,
)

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
_RAY_CELL = 1.0  # [max_range] grid cell of the culled cast: a ray's box spans <= 2 x 2 cells
# Box growth for segments, as a fraction of (segment length + max_range): bounds how far the
# computed hit of a nearly parallel ray (|sin| down to _PARALLEL_EPS) can stray from the true
# one (relative error about 2.2e-16 / 1e-12 ~ 2e-4 of the distances involved, twice over).
_SEGMENT_GROW = 4e-3
_CIRCLE_GROW = 1e-6  # the same for circles, whose hit is well conditioned (sqrt(eps) ~ 1.5e-8)


def sensor_rays(poses: ArrayLike, sonar_poses: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """World-frame origins and unit directions of every robot's sonars.

    poses: (N, 3) [x m, y m, theta rad]; sonar_poses: (S, 3) [x m, y m, heading rad], body frame.
    Returns (origins (N, S, 2) [m], dirs (N, S, 2) unit).
    """
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    s = np.asarray(sonar_poses, dtype=np.float64).reshape(-1, 3)
    ox, oy, dx, dy = _ray_coords(
        p[:, 0:1], p[:, 1:2], p[:, 2:3], s[None, :, 0], s[None, :, 1], s[None, :, 2]
    )
    return np.stack([ox, oy], axis=-1), np.stack([dx, dy], axis=-1)


def _ray_coords(
    x: FloatArray, y: FloatArray, theta: FloatArray, sx: FloatArray, sy: FloatArray, sh: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Sonar origins ox, oy [m] and unit directions dx, dy of robots x, y, theta at body
    poses sx, sy, sh, elementwise on arrays that broadcast (robots x sonars either way round:
    the same arithmetic, so the same bits)."""
    cos_t, sin_t = np.cos(theta), np.sin(theta)
    ox = x + cos_t * sx - sin_t * sy
    oy = y + sin_t * sx + cos_t * sy
    heading = theta + sh
    return ox, oy, np.cos(heading), np.sin(heading)


def cast(
    origins: ArrayLike,
    dirs: ArrayLike,
    segments: ArrayLike,
    circles: ArrayLike,
    max_range: float,
    ray_owner: ArrayLike | None = None,
    circle_owner: ArrayLike | None = None,
    *,
    beam_width: ArrayLike = 0.0,
    culling: bool | None = None,
) -> FloatArray:
    """Distance (B,) [m] from each beam's origin to the nearest segment or circle in its
    beam, `max_range` if none.

    origins: (B, 2) [m]; dirs: (B, 2) unit beam axes; segments: (M, 4) x0 y0 x1 y1 [m];
    circles: (C, 3) cx cy r [m]; max_range: [m], >= 0; ray_owner: (B,) int and
    circle_owner: (C,) int: a circle is ignored by the beams of its owner (owners < 0 own
    nothing); beam_width: (B,) or float [rad], each beam's full width, 0 <= w < pi: 0 is one
    exact ray (the first hit along it), w > 0 the cone of the nearest point inside the
    sector (world/beam.py). A beam starting inside a circle it does not own reads 0. Results
    lie in [0, max_range] (a NaN candidate counts as no hit). ``culling``: False tests every
    beam against every shape (B x M, B x C, in chunks of bounded size), True only against
    the shapes near it (a grid broad phase), None picks by problem size; the ranges are
    identical (non-finite inputs always take the brute-force path). It does not model
    specular reflection or noise (``beam.noisy`` does, after the cast).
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
    if r_own is None or c_own is None:
        r_own = c_own = None
    cone, edge = _beams(d[:, 0], d[:, 1], _widths(beam_width, n_rays))
    n_shapes = segs.shape[0] + circ.shape[0]
    if use_culling(culling, n_rays, n_shapes, o, d, segs, circ, max_range, cached=False):
        lo = np.concatenate([np.minimum(segs[:, 0:2], segs[:, 2:4]), circ[:, 0:2] - circ[:, 2:3]])
        hi = np.concatenate([np.maximum(segs[:, 0:2], segs[:, 2:4]), circ[:, 0:2] + circ[:, 2:3]])
        index = _segment_index(segs, float(max_range), BoxGrid(lo, hi, _RAY_CELL * max_range))
        out = _cast_culled(o, d, index, circ, float(max_range), r_own, c_own, cone, edge)
    else:
        out = _cast_brute(o, d, segs, circ, float(max_range), r_own, c_own, cone, edge)
    ranges: FloatArray = np.clip(out, 0.0, max_range)
    return ranges


def _widths(beam_width: ArrayLike, n: int) -> FloatArray:
    """Beam widths (n,) [rad], checked: a cone must be convex (0 <= w < pi; 0 is a ray)."""
    w = radii_of(beam_width, n)
    if w.size and not (float(np.minimum.reduce(w)) >= 0.0 and float(np.maximum.reduce(w)) < np.pi):
        raise ValueError(f"beam widths must lie in [0, pi) rad, got {w.min()} .. {w.max()}")
    return w


def _beams(
    dx: FloatArray, dy: FloatArray, width: FloatArray
) -> tuple[BoolArray | None, FloatArray]:
    """Which beams (B,) with axes dx, dy (B,) and widths (B,) [rad] are cones (None: none
    is), and their edges (B, 4) e1x e1y e2x e2y (world/beam.py; empty if none is)."""
    cone = width > 0.0
    if not cone.any():
        return None, np.zeros((dx.shape[0], 0))
    half = 0.5 * width
    return cone, np.column_stack(beam.edges(dx, dy, np.cos(half), np.sin(half)))


def _split(cone: BoolArray | None) -> list[tuple[IntArray | None, bool]]:
    """The beams of each model: [(indices or None for all, is a cone)]."""
    if cone is None:
        return [(None, False)]
    if cone.all():
        return [(None, True)]
    return [(nonzero(~cone), False), (nonzero(cone), True)]


def _cast_brute(
    o: FloatArray,
    d: FloatArray,
    segs: FloatArray,
    circ: FloatArray,
    max_range: float,
    r_own: NDArray[np.int_] | None,
    c_own: NDArray[np.int_] | None,
    cone: BoolArray | None = None,
    edge: FloatArray | None = None,
) -> FloatArray:
    """Unclipped ``cast``: every beam against every shape (cone (B,) and edge (B, 4) as
    from ``_beams``)."""
    out = np.full(o.shape[0], max_range)
    for idx, is_cone in _split(cone):
        sel = slice(None) if idx is None else idx
        axis = edge[sel] if is_cone and edge is not None else d[sel]
        own = None if r_own is None else r_own[sel]
        part = _brute_rows(
            np.column_stack([o[sel], axis]), is_cone, segs, circ, max_range, own, c_own
        )
        if idx is None:
            out = part
        else:
            out[idx] = part
    return out


def _brute_rows(
    rows: FloatArray,
    is_cone: bool,
    segs: FloatArray,
    circ: FloatArray,
    max_range: float,
    r_own: NDArray[np.int_] | None,
    c_own: NDArray[np.int_] | None,
) -> FloatArray:
    """Unclipped ranges (B,) of beams of one model against every shape: rows (B, 4) ox oy
    dx dy of rays, or (B, 6) ox oy e1x e1y e2x e2y of cones."""
    n_rays = rows.shape[0]
    out = np.full(n_rays, max_range)
    chunk = max(1, _CHUNK_ELEMENTS // max(segs.shape[0] + circ.shape[0], 1))
    ax, ay = segs[:, 0], segs[:, 1]
    ex, ey = segs[:, 2] - ax, segs[:, 3] - ay
    seg_len = np.hypot(ex, ey)
    for lo in range(0, n_rays, chunk):
        sl = slice(lo, lo + chunk)
        best = out[sl]
        # (b, 1) columns: ox oy dx dy of rays, ox oy e1x e1y e2x e2y of cones
        b0, b1, b2, b3 = (rows[sl, k : k + 1] for k in range(4))
        if is_cone:
            b4, b5 = rows[sl, 4:5], rows[sl, 5:6]
        if segs.shape[0]:
            if is_cone:
                t_seg = beam.segment_hits(
                    b0, b1, b2, b3, b4, b5, ax, ay, ex, ey, seg_len, ex * ex + ey * ey
                )
            else:
                t_seg = _ray_segment_hits(b0, b1, b2, b3, ax, ay, ex, ey, seg_len)
            best = np.fmin(best, np.fmin.reduce(t_seg, axis=1, initial=np.inf))
        if circ.shape[0]:
            cx, cy, cr = circ[:, 0], circ[:, 1], circ[:, 2]
            if is_cone:
                t_circ = beam.circle_hits(b0, b1, b2, b3, b4, b5, cx, cy, cr)
            else:
                t_circ = _ray_circle_hits(b0, b1, b2, b3, cx, cy, cr)
            if r_own is not None and c_own is not None:
                own = (r_own[sl, None] == c_own[None, :]) & (r_own[sl, None] >= 0)
                t_circ = np.where(own, np.inf, t_circ)
            best = np.fmin(best, np.fmin.reduce(t_circ, axis=1, initial=np.inf))
        out[sl] = best
    return out


SegmentIndex = tuple[BoxGrid, BoxLayer, IntArray, tuple[FloatArray, ...]]


def _segment_grow(segs: FloatArray, max_range: float) -> tuple[FloatArray, FloatArray]:
    """The segments' (M, 4) lengths (M,) [m] and box growth (M,) [m] for beams of
    ``max_range``: the rounding bound of ``_SEGMENT_GROW``, plus the slack. One formula for
    ``_segment_index`` and ``_scan_index``, whose pairs must cover the former's."""
    seg_len = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    return seg_len, slack(segs) + _SEGMENT_GROW * (seg_len + max_range)


def _segment_index(segs: FloatArray, max_range: float, grid: BoxGrid) -> SegmentIndex:
    """The segments (M, 4) in groups (``broadphase.group_boxes``: a rectangle's edges share one
    box) registered on ``grid`` with boxes grown for beams of ``max_range`` [m], the groups'
    members (G, 4) and the segments' start, direction, length and squared length (M,)."""
    seg_len, grow = _segment_grow(segs, max_range)
    members, lo, hi = group_segments(segs, grow)
    ax, ay = segs[:, 0].copy(), segs[:, 1].copy()
    ex, ey = segs[:, 2] - ax, segs[:, 3] - ay
    return grid, grid.layer(lo, hi), members, (ax, ay, ex, ey, seg_len, ex * ex + ey * ey)


def _beam_boxes(
    o: FloatArray, d: FloatArray, cone: BoolArray | None, edge: FloatArray, max_range: float
) -> tuple[FloatArray, FloatArray]:
    """Boxes lo, hi (B, 2) [m] of beams: a ray's from its origin to its end, a cone's around
    its sector (``beam.sector_box``)."""
    end = o + max_range * d
    lo, hi = np.minimum(o, end), np.maximum(o, end)
    if cone is not None:
        x0, y0, x1, y1 = beam.sector_box(
            o[:, 0], o[:, 1], edge[:, 0], edge[:, 1], edge[:, 2], edge[:, 3], max_range
        )
        lo = np.where(cone[:, None], np.column_stack([x0, y0]), lo)
        hi = np.where(cone[:, None], np.column_stack([x1, y1]), hi)
    return lo, hi


def _cast_culled(
    o: FloatArray,
    d: FloatArray,
    index: SegmentIndex,
    circ: FloatArray,
    max_range: float,
    r_own: NDArray[np.int_] | None,
    c_own: NDArray[np.int_] | None,
    cone: BoolArray | None = None,
    edge: FloatArray | None = None,
) -> FloatArray:
    """Unclipped ``cast``: each beam against the shapes whose grown box overlaps its box.

    A hit at t <= max_range lies in the beam's box and (within the growth, which bounds the
    rounding) in the shape's box, so a skipped pair can only have missed or hit beyond
    max_range: both leave the clipped minimum unchanged. A beam's own circles are skipped
    (the brute-force path masks them to no-hit)."""
    grid, seg_layer, members, seg = index
    edge = np.zeros((o.shape[0], 4)) if edge is None or edge.shape[1] == 0 else edge
    lo, hi = _beam_boxes(o, d, cone, edge, max_range)
    query = grid.query(lo, hi)
    table = np.column_stack([o, d, edge])  # (B, 8) ox oy dx dy e1x e1y e2x e2y
    out = np.full(o.shape[0], max_range)
    for qi_group, gi in seg_layer.pairs(query):
        qi, si = expand_groups(qi_group, gi, members)
        t = _pair_segment_hits(table, qi, tuple(a.take(si) for a in seg), cone)
        np.fmin.at(out, qi, t)
    if circ.shape[0] == 0:
        return out
    grow = (slack(o, circ) + _CIRCLE_GROW * (circ[:, 2] + max_range) + circ[:, 2])[:, None]
    circ_layer = grid.layer(circ[:, 0:2] - grow, circ[:, 0:2] + grow)
    for qi, si in circ_layer.pairs(query):
        if r_own is not None and c_own is not None:
            ro = r_own.take(qi)
            other = np.flatnonzero((ro != c_own.take(si)) | (ro < 0))
            qi, si = qi.take(other), si.take(other)
        np.fmin.at(out, qi, _pair_circle_hits(table, qi, circ.take(si, axis=0), cone))
    return out


_RAY_COLS = (0, 1, 2, 3)  # beam table columns of a ray: ox oy dx dy
_CONE_COLS = (0, 1, 4, 5, 6, 7)  # of a cone: ox oy e1x e1y e2x e2y


def _pair_segment_hits(
    table: FloatArray,
    qi: IntArray,
    seg: tuple[FloatArray, ...],
    cone: BoolArray | None,
) -> FloatArray:
    """Hit distances [m] of pairs (beam qi (K,), segment): table (B, 4 or 8) ox oy dx dy
    [e1x e1y e2x e2y]; seg: ax, ay, ex, ey, |e|, |e|^2 of each pair's segment, (K,) or
    (G, K) for groups of G (the beam columns then broadcast along the long axis, which
    numpy loops over fastest). The kernels of ``_brute_rows``."""
    t = np.empty(seg[0].shape)
    for idx, is_cone in _split(None if cone is None else cone.take(qi)):
        q = qi if idx is None else qi.take(idx)
        s = seg if idx is None else tuple(a.take(idx, axis=-1) for a in seg)
        b = [table[:, k].take(q) for k in (_CONE_COLS if is_cone else _RAY_COLS)]
        if is_cone:
            tt = beam.segment_hits(b[0], b[1], b[2], b[3], b[4], b[5], *s[:6])
        else:
            tt = _ray_segment_hits(b[0], b[1], b[2], b[3], *s[:5])
        if idx is None:
            t = tt
        else:
            t[..., idx] = tt
    return t


def _pair_circle_hits(
    table: FloatArray, qi: IntArray, c: FloatArray, cone: BoolArray | None
) -> FloatArray:
    """Hit distances (K,) [m] of pairs (beam qi (K,), circle c (K, 3)); table as in
    ``_pair_segment_hits``."""
    t = np.empty(qi.shape[0])
    for idx, is_cone in _split(None if cone is None else cone.take(qi)):
        q = qi if idx is None else qi.take(idx)
        cc = c if idx is None else c.take(idx, axis=0)
        b = [table[:, k].take(q) for k in (_CONE_COLS if is_cone else _RAY_COLS)]
        cx, cy, cr = cc[:, 0], cc[:, 1], cc[:, 2]
        if is_cone:
            tt = beam.circle_hits(b[0], b[1], b[2], b[3], b[4], b[5], cx, cy, cr)
        else:
            tt = _ray_circle_hits(b[0], b[1], b[2], b[3], cx, cy, cr)
        if idx is None:
            t = tt
        else:
            t[idx] = tt
    return t


def _ray_segment_hits(
    ox: FloatArray,
    oy: FloatArray,
    dx: FloatArray,
    dy: FloatArray,
    ax: FloatArray,
    ay: FloatArray,
    ex: FloatArray,
    ey: FloatArray,
    seg_len: FloatArray,
) -> FloatArray:
    """Hit distance [m] of rays o + t d on segments a + s e (seg_len = |e|); inf = miss.
    Elementwise on arrays that broadcast: the brute-force (B, 1) x (M,) and the culled
    per-pair (K,) paths share this arithmetic, so they agree bit for bit."""
    aox, aoy = ax - ox, ay - oy  # segment start seen from the origin
    # o + t d = a + s e  =>  t = (ao x e) / (d x e),  s = (ao x d) / (d x e)
    denom = dx * ey - dy * ex
    num_s = aox * dy - aoy * dx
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


def _ray_circle_hits(
    ox: FloatArray,
    oy: FloatArray,
    dx: FloatArray,
    dy: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
    cr: FloatArray,
) -> FloatArray:
    """Hit distance [m] of rays o + t d on circles (c, cr); inf = miss, 0 from inside.
    Elementwise on broadcasting arrays (shared by the brute-force and culled paths)."""
    fx, fy = ox - cx, oy - cy  # centre to origin
    b = fx * dx + fy * dy
    c = fx * fx + fy * fy - cr * cr  # < 0: the origin is inside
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
    *,
    beam_width: ArrayLike = 0.0,
    culling: bool | None = None,
) -> FloatArray:
    """Every robot's sonar ranges (N, S) [m].

    poses: (N, 3) [x m, y m, theta rad]; radii: (N,) [m]; sonar_poses: (S, 3) body frame
    [m, m, rad]; movers: (K, 3) x y r [m] or None; max_range: [m]; beam_width: (N,) or
    float [rad], each robot's full beam width, 0 <= w < pi (0: one exact ray per
    transducer; the world passes 0.5236 for the P3-DX cone). Other robots are discs of
    their radius, a robot's own disc is excluded, movers and static circles are circles, and
    the map's segments are walls. A transducer inside a map polygon or outside the bounds
    reads 0. ``culling``: as in ``cast`` (None: by problem size; the ranges are identical).
    """
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    sp = np.asarray(sonar_poses, dtype=np.float64).reshape(-1, 3)
    n, n_sonars = p.shape[0], sp.shape[0]
    r = radii_of(radii, n)
    width = _widths(beam_width, n)
    half = 0.5 * width
    cos_h, sin_h = np.cos(half), np.sin(half)  # (N,): one call for either path, same bits
    cone = width > 0.0
    mov = np.zeros((0, 3)) if movers is None else np.asarray(movers, dtype=np.float64)
    mov = mov.reshape(-1, 3)
    smap = static_map
    robots = np.column_stack([p[:, 0], p[:, 1], r])
    circles = np.concatenate([smap.circles, robots, mov], axis=0)
    circle_owner = np.concatenate(
        [np.full(smap.circles.shape[0], -1), np.arange(n), np.full(mov.shape[0], -1)]
    )
    n_shapes = smap.segments.shape[0] + circles.shape[0]
    if not max_range >= 0:
        raise ValueError(f"max_range must be >= 0, got {max_range}")
    if use_culling(culling, n * n_sonars, n_shapes, p, sp, r, mov, max_range) and moderate_map(
        smap
    ):
        cones = (cos_h, sin_h, cone) if cone.any() else None
        return _scan_blocks(p, sp, smap, circles, circle_owner, float(max_range), cones)
    origins, dirs = sensor_rays(p, sp)
    flat_o, flat_d = origins.reshape(-1, 2), dirs.reshape(-1, 2)
    flat_cone: BoolArray | None = None
    edge = None
    if cone.any():
        flat_cone = np.repeat(cone, n_sonars)
        e = beam.edges(dirs[..., 0], dirs[..., 1], cos_h[:, None], sin_h[:, None])  # (N, S)
        edge = np.stack(e, axis=-1).reshape(-1, 4)
    out = _cast_brute(
        flat_o,
        flat_d,
        smap.segments,
        circles,
        float(max_range),
        np.repeat(np.arange(n), n_sonars),
        circle_owner,
        flat_cone,
        edge,
    )
    ranges = np.clip(out, 0.0, max_range)
    buried = outside_bounds(flat_o[:, 0], flat_o[:, 1], smap.bounds)
    buried |= inside_polygons(origins, smap, culling=culling).reshape(-1)
    return np.where(buried, 0.0, ranges).reshape(n, n_sonars)


# --- the block broad phase of ``scan`` ------------------------------------------------------

_BLOCK_SPLIT = 2  # block-grid cells per max_range: a ray's box spans <= 3 cells, one block


def _scan_index(smap: StaticMap, max_range: float) -> StaticBlocks:
    """The map on a ``BlockGrid`` for rays of ``max_range``, segments grown as in
    ``_segment_index``. At 4 m the grid is the clearance's (the discs are shared)."""
    cell = max(max_range, 0.5) * (1.0 + 1e-6) / _BLOCK_SPLIT  # (1 + 1e-6): no rounding tie
    _, grow = _segment_grow(smap.segments, max_range)
    return static_blocks(smap, block_grid(smap, cell, _BLOCK_SPLIT + 1), grow)


def _scan_blocks(
    p: FloatArray,
    sp: FloatArray,
    smap: StaticMap,
    circ: FloatArray,
    c_own: IntArray,
    max_range: float,
    cones: tuple[FloatArray, FloatArray, BoolArray] | None = None,
) -> FloatArray:
    """``scan``'s ranges (N, S) for poses p (N, 3), sonar poses sp (S, 3) and circles circ
    (C, 3) (owners c_own (C,)); ``cones``: each robot's cos and sin of its half beam width
    and whether it is a cone (N,), None if every robot's beams are rays. Each beam is tested
    against the segment groups and circles registered in its box's block, a superset of the
    pairs whose boxes overlap (those of ``_cast_culled``), and each robot's transducers
    against the polygons of their common box's block; so the same minima. Beams are
    sonar-major inside (beam b = s N + i: every elementwise loop runs over robots). Beams
    whose box does not fit a block (none unless the grid is coarsened or a beam is wider
    than 60 degrees) take the brute-force cast."""
    index = smap.cached(("sonar blocks", max_range), lambda: _scan_index(smap, max_range))
    grid = index.grid
    n, n_sonars = p.shape[0], sp.shape[0]
    pt = p.T
    n_cols = 4 if cones is None else 8
    grid_rays = np.empty((n_cols, n_sonars, n))  # ox oy dx dy [e1x e1y e2x e2y], sonar-major
    ox, oy, dx, dy = _ray_coords(
        pt[None, 0], pt[None, 1], pt[None, 2], sp[:, 0:1], sp[:, 1:2], sp[:, 2:3]
    )
    grid_rays[0], grid_rays[1], grid_rays[2], grid_rays[3] = ox, oy, dx, dy
    cone: BoolArray | None = None
    if cones is not None:
        cos_h, sin_h, robot_cone = cones
        e = beam.edges(dx, dy, cos_h[None, :], sin_h[None, :])
        grid_rays[4], grid_rays[5], grid_rays[6], grid_rays[7] = e
        cone = np.tile(robot_cone, n_sonars)
    rays = grid_rays.reshape(n_cols, -1)
    box = np.empty((4, rays.shape[1]))
    if cone is None or not cone.all():
        end = rays[2:4] * max_range
        end += rays[:2]
        np.minimum(rays[:2], end, out=box[:2])
        np.maximum(rays[:2], end, out=box[2:])
    if cone is not None:
        sector = beam.sector_box(rays[0], rays[1], rays[4], rays[5], rays[6], rays[7], max_range)
        for row, edge in enumerate(sector):
            box[row] = edge if cone.all() else np.where(cone, edge, box[row])
    block, fits = grid.blocks(box)
    q4 = query4(box)
    table = rays.T.copy()  # (B, 4 or 8) rows for the pairs' gathers
    out = filled(table.shape[0], max_range)
    # segments: (4, K) pairs of a beam and a group's members
    qi, gi = index.seg_blocks.gather(block)
    k = nonzero(overlap(index.seg_box, q4, qi, gi))
    qi = qi.take(k)
    mem = index.members.take(gi.take(k), axis=0).T
    t = _pair_segment_hits(table, qi, tuple(np.asarray(a.take(mem)) for a in index.seg), cone)
    np.fmin.at(out, qi, np.fmin(np.fmin(t[0], t[1]), np.fmin(t[2], t[3])))
    # circles: a beam's own skipped (beam b belongs to robot b mod N)
    if circ.shape[0]:
        s = slack(rays[:2], circ)
        if s + _CIRCLE_GROW * (float(np.maximum.reduce(circ[:, 2])) + max_range) <= DISC_PAD:
            c_blocks, c_box = disc_blocks(grid, circ)  # the tick's shared registration
        else:
            c_boxes = disc_boxes(circ, s + _CIRCLE_GROW * (circ[:, 2] + max_range))
            c_blocks, c_box = grid.register(c_boxes), box4(c_boxes)
        qi, ci = c_blocks.gather(block)
        keep = overlap(c_box, q4, qi, ci)
        keep &= qi % n != c_own.take(ci)
        k = nonzero(keep)
        qi, ci = qi.take(k), ci.take(k)
        np.fmin.at(out, qi, _pair_circle_hits(table, qi, circ.take(ci, axis=0), cone))
    if fits is not None:  # the brute force for the rest (same ranges)
        bad = nonzero(~fits)
        o, d = table[bad, 0:2], table[bad, 2:4]
        c_bad = None if cone is None else cone[bad]
        e_bad = None if cone is None else table[bad, 4:8]
        out[bad] = _cast_brute(o, d, smap.segments, circ, max_range, bad % n, c_own, c_bad, e_bad)
    ranges = np.clip(out, 0.0, max_range).reshape(n_sonars, n)
    ox, oy = rays[0].reshape(n_sonars, n), rays[1].reshape(n_sonars, n)
    buried = outside_bounds(ox, oy, smap.bounds) | _inside_blocks(ox, oy, index)
    return np.where(buried, 0.0, ranges).T


def _inside_blocks(ox: FloatArray, oy: FloatArray, index: StaticBlocks) -> NDArray[np.bool_]:
    """(S, N) whether each transducer ox, oy (S, N) [m] is strictly inside a map polygon,
    from the polygons of the block of each robot's transducer box (as ``inside_polygons``)."""
    found = np.zeros(ox.shape, dtype=bool)
    if index.polys.shape[0] == 0 or ox.size == 0:
        return found
    box = np.empty((4, ox.shape[1]))
    np.minimum.reduce(ox, axis=0, out=box[0])
    np.minimum.reduce(oy, axis=0, out=box[1])
    np.maximum.reduce(ox, axis=0, out=box[2])
    np.maximum.reduce(oy, axis=0, out=box[3])
    block, fits = index.grid.blocks(box)
    qi, pi = index.poly_blocks.gather(block)
    k = nonzero(overlap(index.poly_box, query4(box), qi, pi))
    if k.size:
        qi, pi = qi.take(k), pi.take(k)
        poly, e = index.polys[pi], index.edge[pi]  # (K, V, 2)
        rel_x = ox[:, qi, None] - poly[:, :, 0]  # (S, K, V)
        rel_y = oy[:, qi, None] - poly[:, :, 1]
        cross = e[:, :, 0] * rel_y - e[:, :, 1] * rel_x
        inside = np.all(cross > 0, axis=-1) | np.all(cross < 0, axis=-1)  # (S, K)
        j, kk = np.nonzero(inside)
        found[j, qi.take(kk)] = True
    if fits is not None:
        bad = nonzero(~fits)
        pts = np.stack([ox[:, bad], oy[:, bad]], axis=-1).reshape(-1, 2)
        found[:, bad] = point_in_polygons(pts, index.polys, culling=False).reshape(-1, bad.size)
    return found
