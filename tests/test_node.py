"""Node logic without a transport (dora's MockNode idea): scripted scans in, commands out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vtpc.agents.loop import AgentCore
from vtpc.protocol import auth
from vtpc.protocol import messages as msg
from vtpc.protocol.types import Point, Pose
from vtpc.world.sonar import P3DX_SONAR

KEY = bytes(range(32))  # the binding key the world would send in the task reply
MAC = auth.BindingMac(KEY, "default", 0)


def _scan(
    tick: int, t: float, pose: Pose, ranges: list[float], mac: auth.BindingMac = MAC
) -> msg.Scan:
    """A scan as the world sends it: tagged under robot 0's binding key."""
    return mac.sign_scan(tick, t, pose, ranges)


def _task(goal: Point = (5.0, 0.0), planner: str = "vtpc") -> msg.Task:
    return msg.Task(
        robot=0,
        start=(0.0, 0.0, 0.0),
        goal=goal,
        radius=0.25,
        wheel_base=0.33,
        max_wheel_speed=0.5,
        sonar_poses=[(x, y, h) for x, y, h in P3DX_SONAR.tolist()],
        sonar_range=4.0,
        dt=0.05,
        goal_tolerance=0.01,
        scenario="t",
        planner=planner,
        binding_key=KEY,
    )


def test_free_space_drives_straight_at_full_speed() -> None:
    core = AgentCore(_task())
    out = core.on_scan(_scan(0, 0.0, (0.0, 0.0, 0.0), [4.0] * 16))
    assert out is not None
    cmd, trace = out
    assert cmd.tick == 0 and trace is not None
    # goal dead ahead, no echo: Δθ = 0 and R = 0.6 m (BG): both wheels at max speed
    assert cmd.v_right == pytest.approx(0.5) and cmd.v_left == pytest.approx(0.5)
    # the way-point sits 0.6 m (the lookahead) along +x
    assert cmd.waypoint == pytest.approx((0.6, 0.0))
    assert trace.points == [] and trace.f_rep == (0.0, 0.0)
    assert cmd.compute_s > 0
    assert MAC.check_command(cmd)  # tagged under the binding key, as the world checks it


def test_no_trace_builds_none_and_commands_the_same() -> None:
    scan = _scan(0, 0.0, (0.0, 0.0, 0.0), [4.0] * 16)
    with_trace = AgentCore(_task()).on_scan(scan)
    without = AgentCore(_task(), trace=False).on_scan(scan)
    unwatched = AgentCore(_task()).on_scan(scan, want_trace=False)  # nobody subscribes
    assert with_trace is not None and without is not None and unwatched is not None
    assert without[1] is None and unwatched[1] is None and with_trace[1] is not None
    assert unwatched[0].waypoint == with_trace[0].waypoint
    assert (unwatched[0].v_right, unwatched[0].v_left) == (
        with_trace[0].v_right,
        with_trace[0].v_left,
    )
    assert (without[0].v_right, without[0].v_left, without[0].waypoint) == (
        with_trace[0].v_right,
        with_trace[0].v_left,
        with_trace[0].waypoint,
    )


def test_goal_to_the_left_turns_left() -> None:
    core = AgentCore(_task(goal=(0.0, 5.0)))
    cmd, _ = core.on_scan(_scan(0, 0.0, (0.0, 0.0, 0.0), [4.0] * 16)) or (None, None)
    assert cmd is not None and cmd.v_right > cmd.v_left  # counter-clockwise turn


def test_repeated_stale_foreign_and_malformed_scans() -> None:
    core = AgentCore(_task())
    first = core.on_scan(_scan(3, 0.15, (0.0, 0.0, 0.0), [4.0] * 16))
    assert first is not None
    # the world re-sends a scan whose command it did not get: the same command, not recomputed
    again = core.on_scan(_scan(3, 0.15, (0.0, 0.0, 0.0), [4.0] * 16))
    assert again is not None and again[0] is first[0] and again[1] is None
    # a scan without the world's tag is ignored: untagged, tagged under another binding's
    # key, or a tagged one with a range altered
    assert core.on_scan(msg.Scan(4, 0.2, (0.0, 0.0, 0.0), [4.0] * 16)) is None
    other = auth.BindingMac(bytes(32), "default", 0)
    assert core.on_scan(_scan(4, 0.2, (0.0, 0.0, 0.0), [4.0] * 16, other)) is None
    good = _scan(4, 0.2, (0.0, 0.0, 0.0), [4.0] * 16)
    ranges = [*good.ranges[:3], 0.3, *good.ranges[4:]]
    assert core.on_scan(msg.Scan(good.tick, good.t, good.pose, ranges, good.mac)) is None
    assert core.bad_macs == 3
    assert core.on_scan(_scan(2, 0.10, (0.0, 0.0, 0.0), [4.0] * 16)) is None  # stale
    assert core.on_scan(_scan(4, 0.2, (0.0, 0.0, 0.0), [4.0] * 15)) is None  # 15 ranges
    assert core.on_scan(_scan(5, 0.25, (math.nan, 0.0, 0.0), [4.0] * 16)) is None


def test_an_echo_ahead_pushes_the_waypoint_away() -> None:
    core = AgentCore(_task())
    ranges = [4.0] * 16
    ranges[4] = 0.5  # sonar 4 (heading -10°, right of the nose) sees something close
    cmd, trace = core.on_scan(_scan(0, 0.0, (0.0, 0.0, 0.0), ranges)) or (None, None)
    assert cmd is not None and trace is not None
    assert trace.relevant == [True]
    assert cmd.waypoint[1] > 0  # pushed to the left, away from the echo on the right
    assert np.hypot(*cmd.waypoint) == pytest.approx(0.6)


def test_unknown_planner_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match=r"known planners: .*vtpc"):
        AgentCore(_task(planner="nope"))


def test_world_clamps_wheel_speeds_and_ignores_nan() -> None:
    from vtpc.world.scenario import loads
    from vtpc.world.sim import World

    def world() -> World:
        return World(
            loads(
                'name = "t"\nbounds = [0.0, 0.0, 10.0, 10.0]\n[[robots]]\nid = 0\n'
                "start = [5.0, 5.0, 0.0]\ngoal = [9.0, 5.0]\nmax_wheel_speed = 0.5\n"
                # the clamp alone, without the acceleration limit (tests/test_dynamics.py)
                'dynamics = "kinematic"\n'
            )
        )

    w = world()
    w.step(np.array([1e9]), np.array([1e9]))
    # clamped to 0.5 m/s on both wheels: straight 0.5 m/s * 0.05 s = 0.025 m
    assert w.poses[0, 0] == pytest.approx(5.025) and w.poses[0, 1] == pytest.approx(5.0)
    w.step(np.array([math.nan]), np.array([0.5]))
    # NaN reads as 0: vR = 0, vL = 0.5 -> v = 0.25 m/s, a clockwise arc (theta decreases)
    assert w.poses[0, 2] < 0
    # exactly the pose of the same two steps commanded (0.5, 0.5) then (0, 0.5)
    ref = world()
    ref.step(np.array([0.5]), np.array([0.5]))
    ref.step(np.array([0.0]), np.array([0.5]))
    np.testing.assert_array_equal(w.poses, ref.poses)
    assert ref.poses[0, 0] > 5.025  # and the second step did move the reference forward
