"""The cone beam model (world/beam.py through world/sonar.py) and the seeded sonar errors:
exact numbers for the sector's nearest point, properties against sub-rays and sampling."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vtpc.world import beam
from vtpc.world.scenario import loads
from vtpc.world.shapes import build_static_map
from vtpc.world.sim import World
from vtpc.world.sonar import P3DX_SONAR, cast, scan

CONE = math.radians(30.0)  # the P3-DX's 30 deg beam (0.5236 rad in the scenario files)
NO_SEGMENTS = np.zeros((0, 4))
NO_CIRCLES = np.zeros((0, 3))
FAR = (-100.0, -100.0, 100.0, 100.0)


def unit(angle: float) -> np.ndarray:
    return np.array([[math.cos(angle), math.sin(angle)]])


# --- exact numbers --------------------------------------------------------------------------


def test_wall_end_10_degrees_off_the_axis() -> None:
    # a wall at x = 1 from y = tan 10 deg up: the axis (along +x) misses it; the cone's
    # upper half sees its near end, 10 deg off the axis, at 1 / cos 10 deg
    y0 = math.tan(math.radians(10.0))  # 0.17632698
    wall = [[1.0, y0, 1.0, 3.0]]
    ray = cast(np.zeros((1, 2)), unit(0.0), wall, NO_CIRCLES, 4.0)
    cone = cast(np.zeros((1, 2)), unit(0.0), wall, NO_CIRCLES, 4.0, beam_width=CONE)
    np.testing.assert_array_equal(ray, [4.0])  # no echo along the axis
    np.testing.assert_allclose(cone, [1.0 / math.cos(math.radians(10.0))], rtol=1e-12)  # 1.0154
    # 20 deg off the axis, the end lies outside the +-15 deg cone: nothing
    far_end = [[1.0, math.tan(math.radians(20.0)), 1.0, 3.0]]
    np.testing.assert_array_equal(
        cast(np.zeros((1, 2)), unit(0.0), far_end, NO_CIRCLES, 4.0, beam_width=CONE), [4.0]
    )


def test_axis_10_degrees_off_the_wall_normal_sees_the_foot() -> None:
    # the long wall x = 1: a ray at 10 deg hits it at 1 / cos 10 deg = 1.0154 m, but the cone
    # (+-15 deg) holds the perpendicular, so it reads the foot, 1 m
    wall = [[1.0, -5.0, 1.0, 5.0]]
    axis = unit(math.radians(10.0))
    ray = cast(np.zeros((1, 2)), axis, wall, NO_CIRCLES, 4.0)
    cone = cast(np.zeros((1, 2)), axis, wall, NO_CIRCLES, 4.0, beam_width=CONE)
    np.testing.assert_allclose(ray, [1.0 / math.cos(math.radians(10.0))], rtol=1e-12)
    np.testing.assert_allclose(cone, [1.0], rtol=1e-12)
    # at 20 deg the perpendicular is outside: the nearest point is on the edge at 5 deg,
    # 1 / cos 5 deg = 1.0038 m
    tilted = cast(
        np.zeros((1, 2)), unit(math.radians(20.0)), wall, NO_CIRCLES, 4.0, beam_width=CONE
    )
    np.testing.assert_allclose(tilted, [1.0 / math.cos(math.radians(5.0))], rtol=1e-12)


def test_disc_centred_and_beside_the_cone() -> None:
    # disc at 2 m, radius 0.5, centre 10 deg off the axis: inside the cone, so 2 - 0.5
    c = [[2.0 * math.cos(math.radians(10.0)), 2.0 * math.sin(math.radians(10.0)), 0.5]]
    np.testing.assert_allclose(
        cast(np.zeros((1, 2)), unit(0.0), NO_SEGMENTS, c, 4.0, beam_width=CONE), [1.5]
    )
    # centre 25 deg off: outside the cone, the edge at 15 deg is 10 deg off the centre line
    # and enters the disc at 2 cos 10 - sqrt(0.25 - 4 sin^2 10) (= 1.8443)
    a = math.radians(25.0)
    c = [[2.0 * math.cos(a), 2.0 * math.sin(a), 0.5]]
    off = math.radians(10.0)
    expect = 2.0 * math.cos(off) - math.sqrt(0.25 - 4.0 * math.sin(off) ** 2)
    np.testing.assert_allclose(
        cast(np.zeros((1, 2)), unit(0.0), NO_SEGMENTS, c, 4.0, beam_width=CONE), [expect]
    )
    # the ray along the axis misses this one: 2 sin 25 deg = 0.845 m off it > 0.5 m
    np.testing.assert_array_equal(cast(np.zeros((1, 2)), unit(0.0), NO_SEGMENTS, c, 4.0), [4.0])


def test_inside_a_disc_reads_zero_and_behind_is_nothing() -> None:
    circles = [[0.1, 0.0, 0.5], [-2.0, 0.0, 0.5]]
    t = cast(
        np.zeros((2, 2)),
        np.vstack([unit(0.0), unit(0.0)]),
        NO_SEGMENTS,
        circles,
        4.0,
        ray_owner=[0, 1],
        circle_owner=[1, 0],
        beam_width=CONE,
    )
    np.testing.assert_array_equal(t, [0.0, 4.0])  # inside the first; the second is behind


def test_pole_in_the_gap_between_two_rays() -> None:
    # a thin pole 2 m from the robot's centre at 60 deg: between the 50 and 90 deg sonars'
    # rays, inside sonar 1's cone (50 +- 15 deg), which reads its distance minus its radius
    pole = (2.0 * math.cos(math.radians(60.0)), 2.0 * math.sin(math.radians(60.0)))
    world = build_static_map(FAR, circles=[(pole, 0.05)])
    pose = np.array([[0.0, 0.0, 0.0]])
    ray = scan(pose, [0.25], P3DX_SONAR, world, None, 4.0)
    cone = scan(pose, [0.25], P3DX_SONAR, world, None, 4.0, beam_width=CONE)
    np.testing.assert_array_equal(ray, np.full((1, 16), 4.0))  # blind between 50 and 90
    sonar1 = (0.114, 0.119)  # ARIA front sonar 1, at 50 deg
    expect = np.full(16, 4.0)
    expect[1] = math.dist(sonar1, pole) - 0.05  # 1.8404 - 0.05
    np.testing.assert_allclose(cone[0], expect, rtol=1e-12)


def test_beam_widths_are_checked() -> None:
    for bad in (-0.1, math.pi, 4.0):
        with pytest.raises(ValueError, match="beam widths"):
            cast(np.zeros((1, 2)), unit(0.0), NO_SEGMENTS, NO_CIRCLES, 4.0, beam_width=bad)


# --- properties -----------------------------------------------------------------------------

coord = st.floats(-6.0, 6.0, allow_nan=False)


@settings(database=None, max_examples=120, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    width=st.sampled_from([0.05, CONE, 1.0, 2.5]),
    max_range=st.sampled_from([1.0, 4.0, 9.0]),
)
def test_cone_reads_the_nearest_point_inside_its_sector(
    seed: int, width: float, max_range: float
) -> None:
    """Against two references: every sub-ray inside the cone reads at least the cone (its
    hit is a point of the sector), and points sampled densely on the shapes inside the
    sector lie no nearer than the cone, and the nearest of them within the sampling step."""
    rng = np.random.default_rng(seed)
    o = rng.uniform(-2, 2, (1, 2))
    a = float(rng.uniform(-4, 4))
    segs = rng.uniform(-6, 6, (3, 4))
    circ = np.column_stack([rng.uniform(-6, 6, (2, 2)), rng.uniform(0.05, 1.0, 2)])
    got = float(cast(o, unit(a), segs, circ, max_range, beam_width=width)[0])
    # sub-rays across the cone
    angles = a + np.linspace(-width / 2, width / 2, 181)
    dirs = np.column_stack([np.cos(angles), np.sin(angles)])
    sub = cast(np.repeat(o, angles.size, axis=0), dirs, segs, circ, max_range)
    assert got <= float(sub.min()) + 1e-9
    # dense samples: segment points every <= 0.5 mm, disc rims every <= 0.5 mm
    pts = [seg[:2] + np.linspace(0, 1, 30001)[:, None] * (seg[2:] - seg[:2]) for seg in segs]
    th = np.linspace(0, 2 * np.pi, 12001)
    pts += [c[:2] + c[2] * np.column_stack([np.cos(th), np.sin(th)]) for c in circ]
    rel = np.vstack(pts) - o
    off = np.abs(np.remainder(np.arctan2(rel[:, 1], rel[:, 0]) - a + np.pi, 2 * np.pi) - np.pi)
    dist = np.hypot(rel[:, 0], rel[:, 1])[off <= width / 2]
    inside_disc = bool(np.any(np.hypot(*(circ[:, :2] - o).T) < circ[:, 2]))
    sampled = 0.0 if inside_disc else min(max_range, float(dist.min(initial=np.inf)))
    assert sampled - 2e-3 <= got <= sampled + 1e-9


@settings(database=None, max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_a_wider_cone_reads_no_farther(seed: int) -> None:
    rng = np.random.default_rng(seed)
    o = rng.uniform(-3, 3, (40, 2))
    ang = rng.uniform(-4, 4, 40)
    d = np.column_stack([np.cos(ang), np.sin(ang)])
    segs = rng.uniform(-6, 6, (8, 4))
    circ = np.column_stack([rng.uniform(-6, 6, (4, 2)), rng.uniform(0.05, 1.0, 4)])
    readings = [cast(o, d, segs, circ, 4.0, beam_width=w) for w in (0.0, 0.2, CONE, 1.5)]
    for narrow, wide in itertools.pairwise(readings):
        assert np.all(wide <= narrow + 1e-9)


# --- noise and missed echoes -----------------------------------------------------------------

NOISY = """
name = "noisy"
seed = 7
bounds = [0.0, 0.0, 10.0, 10.0]
[robot]
range_noise = 0.05
miss_prob = 0.2
[[robots]]
id = 0
start = [5.0, 5.0, 0.0]
goal = [9.0, 9.0]
[[robots]]
id = 1
start = [3.0, 3.0, 1.0]
goal = [1.0, 9.0]
"""


def test_noisy_draws_per_reading() -> None:
    ranges = np.array([[1.0, 4.0, 2.0], [0.5, 3.0, 4.0]])
    top = np.array([4.0, 4.0])
    none = beam.noisy(ranges, top, np.zeros(2), np.zeros(2), beam.noise_rng(1, 0))
    np.testing.assert_array_equal(none, ranges)  # std 0, no misses: unchanged
    missed = beam.noisy(ranges, top, np.zeros(2), np.ones(2), beam.noise_rng(1, 0))
    np.testing.assert_array_equal(missed, np.full((2, 3), 4.0))  # every echo missed
    only_first = beam.noisy(ranges, top, np.array([0.1, 0.0]), np.zeros(2), beam.noise_rng(1, 0))
    assert np.all(only_first[0, [0, 2]] != ranges[0, [0, 2]])  # robot 0's echoes moved
    assert only_first[0, 1] == 4.0  # its no-echo reading stays max range
    np.testing.assert_array_equal(only_first[1], ranges[1])  # robot 1 has no noise


def test_world_noise_is_seeded_and_deterministic() -> None:
    sc = loads(NOISY)
    a, b = World(sc), World(sc)
    clean = World(
        loads(
            NOISY.replace("range_noise = 0.05", "range_noise = 0.0").replace(
                "miss_prob = 0.2", "miss_prob = 0.0"
            )
        )
    )
    diffs, missed, echoes = [], 0, 0
    for _ in range(200):
        sa, sb, ideal = a.scans(), b.scans(), clean.scans()
        np.testing.assert_array_equal(sa, sb)  # the same seed and tick: the same readings
        np.testing.assert_array_equal(a.scans(), sa)  # a tick's scan is a pure function
        echo = ideal < 4.0
        kept = echo & (sa < 4.0)
        missed += int(np.sum(echo & (sa == 4.0)))
        echoes += int(np.sum(echo))
        diffs.append((sa - ideal)[kept])
        for w in (a, b, clean):
            w.tick += 1  # a new tick draws anew (the robots stand still)
    d = np.concatenate(diffs)
    assert echoes == 200 * int(np.sum(clean.scans() < 4.0))  # the robots stand still
    assert missed / echoes == pytest.approx(0.2, abs=0.02)  # miss_prob 0.2
    assert float(np.std(d)) == pytest.approx(0.05, rel=0.05)  # std 0.05 m
    assert abs(float(np.mean(d))) < 0.005
    other = World(loads(NOISY.replace("seed = 7", "seed = 8")))
    assert not np.array_equal(other.scans(), World(sc).scans())  # another seed differs
