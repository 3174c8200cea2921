"""The P3-DX acceleration limits (world/kinematics.py ``limit_acceleration``, applied by
world/sim.py) and the paper's pure kinematics, kept bit for bit where a scenario asks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vtpc.world import kinematics
from vtpc.world.kinematics import limit_acceleration
from vtpc.world.scenario import loads
from vtpc.world.sim import World

DT = 0.05  # [s] every built-in scenario's tick
L = 0.33  # [m] P3-DX wheel separation

OPEN = """
name = "open"
bounds = [0.0, 0.0, 40.0, 40.0]
[robot]
{robot}
[[robots]]
id = 0
start = [5.0, 20.0, 0.0]
goal = [35.0, 20.0]
"""


def world(robot: str = "") -> World:
    return World(loads(OPEN.format(robot=robot)))


def drive(w: World, vr: float, vl: float, ticks: int) -> float:
    """Command (vr, vl) [m/s] for ``ticks``; returns the distance driven [m]."""
    start = w.poses[0, :2].copy()
    for _ in range(ticks):
        w.step(np.array([vr]), np.array([vl]))
    return float(np.hypot(*(w.poses[0, :2] - start)))


def test_defaults_are_mobilesims_p3dx() -> None:
    w = world()
    assert not w.kinematic[0]
    assert (w.max_accel[0], w.max_decel[0], w.max_rot_accel[0]) == (0.3, 0.6, 1.74)
    assert w.vmax[0] == 0.5  # [m/s] the paper's, now the default


def test_from_rest_full_command_reaches_0p3_after_one_second() -> None:
    w = world()
    dist = drive(w, 0.5, 0.5, 20)
    assert float(w.v[0]) == pytest.approx(0.3, abs=1e-12)  # 0.3 m/s^2 x 1 s
    # the speed reached each tick is held over it: 0.05 s x 0.015 m/s x (1 + ... + 20)
    assert dist == pytest.approx(DT * 0.015 * 210, abs=1e-12)  # 0.1575 m
    drive(w, 0.5, 0.5, 14)  # 34 x 0.015 = 0.51 >= 0.5: full speed at tick 34
    assert float(w.v[0]) == 0.5  # and exactly the command, no overshoot


def test_braking_from_0p5_takes_0p5_over_0p6_seconds() -> None:
    w = world()
    w.v[:] = 0.5  # at full speed (what the last tick applied)
    dist = drive(w, 0.0, 0.0, 16)
    assert float(w.v[0]) == pytest.approx(0.5 - 16 * 0.03, abs=1e-12)  # 0.02 m/s left
    drive(w, 0.0, 0.0, 1)
    assert float(w.v[0]) == 0.0  # stopped in the 17th tick: 0.5 / 0.6 = 0.833 s < 0.85 s
    # 0.05 s x (0.47 + 0.44 + ... + 0.02) = 0.05 (16 x 0.5 - 0.03 x 136) = 0.196 m
    assert dist == pytest.approx(DT * (16 * 0.5 - 0.03 * 136), abs=1e-12)


def test_braking_through_zero_speeds_up_backwards_for_the_rest_of_the_tick() -> None:
    v, _ = limit_acceleration(
        np.array([0.01]), np.zeros(1), np.array([-0.5]), np.zeros(1), DT, 0.3, 0.6, 1.74
    )
    # 0.01 / 0.6 = 1/60 s to stop, then 0.3 m/s^2 for 0.05 - 1/60 = 1/30 s: -0.01 m/s
    assert float(v[0]) == pytest.approx(-0.3 * (DT - 0.01 / 0.6), abs=1e-15)
    v, _ = limit_acceleration(
        np.array([-0.5]), np.zeros(1), np.array([0.2]), np.zeros(1), DT, 0.3, 0.6, 1.74
    )
    assert float(v[0]) == pytest.approx(-0.5 + 0.03, abs=1e-15)  # braking backwards: 0.6


def test_rotational_limit() -> None:
    w = world()
    drive(w, 0.5, -0.5, 20)  # spin on the spot: omega commanded 1 / 0.33 = 3.03 rad/s
    assert float(w.v[0]) == pytest.approx(0.0, abs=1e-15)
    assert float(w.omega[0]) == pytest.approx(1.74, abs=1e-12)  # 1.74 rad/s^2 x 1 s
    # the heading turned 0.05 x 0.087 x (1 + ... + 20) = 0.91350 rad
    assert float(w.poses[0, 2]) == pytest.approx(DT * 0.087 * 210, abs=1e-12)
    drive(w, 0.5, -0.5, 15)  # 35 x 0.087 = 3.045 >= 3.0303: at the command
    assert float(w.omega[0]) == pytest.approx(1.0 / L, abs=1e-12)


def test_kinematic_dynamics_is_todays_arithmetic() -> None:
    w = world('dynamics = "kinematic"')
    rng = np.random.default_rng(4)
    for _ in range(50):
        vr, vl = rng.uniform(-0.8, 0.8, (2, 1))  # beyond the 0.5 m/s limit too
        before = w.poses.copy()
        w.step(vr, vl)
        cr, cl = np.clip(vr, -0.5, 0.5), np.clip(vl, -0.5, 0.5)
        np.testing.assert_array_equal(w.poses, kinematics.step(before, cr, cl, L, DT))
        v, omega = kinematics.wheel_to_body(cr, cl, L)
        np.testing.assert_array_equal(w.v, v)
        np.testing.assert_array_equal(w.omega, omega)


def test_per_robot_dynamics_and_limits() -> None:
    second = "[[robots]]\nid = 1\nstart = [5.0, 10.0, 0.0]\ngoal = [35.0, 10.0]\n"
    text = OPEN.format(robot="max_accel = 0.5") + second + 'dynamics = "kinematic"\n'
    w = World(loads(text))
    for _ in range(2):
        w.step(np.full(2, 0.5), np.full(2, 0.5))
    # robot 0: 0.5 m/s^2 x 0.1 s; robot 1 (kinematic) at the command from the first tick
    np.testing.assert_allclose(w.v, [0.05, 0.5], atol=1e-12)


@settings(database=None, max_examples=200, deadline=None)
@given(
    commands=st.lists(
        st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)), min_size=1, max_size=60
    ),
)
def test_limits_hold_under_any_commands(commands: list[tuple[float, float]]) -> None:
    """Wheel speeds never exceed the maximum; v and omega change by at most their limits
    per tick, except when a wheel saturates (then the wheel limit wins)."""
    w = world()
    for vr, vl in commands:
        v0, w0 = float(w.v[0]), float(w.omega[0])
        w.step(np.array([vr]), np.array([vl]))
        wr, wl = kinematics.body_to_wheel(w.v, w.omega, L)
        assert max(abs(float(wr[0])), abs(float(wl[0]))) <= 0.5 + 1e-12
        if max(abs(float(wr[0])), abs(float(wl[0]))) < 0.5 - 1e-9:
            assert abs(float(w.v[0]) - v0) <= 0.6 * DT + 1e-12
            assert abs(float(w.omega[0]) - w0) <= 1.74 * DT + 1e-12


@settings(database=None, max_examples=300, deadline=None)
@given(
    v0=st.floats(-1.0, 1.0),
    vc=st.floats(-1.0, 1.0),
    acc=st.floats(0.05, 2.0),
    dec=st.floats(0.05, 2.0),
)
def test_limited_speed_lies_between_the_last_and_the_command(
    v0: float, vc: float, acc: float, dec: float
) -> None:
    v, _ = limit_acceleration(
        np.array([v0]), np.zeros(1), np.array([vc]), np.zeros(1), DT, acc, dec, 1.0
    )
    got = float(v[0])
    assert min(v0, vc) - 1e-15 <= got <= max(v0, vc) + 1e-15  # never past the command
    assert abs(got - v0) <= max(acc, dec) * DT + 1e-12
    if abs(vc - v0) <= min(acc, dec) * DT:
        assert got == vc  # in reach: exactly the command
