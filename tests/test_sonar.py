"""Exact-number and property tests of world/sonar.py and world/shapes.py."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from vtpc.world.shapes import (
    StaticMap,
    build_static_map,
    clearance,
    point_in_polygons,
    point_segment_distance,
    rect_corners,
    wall_polygons,
)
from vtpc.world.sonar import P3DX_SONAR, cast, scan, sensor_rays

NO_SEGMENTS = np.zeros((0, 4))
NO_CIRCLES = np.zeros((0, 3))
FAR = (-100.0, -100.0, 100.0, 100.0)  # bounds well beyond the 4 m sonar range
CENTRE_SONAR = np.array([[0.0, 0.0, 0.0]])  # one transducer at the robot centre, facing ahead


def unit(angle: float) -> np.ndarray:
    return np.array([[math.cos(angle), math.sin(angle)]])


# --- P3DX_SONAR and sensor_rays -------------------------------------------------------------


def test_p3dx_sonar_table() -> None:
    assert P3DX_SONAR.shape == (16, 3)
    assert not P3DX_SONAR.flags.writeable
    np.testing.assert_allclose(P3DX_SONAR[3], [0.166, 0.027, math.radians(10)])  # front 3
    np.testing.assert_allclose(P3DX_SONAR[11], [-0.255, -0.027, math.radians(-170)])  # rear
    # the ring is symmetric about the x axis: sonar i mirrors 7 - i (front), 23 - i (rear)
    front, rear = P3DX_SONAR[:8], P3DX_SONAR[8:]
    np.testing.assert_allclose(front[::-1] * [1, -1, -1], front)
    np.testing.assert_allclose(rear[::-1] * [1, -1, -1], rear)
    with pytest.raises(ValueError, match="assignment destination is read-only"):
        P3DX_SONAR[0, 0] = 1.0


def test_sensor_rays_world_frame() -> None:
    origins, dirs = sensor_rays(np.array([[1.0, 2.0, math.pi / 2]]), P3DX_SONAR)
    assert origins.shape == (1, 16, 2) and dirs.shape == (1, 16, 2)
    # body (0.166, 0.027) turned by 90 deg is (-0.027, 0.166); heading 90 + 10 = 100 deg
    np.testing.assert_allclose(origins[0, 3], [1.0 - 0.027, 2.0 + 0.166], atol=1e-12)
    np.testing.assert_allclose(dirs[0, 3], unit(math.radians(100))[0], atol=1e-12)
    np.testing.assert_allclose(np.hypot(dirs[..., 0], dirs[..., 1]), 1.0)


# --- cast -----------------------------------------------------------------------------------


def test_ray_at_30_degrees_to_wall() -> None:
    t = cast(np.zeros((1, 2)), unit(math.radians(30)), [[3.0, -10.0, 3.0, 10.0]], NO_CIRCLES, 10.0)
    np.testing.assert_allclose(t, [3.4641016151377544])  # 3 / cos 30 deg = 2 sqrt(3)


def test_disc_hit() -> None:
    t = cast(np.zeros((1, 2)), unit(0.0), NO_SEGMENTS, [[5.0, 0.0, 1.0]], 10.0)
    np.testing.assert_allclose(t, [4.0])  # 5 - 1


def test_disc_hit_off_axis() -> None:
    # circle (5, 0.6) r 1: the ray y = 0 enters at x = 5 - sqrt(1 - 0.36) = 5 - 0.8 = 4.2
    t = cast(np.zeros((1, 2)), unit(0.0), NO_SEGMENTS, [[5.0, 0.6, 1.0]], 10.0)
    np.testing.assert_allclose(t, [4.2])


def test_nearest_of_several_and_behind_ignored() -> None:
    segs = [[-2.0, -1.0, -2.0, 1.0], [6.0, -1.0, 6.0, 1.0]]  # one behind, one at 6 m
    circles = [[3.0, 0.0, 0.5], [-1.0, 0.0, 0.5]]  # one at 2.5 m, one behind
    t = cast(np.zeros((1, 2)), unit(0.0), segs, circles, 10.0)
    np.testing.assert_allclose(t, [2.5])  # 3 - 0.5


def test_nothing_in_range_is_max_range() -> None:
    t = cast(np.zeros((2, 2)), np.vstack([unit(0.0), unit(2.0)]), [[5.0, -1, 5.0, 1]], [], 4.0)
    np.testing.assert_array_equal(t, [4.0, 4.0])  # wall at 5 m > 4 m; the other ray misses


def test_empty_shapes_and_empty_rays() -> None:
    t = cast(np.zeros((3, 2)), np.tile(unit(1.0), (3, 1)), NO_SEGMENTS, NO_CIRCLES, 4.0)
    np.testing.assert_array_equal(t, [4.0, 4.0, 4.0])
    assert cast(np.zeros((0, 2)), np.zeros((0, 2)), NO_SEGMENTS, NO_CIRCLES, 4.0).shape == (0,)


def test_own_disc_excluded_other_disc_inside_reads_zero() -> None:
    circles = [[0.0, 0.0, 0.25], [3.0, 0.0, 0.25]]  # disc of robot 0, disc of robot 1
    origins = np.array([[0.0, 0.0], [0.0, 0.0]])
    dirs = np.vstack([unit(0.0), unit(0.0)])
    t = cast(origins, dirs, NO_SEGMENTS, circles, 4.0, ray_owner=[0, 1], circle_owner=[0, 1])
    # ray of robot 0 skips its own disc and sees robot 1 at 3 - 0.25 = 2.75;
    # a ray owned by robot 1 starting inside robot 0's disc reads 0
    np.testing.assert_allclose(t, [2.75, 0.0])


def test_negative_owner_owns_nothing() -> None:
    t = cast(np.zeros((1, 2)), unit(0.0), NO_SEGMENTS, [[2.0, 0, 0.5]], 4.0, [-1], [-1])
    np.testing.assert_allclose(t, [1.5])  # 2 - 0.5: a mover is seen by an unowned ray


def test_ray_through_a_corner_does_not_slip_between_edges() -> None:
    square = [[1.0, 0.0, 1.0, 1.0], [1.0, 1.0, 0.0, 1.0]]  # two edges meeting at (1, 1)
    t = cast(np.zeros((1, 2)), unit(math.pi / 4), square, NO_CIRCLES, 4.0)
    np.testing.assert_allclose(t, [math.sqrt(2.0)])  # |(1, 1)|


def test_segment_on_the_ray_line() -> None:
    seg = [[1.0, 0.0, 3.0, 0.0]]
    origins = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]])
    t = cast(origins, np.tile(unit(0.0), (3, 1)), seg, NO_CIRCLES, 4.0)
    np.testing.assert_allclose(t, [1.0, 0.0, 4.0])  # near end at 1 m; on it; past it


def test_zero_max_range() -> None:
    np.testing.assert_array_equal(cast(np.zeros((1, 2)), unit(0.0), [], [], 0.0), [0.0])
    with pytest.raises(ValueError, match=r"max_range must be >= 0, got -1\.0"):
        cast(np.zeros((1, 2)), unit(0.0), [], [], -1.0)


def test_chunked_cast_equals_small_casts() -> None:
    rng = np.random.default_rng(7)
    origins = rng.uniform(-5, 5, (2500, 2))
    angles = rng.uniform(-math.pi, math.pi, 2500)
    dirs = np.column_stack([np.cos(angles), np.sin(angles)])
    starts = rng.uniform(-8, 8, (400, 2))
    segs = np.column_stack([starts, starts + rng.uniform(-0.5, 0.5, (400, 2))])  # short walls
    circles = np.column_stack([rng.uniform(-8, 8, (300, 2)), rng.uniform(0, 0.2, 300)])
    whole = cast(origins, dirs, segs, circles, 4.0)  # 2500 x 700 > one chunk
    parts = [
        cast(origins[i : i + 100], dirs[i : i + 100], segs, circles, 4.0)
        for i in range(0, 2500, 100)
    ]
    assert 0.0 < np.mean(whole) < 4.0  # some rays hit, some do not
    np.testing.assert_array_equal(whole, np.concatenate(parts))


# --- scan -----------------------------------------------------------------------------------


def test_front_sonar_facing_a_wall() -> None:
    world = build_static_map(FAR, walls=[([[2.0, -5.0], [2.0, 5.0]], 0.0)])
    ranges = scan(np.zeros((1, 3)), [0.25], P3DX_SONAR, world, None, 4.0)
    assert ranges.shape == (1, 16)
    # sonar 3 at (0.166, 0.027), heading 10 deg: (2 - 0.166) / cos 10 deg = 1.834 / 0.98481;
    # it hits at y = 0.027 + 1.8623 sin 10 deg = 0.350, well inside the wall
    assert ranges[0, 3] == pytest.approx(1.834 / math.cos(math.radians(10)), abs=1e-12)
    assert ranges[0, 3] == pytest.approx(1.8622925, abs=1e-7)
    assert ranges[0, 4] == pytest.approx(ranges[0, 3], abs=1e-12)  # mirror image
    # sonar 2 at (0.148, 0.078), 30 deg: (2 - 0.148) / cos 30 deg = 2.1385
    assert ranges[0, 2] == pytest.approx(1.852 / math.cos(math.radians(30)), abs=1e-12)
    # sonar 0 looks at +y (wall never met), rear ring looks away: all max_range
    np.testing.assert_array_equal(ranges[0, [0, 7, *range(8, 16)]], 4.0)


def test_robots_see_each_other_not_themselves() -> None:
    world = build_static_map(FAR)
    poses = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, math.pi]])  # facing each other
    ranges = scan(poses, [0.25, 0.4], CENTRE_SONAR, world, None, 4.0)
    # each sonar starts inside its own disc (excluded): 3 - 0.4 = 2.6 and 3 - 0.25 = 2.75
    np.testing.assert_allclose(ranges, [[2.6], [2.75]])


def test_movers_and_static_circles() -> None:
    world = build_static_map(FAR, circles=[((0.0, -3.0), 0.5)])
    sonars = np.array([[0.0, 0.0, math.pi / 2], [0.0, 0.0, -math.pi / 2]])  # left and right
    ranges = scan(np.zeros((1, 3)), [0.25], sonars, world, [[0.0, 2.0, 0.3]], 4.0)
    np.testing.assert_allclose(ranges, [[1.7, 2.5]])  # 2 - 0.3 mover; 3 - 0.5 circle


def test_sonar_inside_another_robot_or_a_rect_reads_zero() -> None:
    world = build_static_map(FAR, rects=[((-5.0, 0.0), (1.0, 1.0), 0.0)])
    sonar = np.array([[0.2, 0.0, math.pi]])  # 0.2 m ahead of the centre, facing backwards
    # robot 1's sonar (at x = 0.5 - 0.2 = 0.3) lies in robot 0's disc r 0.4 (contact);
    # robot 2's sonar (at -5 + 0.2 = -4.8) lies in the rect [-5.5, -4.5]
    poses = np.array([[0.0, 0.0, math.pi], [0.5, 0.0, math.pi], [-5.0, 0.0, 0.0]])
    ranges = scan(poses, [0.4, 0.1, 0.1], sonar, world, None, 4.0)
    assert ranges[1, 0] == 0.0 and ranges[2, 0] == 0.0
    # robot 0's sonar at -0.2 facing +x sees robot 1's disc at 0.5 - 0.1 = 0.4: 0.6 m
    assert ranges[0, 0] == pytest.approx(0.6)


def test_bounds_are_walls() -> None:
    world = build_static_map((0.0, 0.0, 10.0, 10.0))
    ranges = scan([[8.0, 5.0, 0.0]], [0.25], CENTRE_SONAR, world, np.zeros((0, 3)), 4.0)
    np.testing.assert_allclose(ranges, [[2.0]])  # 10 - 8


# --- shapes and clearance -------------------------------------------------------------------


def test_rect_corners_ccw() -> None:
    corners = rect_corners((1.0, 2.0), (4.0, 2.0), math.pi / 2)
    # local (-2, -1), (2, -1), (2, 1), (-2, 1) turned by 90 deg ((x, y) -> (-y, x)), + (1, 2)
    np.testing.assert_allclose(corners, [[2, 0], [2, 4], [0, 4], [0, 0]], atol=1e-12)
    x, y = corners[:, 0], corners[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) == pytest.approx(8.0)  # CCW


def test_wall_polygons() -> None:
    quads = wall_polygons([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]], 0.2)
    assert len(quads) == 2
    np.testing.assert_allclose(quads[0], [[0, -0.1], [2, -0.1], [2, 0.1], [0, 0.1]])
    np.testing.assert_allclose(quads[1], [[2.1, 0], [2.1, 1], [1.9, 1], [1.9, 0]])
    flat = wall_polygons([[0.0, 0.0], [2.0, 0.0]], 0.0)  # degenerate: p0 p1 p1 p0
    np.testing.assert_allclose(flat[0], [[0, 0], [2, 0], [2, 0], [0, 0]])


def test_build_static_map_counts() -> None:
    world = build_static_map(
        (0, 0, 20, 20),
        rects=[((8, 8), (2, 1), 0.0)],
        walls=[([[4, 0], [4, 8], [6, 8]], 0.0), ([[10, 1], [10, 5]], 0.2)],
        circles=[((12, 5), 0.6)],
    )
    # 4 bounds + 4 rect + 2 thin-wall + 4 thick-wall edges; rect and thick wall are polygons
    assert world.segments.shape == (14, 4)
    assert world.polygons.shape == (2, 4, 2)
    np.testing.assert_array_equal(world.circles, [[12, 5, 0.6]])
    np.testing.assert_array_equal(world.bounds, [0, 0, 20, 20])
    assert not world.segments.flags.writeable
    with pytest.raises(ValueError, match="bounds"):
        build_static_map((0, 0, 0, 5))


def test_point_in_polygons() -> None:
    polys = np.stack([rect_corners((0, 0), (2, 2), 0.0), rect_corners((5, 0), (2, 2), 0.0)[::-1]])
    pts = [[0.5, 0.5], [5.9, 0.0], [1.0, 0.0], [3.0, 0.0]]  # in, in (CW quad), on edge, out
    np.testing.assert_array_equal(point_in_polygons(pts, polys), [True, True, False, False])
    degenerate = wall_polygons([[0.0, 0.0], [2.0, 0.0]], 0.0)[0][None]
    assert not point_in_polygons([[1.0, 0.0]], degenerate)[0]


def test_clearance_to_a_segment() -> None:
    world = build_static_map(FAR, walls=[([[1.0, -5.0], [1.0, 5.0]], 0.0)])
    np.testing.assert_allclose(clearance([[0.0, 0.0]], [0.25], world), [0.75])  # 1 - 0.25


def test_clearance_between_robots_and_movers() -> None:
    world = build_static_map(FAR)
    centers = np.array([[0.0, 0.0], [1.0, 0.0]])
    discs = np.array([[0.0, 0.0, 0.25], [1.0, 0.0, 0.25], [1.0, 3.0, 0.5]])  # 2 robots, mover
    gaps = clearance(centers, [0.25, 0.25], world, discs, [0, 1, -1])
    np.testing.assert_allclose(gaps, [0.5, 0.5])  # 1 - 0.25 - 0.25; the mover is 2.25 away
    gaps = clearance(centers[1:], [0.25], world, discs[1:], [0, -1])  # robot 0 = this disc
    np.testing.assert_allclose(gaps, [2.25])  # 3 - 0.5 - 0.25, own disc ignored


def test_clearance_static_circle_inside_rect_outside_bounds() -> None:
    world = build_static_map(
        (-10, -10, 10, 10), rects=[((5.0, 0.0), (2.0, 2.0), 0.0)], circles=[((0, -3), 1.0)]
    )
    centers = [[0.0, 0.0], [5.5, 0.0], [11.0, 0.0]]
    gaps = clearance(centers, [0.25, 0.25, 0.25], world)
    # 3 - 1 - 0.25 circle; 0.5 deep in the rect: -(0.5 + 0.25); 1 m outside: -(1 + 0.25)
    np.testing.assert_allclose(gaps, [1.75, -0.75, -1.25])


def test_point_segment_distance() -> None:
    d = point_segment_distance([[0.0, 1.0], [3.0, 4.0], [-3.0, 0.0]], [[-1.0, 0.0, 1.0, 0.0]])
    np.testing.assert_allclose(d[:, 0], [1.0, math.hypot(2, 4), 2.0])  # foot, end, end


# --- properties -----------------------------------------------------------------------------

coord = st.floats(-10.0, 10.0, allow_nan=False)
xy = st.tuples(coord, coord)


@st.composite
def random_world(draw: st.DrawFn) -> StaticMap:
    rects = draw(
        st.lists(
            st.tuples(xy, st.tuples(st.floats(0, 3), st.floats(0, 3)), st.floats(-4, 4)),
            max_size=4,
        )
    )
    walls = draw(
        st.lists(st.tuples(st.lists(xy, min_size=2, max_size=4), st.floats(0, 0.3)), max_size=3)
    )
    circles = draw(st.lists(st.tuples(xy, st.floats(0, 2)), max_size=4))
    return build_static_map((-12, -12, 12, 12), rects, walls, circles)


@settings(database=None, max_examples=150, deadline=None)
@given(
    world=random_world(),
    poses=hnp.arrays(np.float64, st.tuples(st.integers(1, 5), st.just(3)), elements=coord),
    movers=hnp.arrays(np.float64, st.tuples(st.integers(0, 3), st.just(3)), elements=coord),
    max_range=st.floats(0.0, 6.0),
)
def test_every_range_within_bounds(
    world: StaticMap, poses: np.ndarray, movers: np.ndarray, max_range: float
) -> None:
    movers[:, 2] = np.abs(movers[:, 2]) / 5  # radii 0..2 m
    n = poses.shape[0]
    ranges = scan(poses, np.full(n, 0.25), P3DX_SONAR, world, movers, max_range)
    assert ranges.shape == (n, 16)
    assert np.all(np.isfinite(ranges))
    assert np.all((ranges >= 0.0) & (ranges <= max_range))


@settings(database=None, max_examples=150)
@given(pose=hnp.arrays(np.float64, (1, 3), elements=st.floats(-50, 50)), r=st.floats(0.05, 1))
def test_empty_world_reads_max_range(pose: np.ndarray, r: float) -> None:
    world = build_static_map((-1000.0, -1000.0, 1000.0, 1000.0))
    ranges = scan(pose, [r], P3DX_SONAR, world, None, 4.0)
    np.testing.assert_array_equal(ranges, np.full((1, 16), 4.0))


@settings(database=None, max_examples=150)
@given(
    origins=hnp.arrays(np.float64, (8, 2), elements=coord),
    angles=hnp.arrays(np.float64, (8,), elements=st.floats(-4, 4)),
    segs=hnp.arrays(np.float64, st.tuples(st.integers(1, 6), st.just(4)), elements=coord),
)
def test_hit_point_lies_on_a_segment(
    origins: np.ndarray, angles: np.ndarray, segs: np.ndarray
) -> None:
    dirs = np.column_stack([np.cos(angles), np.sin(angles)])
    t = cast(origins, dirs, segs, NO_CIRCLES, 30.0)
    hit = t < 30.0
    points = origins[hit] + t[hit, None] * dirs[hit]
    assert np.all(point_segment_distance(points, segs).min(axis=1, initial=np.inf) < 1e-6)


def test_subnormal_rect_no_overflow() -> None:
    # a rect 2.2e-311 m wide (found by hypothesis): its short edges are points, no 1/0 warning
    world = build_static_map((-12, -12, 12, 12), rects=[((0.0, 0.5), (2.2e-311, 1.0), 0.0)])
    ranges = scan([[-1.0, 0.5, 0.0]], [0.25], CENTRE_SONAR, world, None, 4.0)
    np.testing.assert_allclose(ranges, [[1.0]])  # the long edge at x = 0
    np.testing.assert_allclose(clearance([[-1.0, 0.5]], [0.25], world), [0.75])


# --- the block broad phase (sonar.scan, shapes.clearance at scale) ---------------------------


def _block_world() -> StaticMap:
    rng = np.random.default_rng(3)
    rects = [
        ((float(x), float(y)), (1.0, 0.6), float(a)) for x, y, a in rng.uniform(-9, 9, (40, 3))
    ]
    walls = [([(-5.0, -8.0), (5.0, -8.0), (5.0, 0.0)], 0.2), ([(-8.0, 3.0), (-2.0, 9.0)], 0.0)]
    return build_static_map((-10, -10, 10, 10), rects, walls, [((0.0, 0.0), 0.7)])


def test_block_paths_equal_brute_force_near_far_and_buried() -> None:
    # robots inside rects, in contact, in the open, outside the bounds and very far away
    # (their coordinates' slack exceeds the shared disc registration's pad), so every
    # fallback of the block paths runs
    m = _block_world()
    rng = np.random.default_rng(5)
    poses = np.column_stack([rng.uniform(-11, 11, (60, 2)), rng.uniform(-4, 4, 60)])
    poses[1:6, :2] = poses[0:5, :2] + 0.3  # touching neighbours
    poses[6:9, :2] = m.polygons[:3].mean(axis=1)  # buried in rects
    movers = np.array([[1.0, 1.0, 0.3], [-3.0, 2.0, 0.4]])
    radii = np.full(poses.shape[0], 0.25)
    for far in (0.0, 3e9):
        p = poses.copy()
        p[-4:, :2] += far
        for max_range, width in itertools.product((0.0, 1.0, 4.0), (0.0, 0.5236)):
            brute = scan(
                p, radii, P3DX_SONAR, m, movers, max_range, beam_width=width, culling=False
            )
            culled = scan(
                p, radii, P3DX_SONAR, m, movers, max_range, beam_width=width, culling=True
            )
            np.testing.assert_array_equal(culled, brute)
        discs = np.vstack([np.column_stack([p[:, :2], radii]), movers])
        owner = np.concatenate([np.arange(p.shape[0]), [-1, -1]])
        for r in (radii, np.linspace(0.0, 2.0, p.shape[0])):
            brute = clearance(p[:, :2], r, m, discs, owner, culling=False)
            culled = clearance(p[:, :2], r, m, discs, owner, culling=True)
            np.testing.assert_array_equal(culled, brute)


def test_shared_disc_registration_follows_the_discs() -> None:
    # the tick's disc registration is reused only while the discs are the same bytes
    m = _block_world()
    rng = np.random.default_rng(8)
    poses = np.column_stack([rng.uniform(-9, 9, (40, 2)), rng.uniform(-4, 4, 40)])
    radii = np.full(40, 0.25)
    for step in range(4):
        movers = np.array([[-6.0 + 3.0 * step, 0.5, 0.5]])
        discs = np.vstack([np.column_stack([poses[:, :2], radii]), movers])
        owner = np.concatenate([np.arange(40), [-1]])
        np.testing.assert_array_equal(
            clearance(poses[:, :2], radii, m, discs, owner, culling=True),
            clearance(poses[:, :2], radii, m, discs, owner, culling=False),
        )
        for width in (0.0, 0.5236):
            np.testing.assert_array_equal(
                scan(poses, radii, P3DX_SONAR, m, movers, 4.0, beam_width=width, culling=True),
                scan(poses, radii, P3DX_SONAR, m, movers, 4.0, beam_width=width, culling=False),
            )
        poses[:, :2] += 0.4


def test_block_fallbacks_equal_brute_force(monkeypatch: pytest.MonkeyPatch) -> None:
    # queries that do not fit a block (only on grids where rounding or huge coordinates
    # widen a box; forced here for every third) and robots the first lookup cannot settle
    # (many, large) take the generic paths
    from vtpc.world.blocks import BlockGrid

    blocks = BlockGrid.blocks

    def unfit(self: BlockGrid, box: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        block, fits = blocks(self, box)
        forced = np.arange(block.size) % 3 != 0
        return block, forced if fits is None else forced & fits

    m = _block_world()
    rng = np.random.default_rng(11)
    n = 400
    poses = np.column_stack([rng.uniform(-11, 11, (n, 2)), rng.uniform(-4, 4, n)])
    poses[:3, :2] = m.polygons[:3].mean(axis=1)
    radii = np.linspace(0.0, 2.0, n)
    discs = np.column_stack([poses[:, :2], radii])
    wide_ring = np.array([[0.1, 0.0, 0.0], [0.0, 1.2, 1.0], [-1.0, 0.0, np.pi]])  # 1 m out
    for patched in (False, True):
        if patched:
            monkeypatch.setattr(BlockGrid, "blocks", unfit)
        for r in (radii, np.full(n, 0.25)):
            np.testing.assert_array_equal(
                clearance(poses[:, :2], r, m, discs, np.arange(n), culling=True),
                clearance(poses[:, :2], r, m, discs, np.arange(n), culling=False),
            )
        for sonar_poses, max_range in ((P3DX_SONAR, 4.0), (wide_ring, 0.5)):
            for width in (0.0, 0.5236):
                np.testing.assert_array_equal(
                    scan(
                        poses[:80],
                        0.25,
                        sonar_poses,
                        m,
                        None,
                        max_range,
                        beam_width=width,
                        culling=True,
                    ),
                    scan(
                        poses[:80],
                        0.25,
                        sonar_poses,
                        m,
                        None,
                        max_range,
                        beam_width=width,
                        culling=False,
                    ),
                )
