"""Exact-number and property tests of world/kinematics.py (paper eq. (2)-(4))."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from vtpc.world.kinematics import sinc, step, wheel_to_body, wrap_angle

L = 0.33  # Pioneer 3-DX wheel separation [m]


def test_wheel_to_body_values() -> None:
    v, omega = wheel_to_body(np.array([1.0, 0.5, -0.2]), np.array([1.0, 0.1, 0.2]), L)
    np.testing.assert_allclose(v, [1.0, 0.3, 0.0], atol=1e-12)  # (1+1)/2, (0.5+0.1)/2, 0
    # 0/0.33, 0.4/0.33 = 1.2121..., -0.4/0.33 = -1.2121...
    np.testing.assert_allclose(omega, [0.0, 1.2121212121212122, -1.2121212121212122], atol=1e-12)


def test_wheel_to_body_floats_and_per_robot_base() -> None:
    v, omega = wheel_to_body(0.6, 0.0, 0.3)
    assert float(v) == pytest.approx(0.3)  # 0.6 / 2
    assert float(omega) == pytest.approx(2.0)  # 0.6 / 0.3
    _, omega = wheel_to_body(np.array([0.6, 0.6]), np.zeros(2), np.array([0.3, 0.6]))
    np.testing.assert_allclose(omega, [2.0, 1.0])  # 0.6 / 0.3, 0.6 / 0.6


def test_straight_line() -> None:
    new = step(np.array([[0.0, 0.0, 0.0]]), np.array([1.0]), np.array([1.0]), L, 2.0)
    np.testing.assert_allclose(new, [[2.0, 0.0, 0.0]], atol=1e-12)  # x += 1 m/s * 2 s


def test_straight_line_along_heading() -> None:
    pose = np.array([[1.0, 2.0, math.pi / 3]])
    new = step(pose, np.array([0.5]), np.array([0.5]), L, 4.0)
    # 2 m along 60 deg: x += 2 cos 60 = 1, y += 2 sin 60 = 1.7320508...
    np.testing.assert_allclose(new, [[2.0, 2.0 + math.sqrt(3.0), math.pi / 3]], atol=1e-12)


def test_pure_rotation() -> None:
    w = L * math.pi / 4  # vR = -vL = 0.33 pi/4 => v = 0, omega = 2 (0.33 pi/4) / 0.33 = pi/2
    new = step(np.array([[1.0, -1.0, 0.0]]), np.array([w]), np.array([-w]), L, 1.0)
    np.testing.assert_allclose(new, [[1.0, -1.0, math.pi / 2]], atol=1e-12)  # turned 90 deg


def test_quarter_circle() -> None:
    # radius R = v / omega = 1 m with v = 1 m/s, omega = 1 rad/s:
    # vR = v + omega L / 2 = 1.165, vL = v - omega L / 2 = 0.835; a quarter turn takes pi/2 s.
    new = step(np.zeros((1, 3)), np.array([1.165]), np.array([0.835]), L, math.pi / 2)
    # (R sin(pi/2), R (1 - cos(pi/2)), pi/2) = (1, 1, pi/2)
    np.testing.assert_allclose(new, [[1.0, 1.0, math.pi / 2]], atol=1e-12)


def test_clockwise_quarter_circle() -> None:
    new = step(np.zeros((1, 3)), np.array([0.835]), np.array([1.165]), L, math.pi / 2)
    np.testing.assert_allclose(new, [[1.0, -1.0, -math.pi / 2]], atol=1e-12)  # mirror image


def test_half_circle_wraps_theta() -> None:
    # L = 0.5, vR = 1.25, vL = 0.75: v = 1 m/s, omega = 0.5 / 0.5 = 1 rad/s, both exact in
    # binary; after pi s theta = pi, which wraps to -pi, at (0, 2R) = (0, 2).
    new = step(np.zeros((1, 3)), np.array([1.25]), np.array([0.75]), 0.5, math.pi)
    np.testing.assert_allclose(new[0, :2], [0.0, 2.0], atol=1e-12)
    assert new[0, 2] == -math.pi


def test_vectorised_robots_and_bases() -> None:
    poses = np.array([[0.0, 0.0, 0.0], [5.0, 5.0, math.pi / 2]])
    new = step(poses, np.array([1.0, 0.1]), np.array([1.0, -0.1]), np.array([0.33, 0.2]), 1.0)
    # robot 0: straight 1 m; robot 1: v = 0, omega = 0.2 / 0.2 = 1 rad/s in place
    np.testing.assert_allclose(new, [[1.0, 0.0, 0.0], [5.0, 5.0, math.pi / 2 + 1.0]], atol=1e-12)


def test_inputs_not_mutated() -> None:
    poses = np.array([[0.0, 0.0, 3.0]])
    vr, vl = np.array([1.0]), np.array([0.5])
    before = (poses.copy(), vr.copy(), vl.copy())
    step(poses, vr, vl, L, 0.5)
    for a, b in zip((poses, vr, vl), before, strict=True):
        np.testing.assert_array_equal(a, b)


def test_tiny_omega_is_the_straight_line_limit() -> None:
    # omega = 1e-15 / 0.33: no division blow-up, matches the straight line to rounding.
    new = step(np.zeros((1, 3)), np.array([1.0 + 1e-15]), np.array([1.0]), L, 2.0)
    np.testing.assert_allclose(new, [[2.0, 0.0, 0.0]], atol=1e-12)
    assert np.all(np.isfinite(new))


def test_wrap_angle_range() -> None:
    out = wrap_angle(np.array([math.pi, -math.pi, 3 * math.pi, -1e-300, 2 * math.pi, 4.0]))
    # pi -> -pi, 3 pi -> -pi, 2 pi -> 0, 4 -> 4 - 2 pi = -2.2831853...
    expected = [-math.pi, -math.pi, -math.pi, 0.0, 0.0, 4.0 - 2 * math.pi]
    np.testing.assert_allclose(out, expected, atol=1e-12)
    # just below -pi: np.mod rounds up to 2 pi here; the result must still be < pi
    edge = wrap_angle(np.nextafter(-math.pi, -np.inf))
    assert -math.pi <= edge < math.pi


def test_bad_pose_shape() -> None:
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        step(np.zeros(3), np.zeros(1), np.zeros(1), L, 0.1)


finite = st.floats(-50.0, 50.0, allow_nan=False)
angle = st.floats(-10.0, 10.0, allow_nan=False)
speed = st.floats(-1.2, 1.2, allow_nan=False)


def poses_and_speeds(n: int) -> st.SearchStrategy[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    return st.tuples(
        hnp.arrays(np.float64, (n, 3), elements=finite),
        hnp.arrays(np.float64, (n,), elements=speed),
        hnp.arrays(np.float64, (n,), elements=speed),
    )


@settings(database=None, max_examples=200)
@given(poses=hnp.arrays(np.float64, st.tuples(st.integers(0, 8), st.just(3)), elements=finite))
def test_zero_speed_keeps_pose(poses: np.ndarray) -> None:
    n = poses.shape[0]
    new = step(poses, np.zeros(n), np.zeros(n), L, 0.05)
    np.testing.assert_allclose(new[:, :2], poses[:, :2], atol=0.0)
    np.testing.assert_allclose(np.cos(new[:, 2]), np.cos(poses[:, 2]), atol=1e-12)
    np.testing.assert_allclose(np.sin(new[:, 2]), np.sin(poses[:, 2]), atol=1e-12)


@settings(database=None, max_examples=200)
@given(data=poses_and_speeds(6), dt=st.floats(0.0, 5.0), base=st.floats(0.1, 1.0))
def test_theta_always_wrapped(
    data: tuple[np.ndarray, np.ndarray, np.ndarray], dt: float, base: float
) -> None:
    poses, vr, vl = data
    poses[:, 2] *= 1000.0  # any heading, also far outside [-pi, pi)
    theta = step(poses, vr, vl, base, dt)[:, 2]
    assert np.all(theta >= -math.pi)
    assert np.all(theta < math.pi)


@settings(database=None, max_examples=300)
@given(data=poses_and_speeds(6), dt=st.floats(0.0, 2.0), base=st.floats(0.1, 1.0))
def test_two_half_steps_equal_one_step(
    data: tuple[np.ndarray, np.ndarray, np.ndarray], dt: float, base: float
) -> None:
    poses, vr, vl = data
    whole = step(poses, vr, vl, base, dt)
    halves = step(step(poses, vr, vl, base, dt / 2), vr, vl, base, dt / 2)
    np.testing.assert_allclose(halves[:, :2], whole[:, :2], rtol=0.0, atol=1e-9)
    dtheta = wrap_angle(halves[:, 2] - whole[:, 2])  # +pi and -pi are the same heading
    np.testing.assert_allclose(dtheta, 0.0, atol=1e-9)


def test_sinc_is_numpys_bit_for_bit() -> None:
    x = np.array([0.0, -0.0, 1e-300, -1e-12, 0.25, -0.5, 1.0, 3.5, 1e6, np.nan, np.inf])
    with np.errstate(invalid="ignore"):
        np.testing.assert_array_equal(sinc(x).view(np.int64), np.sinc(x).view(np.int64))
