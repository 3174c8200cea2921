"""VTPC planner of §IV (agents/vtpc.py): echoes, the two circles, eqs. (6)-(9), Algorithm 1."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from vtpc.agents.vtpc import (
    PlanResult,
    VtpcParams,
    attractive,
    echo_points,
    plan,
    relevant_mask,
    repulsive,
)
from vtpc.protocol.types import Point, Pose, RepulsionMode

MAX_RANGE = 4.0  # [m]
ORIGIN = np.array([0.0, 0.0])


def test_defaults() -> None:
    p = VtpcParams()
    assert (p.perception_radius, p.k_attr, p.lookahead, p.mode) == (4.0, 5.0, 0.6, "sum")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"perception_radius": 0.0}, "perception_radius must be > 0 m"),
        ({"k_attr": -1.0}, "k_attr must be > 0"),
        ({"lookahead": 0.0}, "lookahead must be > 0 m"),
        ({"mode": "mean"}, "mode must be 'sum' or 'closest', got 'mean'"),
    ],
)
def test_params_are_validated(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        VtpcParams(**kwargs)  # type: ignore[arg-type]  # values are deliberately wrong


# -- echo points -----------------------------------------------------------------------------


def test_echo_points_world_frame() -> None:
    pose = np.array([1.0, 2.0, math.pi / 2])
    sonars = np.array(
        [
            [0.1, 0.0, 0.0],  # front, looking ahead
            [0.0, 0.1, math.pi / 2],  # left side, looking left
            [-0.1, 0.0, math.pi],  # rear, looking back
        ]
    )
    ranges = np.array([1.0, MAX_RANGE, 0.5])
    before = (pose.copy(), sonars.copy(), ranges.copy())
    points = echo_points(pose, ranges, sonars, MAX_RANGE)
    # Front sonar: body (0.1, 0) turned by π/2 -> (0, 0.1), at (1, 2.1), beam along +y:
    # echo at (1, 2.1 + 1.0) = (1, 3.1). Left sonar reads max_range: no echo.
    # Rear sonar: body (-0.1, 0) -> (0, -0.1), at (1, 1.9), beam along -y: (1, 1.9 - 0.5).
    assert points.shape == (2, 2)
    assert points == pytest.approx(np.array([[1.0, 3.1], [1.0, 1.4]]), abs=1e-12)
    for a, b in zip((pose, sonars, ranges), before, strict=True):
        assert np.array_equal(a, b)


def test_echo_points_none() -> None:
    sonars = np.zeros((16, 3))
    points = echo_points((0.0, 0.0, 0.0), np.full(16, MAX_RANGE), sonars, MAX_RANGE)
    assert points.shape == (0, 2)
    nan_ranges = np.full(16, math.nan)  # a broken reading is not an echo
    assert echo_points((0.0, 0.0, 0.0), nan_ranges, sonars, MAX_RANGE).shape == (0, 2)


# -- the two circles -------------------------------------------------------------------------


def test_relevant_mask_target_and_perception_circles() -> None:
    # Robot at the origin, target (2, 0): the target circle is centred (1, 0), radius 1.
    target = np.array([2.0, 0.0])
    points = np.array(
        [
            [1.0, 1.0],  # on the target circle: (1, 1)·(-1, 1) = -1 + 1 = 0 -> in
            [1.0, 0.5],  # inside: (1, 0.5)·(-1, 0.5) = -1 + 0.25 = -0.75 -> in
            [1.0, 1.5],  # outside: (1, 1.5)·(-1, 1.5) = -1 + 2.25 = 1.25 -> out
            [-0.5, 0.0],  # behind the robot: (-0.5, 0)·(-2.5, 0) = 1.25 -> out
            [2.5, 0.0],  # beyond the target: (2.5, 0)·(0.5, 0) = 1.25 -> out
        ]
    )
    before = points.copy()
    mask = relevant_mask(points, ORIGIN, target, 4.0)
    assert mask.tolist() == [True, True, False, False, False]
    assert np.array_equal(points, before)


def test_relevant_mask_perception_radius() -> None:
    # Target (10, 0): the target circle reaches 10 m, Rf = 4 m cuts it.
    target = np.array([10.0, 0.0])
    points = np.array([[3.0, 0.0], [4.0, 0.0], [5.0, 0.0], [3.0, 2.0]])
    # |x| = 3 in; 4 on the rim, in; 5 > 4 out although inside the target circle
    # ((5, 0)·(-5, 0) = -25); |(3, 2)| = sqrt(13) = 3.61 in.
    assert relevant_mask(points, ORIGIN, target, 4.0).tolist() == [True, True, False, True]


def test_relevant_mask_empty() -> None:
    assert relevant_mask(np.zeros((0, 2)), ORIGIN, (1.0, 0.0), 4.0).shape == (0,)


# -- forces, eqs. (6)-(9) --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("target", "expected"),
    [
        # Ra = |(0.3, 0.4)| = 0.5 < 1 m: Fa = k·Ra = 5 · 0.5 = 2.5 along (0.6, 0.8).
        ((0.3, 0.4), (1.5, 2.0)),
        # Ra = |(1.8, 2.4)| = 3 >= 1 m: Fa = Ra = 3 along (0.6, 0.8).
        ((1.8, 2.4), (1.8, 2.4)),
        # Ra = 1 exactly: the "> 1 m" branch, Fa = 1.
        ((0.6, 0.8), (0.6, 0.8)),
        # On the target: no direction, zero.
        ((0.0, 0.0), (0.0, 0.0)),
    ],
)
def test_attractive_eq7(target: tuple[float, float], expected: tuple[float, float]) -> None:
    f = attractive(ORIGIN, np.array(target))
    assert f == pytest.approx(expected, abs=1e-12)
    assert np.linalg.norm(f) == pytest.approx(np.linalg.norm(expected), abs=1e-12)


def test_attractive_gain() -> None:
    # Ra = 0.5, k = 2: 2 · 0.5 = 1 along +x.
    assert attractive(ORIGIN, (0.5, 0.0), k=2.0) == pytest.approx((1.0, 0.0), abs=1e-12)


def test_repulsive_eq8_single_point() -> None:
    # Rob = 2 m: 1 / 2² = 0.25, from the point (2, 0) to the robot: -x.
    f = repulsive(np.array([[2.0, 0.0]]), ORIGIN)
    assert f == pytest.approx((-0.25, 0.0), abs=1e-12)


def test_repulsive_sum_and_closest() -> None:
    points = np.array([[2.0, 0.0], [0.0, -1.0]])
    before = points.copy()
    # (2, 0): 0.25 along -x; (0, -1): 1 / 1² = 1 along +y; summed: (-0.25, 1).
    assert repulsive(points, ORIGIN, "sum") == pytest.approx((-0.25, 1.0), abs=1e-12)
    # Closest only: Rob = 1 beats Rob = 2 -> (0, 1).
    assert repulsive(points, ORIGIN, "closest") == pytest.approx((0.0, 1.0), abs=1e-12)
    assert np.array_equal(points, before)


def test_repulsive_off_origin() -> None:
    # Robot (1, 1), point (1, 1.5): Rob = 0.5, 1 / 0.25 = 4 along -y.
    f = repulsive(np.array([[1.0, 1.5]]), np.array([1.0, 1.0]))
    assert f == pytest.approx((0.0, -4.0), abs=1e-12)


def test_repulsive_degenerate() -> None:
    assert repulsive(np.zeros((0, 2)), ORIGIN).tolist() == [0.0, 0.0]
    # A point at the robot centre has no direction: ignored, the other still counts.
    f = repulsive(np.array([[0.0, 0.0], [2.0, 0.0]]), ORIGIN, "closest")
    assert f == pytest.approx((-0.25, 0.0), abs=1e-12)
    with pytest.raises(ValueError, match="mode must be 'sum' or 'closest', got 'mean'"):
        repulsive(np.array([[2.0, 0.0]]), ORIGIN, "mean")  # type: ignore[arg-type]  # bad mode


# -- plan: Algorithm 1 -----------------------------------------------------------------------

# Robot at the origin facing +x, three sonars at the centre: two echoes ahead and one behind.
POSE = np.array([0.0, 0.0, 0.0])
GOAL = np.array([2.1, 0.0])
SONARS = np.array([[0.0, 0.0, math.atan2(0.8, 0.6)], [0.0, 0.0, 0.0], [0.0, 0.0, math.pi]])
RANGES = np.array([1.0, 2.0, 1.0])  # echoes at (0.6, 0.8), (2, 0), (-1, 0)


def test_plan_closest_mode_exact() -> None:
    params = VtpcParams(mode="closest")
    before = (POSE.copy(), GOAL.copy(), RANGES.copy(), SONARS.copy())
    result = plan(POSE, GOAL, RANGES, SONARS, MAX_RANGE, params)
    assert isinstance(result, PlanResult)
    expected_points = np.array([[0.6, 0.8], [2.0, 0.0], [-1.0, 0.0]])
    assert result.points == pytest.approx(expected_points, abs=1e-12)
    # (0.6, 0.8)·(-1.5, 0.8) = -0.9 + 0.64 = -0.26 in; (2, 0)·(-0.1, 0) = -0.2 in;
    # (-1, 0) is behind the robot: (-1, 0)·(-3.1, 0) = 3.1 out.
    assert result.relevant.tolist() == [True, True, False]
    # Ra = 2.1 >= 1: Fa = (2.1, 0). Closest relevant echo (0.6, 0.8), Rob = 1: Fr = (-0.6, -0.8).
    assert result.f_att == pytest.approx((2.1, 0.0), abs=1e-12)
    assert result.f_rep == pytest.approx((-0.6, -0.8), abs=1e-12)
    # F = (1.5, -0.8), |F| = sqrt(2.25 + 0.64) = 1.7; way-point 0.6 m along F:
    # 0.6 · (1.5, -0.8) / 1.7 = (0.9, -0.48) / 1.7.
    assert result.f_total == pytest.approx((1.5, -0.8), abs=1e-12)
    assert result.waypoint == pytest.approx((0.9 / 1.7, -0.48 / 1.7), abs=1e-12)
    for a, b in zip((POSE, GOAL, RANGES, SONARS), before, strict=True):
        assert np.array_equal(a, b)


def test_plan_sum_mode_exact() -> None:
    result = plan(POSE, GOAL, RANGES, SONARS, MAX_RANGE)
    # Both relevant echoes: (-0.6, -0.8) + (2, 0) -> robot at Rob = 2: 0.25 · (-1, 0).
    assert result.f_rep == pytest.approx((-0.85, -0.8), abs=1e-12)
    # F = (2.1 - 0.85, -0.8) = (1.25, -0.8); |F| = sqrt(1.5625 + 0.64) = sqrt(2.2025) = 1.4841.
    norm = math.sqrt(2.2025)
    assert result.waypoint == pytest.approx((0.6 * 1.25 / norm, -0.6 * 0.8 / norm), abs=1e-12)


def test_plan_free_space_far_goal() -> None:
    # No echo, goal (3, 4) at Ra = 5 m: 0.6 m towards it, (0.6, 0.8) · 0.6.
    result = plan(POSE, (3.0, 4.0), np.full(3, MAX_RANGE), SONARS, MAX_RANGE)
    assert result.points.shape == (0, 2) and result.relevant.shape == (0,)
    assert result.f_rep.tolist() == [0.0, 0.0]
    assert result.waypoint == pytest.approx((0.36, 0.48), abs=1e-12)


def test_plan_free_space_near_goal_is_the_goal() -> None:
    # Ra = 0.5 <= lookahead 0.6 and nothing relevant: exactly the goal.
    goal = np.array([0.3, 0.4])
    result = plan(POSE, goal, np.full(3, MAX_RANGE), SONARS, MAX_RANGE)
    assert result.waypoint.tolist() == [0.3, 0.4]
    assert result.waypoint is not goal
    # An irrelevant echo (behind) changes nothing.
    behind = plan(POSE, goal, np.array([MAX_RANGE, MAX_RANGE, 1.0]), SONARS, MAX_RANGE)
    assert behind.relevant.tolist() == [False]
    assert behind.waypoint.tolist() == [0.3, 0.4]


def test_plan_near_goal_with_relevant_echo_steps_at_most_ra() -> None:
    # Goal (0.5, 0), echo (0.25, 0) between: Fa = 5 · 0.5 = 2.5, Fr = 1 / 0.25² = 16 along -x:
    # F = (-13.5, 0); the step is min(0.6, Ra = 0.5) = 0.5 along F -> (-0.5, 0).
    result = plan(POSE, (0.5, 0.0), np.array([MAX_RANGE, 0.25, MAX_RANGE]), SONARS, MAX_RANGE)
    assert result.f_total == pytest.approx((-13.5, 0.0), abs=1e-12)
    assert result.waypoint == pytest.approx((-0.5, 0.0), abs=1e-12)


def test_plan_at_goal() -> None:
    result = plan((1.0, 2.0, 0.3), (1.0, 2.0), np.full(3, MAX_RANGE), SONARS, MAX_RANGE)
    assert result.waypoint.tolist() == [1.0, 2.0]
    assert result.f_att.tolist() == [0.0, 0.0]


def test_plan_balanced_forces_step_sideways() -> None:
    # Goal (1, 0), an echo on it: Fa = Ra = 1 along +x (Ra = 1, eq. 7's second branch),
    # Fr = 1 / 1² along -x: F = 0. The way-point is Fa turned 90° left, 0.6 m: (0, 0.6).
    result = plan(POSE, (1.0, 0.0), np.array([MAX_RANGE, 1.0, MAX_RANGE]), SONARS, MAX_RANGE)
    assert result.relevant.tolist() == [True]
    assert result.f_total.tolist() == [0.0, 0.0]
    assert result.waypoint == pytest.approx((0.0, 0.6), abs=1e-12)


@given(
    pose=hnp.arrays(np.float64, 3, elements=st.floats(-50.0, 50.0)),
    goal=hnp.arrays(np.float64, 2, elements=st.floats(-50.0, 50.0)),
    ranges=hnp.arrays(np.float64, 16, elements=st.floats(0.05, MAX_RANGE)),
    mode=st.sampled_from(["sum", "closest"]),
)
def test_plan_invariants(
    pose: np.ndarray, goal: np.ndarray, ranges: np.ndarray, mode: RepulsionMode
) -> None:
    deg = np.radians([90, 50, 30, 10, -10, -30, -50, -90, -90, -130, -150, -170, 170, 150, 130, 90])
    sonars = np.column_stack([0.2 * np.cos(deg), 0.2 * np.sin(deg), deg])
    params = VtpcParams(mode=mode)
    result = plan(pose, goal, ranges, sonars, MAX_RANGE, params)
    assert np.all(np.isfinite(result.waypoint))
    step = float(np.linalg.norm(result.waypoint - pose[:2]))
    ra = float(np.linalg.norm(goal - pose[:2]))
    assert step <= min(params.lookahead, ra) + 1e-9
    assert result.points.shape == (int((ranges < MAX_RANGE).sum()), 2)
    assert result.relevant.shape == (result.points.shape[0],)
    assert result.f_total == pytest.approx(result.f_att + result.f_rep, abs=1e-9)


@given(
    st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-4, 4)),
    st.tuples(st.floats(-10, 10), st.floats(-10, 10)),
    st.lists(st.floats(0.05, 4.0), min_size=16, max_size=16),
    st.sampled_from(["sum", "closest"]),
)
def test_plan_equals_the_vectorised_reference(
    pose: Pose, goal: Point, ranges: list[float], mode: RepulsionMode
) -> None:
    # plan() is a scalar loop for speed; the vectorised functions are the reference
    from vtpc.world.sonar import P3DX_SONAR

    params = VtpcParams(mode=mode)
    res = plan(pose, goal, ranges, P3DX_SONAR, 4.0, params)
    pts = echo_points(pose, ranges, P3DX_SONAR, 4.0)
    rel = relevant_mask(pts, pose[:2], goal, params.perception_radius)
    np.testing.assert_allclose(res.points, pts, atol=1e-12)
    assert res.relevant.tolist() == rel.tolist()
    np.testing.assert_allclose(res.f_att, attractive(pose[:2], goal, 5.0), atol=1e-12)
    np.testing.assert_allclose(res.f_rep, repulsive(pts[rel], pose[:2], mode), atol=1e-9)
