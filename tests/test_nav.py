"""The layers of the default stack, `vtpc-nav` (agents/nav/): each tested alone on numbers
worked out by hand, then the composed planner on maps a reactive planner cannot do."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vtpc.agents.nav import avoid, close, freespace, governor, readings, tracks
from vtpc.agents.vtpc import echo_points
from vtpc.world.shapes import StaticMap
from vtpc.world.sonar import P3DX_SONAR

if TYPE_CHECKING:
    from vtpc.agents.nav.route import SonarRoute

# -- governor -------------------------------------------------------------------------------


def test_stop_speed_exact() -> None:
    # v·dt + v²/(2a) = d with dt = 0.05, a = 0.6, d = 0.2:
    # v = a(√(dt² + 2d/a) - dt) = 0.6(√(0.0025 + 0.6667) - 0.05) = 0.6(0.81803 - 0.05) = 0.46082
    v = governor.stop_speed(0.2, 0.6, 0.05)
    assert v == pytest.approx(0.6 * (math.sqrt(0.0025 + 0.4 / 0.6) - 0.05), rel=1e-12)
    assert v * 0.05 + v * v / 1.2 == pytest.approx(0.2, rel=1e-12)
    assert governor.stop_speed(0.0, 0.6, 0.05) == 0.0
    assert governor.stop_speed(-1.0, 0.6, 0.05) == 0.0
    assert governor.stop_speed(0.1, math.inf, 0.05) == pytest.approx(2.0)  # 0.1 m / 0.05 s


def test_free_length_straight_ahead() -> None:
    # robot at the origin facing +x, an echo at (1.02, 0); clearance 0.3: the disc centre
    # may come to 0.72 m, so the first 0.05 m sample nearer than 0.3 to the echo is 0.75 m
    free = governor.free_length((0, 0, 0), 0.5, 0.0, [[1.02, 0.0]], 0.3, 2.0, 0.05)
    assert free == pytest.approx(0.75)
    # an echo 0.4 m to the side is outside a 0.3 m corridor: nothing in the path
    assert governor.free_length((0, 0, 0), 0.5, 0.0, [[1.0, 0.4]], 0.3, 2.0, 0.05) == math.inf
    # reversing looks behind
    assert governor.free_length((0, 0, 0), -0.5, 0.0, [[-1.02, 0.0]], 0.3, 2.0, 0.05) == (
        pytest.approx(0.75)
    )


def test_free_length_follows_a_reversing_arc() -> None:
    """Backing at 0.4 m/s while turning at -0.5 rad/s, the centre runs back round a circle
    of R = 0.8 m on the robot's left, its heading turning -1.25 rad per metre: after s
    metres x = -sin(1.25 s) / 1.25, y = (1 - cos(1.25 s)) / 1.25. An echo on that arc at
    s = 1 m is within the 0.3 m clearance from s = 1 - 2R asin(0.3 / 2R) = 1 - 1.6 x
    asin(0.1875) = 0.698 m on: the 0.70 m sample. An echo 0.5 m ahead of the robot is never
    met. Forward on the mirror arc (0.4 m/s, +0.5 rad/s) the same. The reversing arc had
    come out mirrored ahead of the robot: an echo ahead capped robots backing away from a
    mover at 0.16 m/s (movers and mixed seeds 5700-5899), and one behind went unchecked."""
    back = [[-math.sin(1.25) / 1.25, (1 - math.cos(1.25)) / 1.25]]
    assert governor.free_length((0, 0, 0), -0.4, -0.5, back, 0.3, 2.0, 0.05) == pytest.approx(0.7)
    ahead = [[0.5, 0.0]]
    assert governor.free_length((0, 0, 0), -0.4, -0.5, ahead, 0.3, 2.0, 0.05) == math.inf
    fore = [[math.sin(1.25) / 1.25, (1 - math.cos(1.25)) / 1.25]]
    assert governor.free_length((0, 0, 0), 0.4, 0.5, fore, 0.3, 2.0, 0.05) == pytest.approx(0.7)


def test_a_disc_touching_an_echo_may_move_away_from_it_only() -> None:
    # robot at the origin facing +x, clearance 0.3, an echo 0.28 m away: already inside.
    # Abeam and 0.05 m ahead of the centre (0.05, 0.2755): ahead of a forward move, so going
    # forward is blocked at once (free 0); reversing moves away from it: nothing in the way.
    side = [[0.05, math.sqrt(0.28**2 - 0.05**2)]]
    assert governor.free_length((0, 0, 0), 0.5, 0.0, side, 0.3, 1.0, 0.05) == 0.0
    assert governor.free_length((0, 0, 0), -0.5, 0.0, side, 0.3, 1.0, 0.05) == math.inf
    # the same echo behind the centre: forward moves away, reversing is blocked
    back = [[-0.05, math.sqrt(0.28**2 - 0.05**2)]]
    assert governor.free_length((0, 0, 0), 0.5, 0.0, back, 0.3, 1.0, 0.05) == math.inf
    assert governor.free_length((0, 0, 0), -0.5, 0.0, back, 0.3, 1.0, 0.05) == 0.0
    # moving away on an arc that swings back towards it: blocked from the first sample
    # nearer than 0.28 m (reversing on a 0.25 m radius arc, ω/v = 4 /m, comes round to it)
    swing = governor.free_length((0, 0, 0), -0.5, -2.0, side, 0.3, 3.0, 0.05)
    assert 0.0 < swing < 3.0


def test_govern_caps_only_what_cannot_stop() -> None:
    # an echo 0.5 m ahead of the centre, radius 0.25 + margin 0.05: free 0.2 m (sampled
    # 0.25 m: first sample with the echo inside 0.3 m); full speed 0.5 cannot stop there
    vr, vl = governor.govern((0, 0, 0), 0.5, 0.5, [[0.5, 0.0]], 0.25, 0.33, 0.6, 0.05)
    v = 0.5 * (vr + vl)
    assert 0.0 <= v < 0.5
    # the cap is the stop speed of the free length less the buffer
    free = governor.free_length((0, 0, 0), 0.5, 0.0, [[0.5, 0.0]], 0.3, 1.0, 0.05)
    assert v == pytest.approx(governor.stop_speed(free - 0.02, 0.6, 0.05))
    # nothing near: unchanged, bit for bit
    assert governor.govern((0, 0, 0), 0.5, 0.4, [[5.0, 5.0]], 0.25, 0.33, 0.6, 0.05) == (0.5, 0.4)
    # turning in place is never capped
    assert governor.govern((0, 0, 0), 0.3, -0.3, [[0.3, 0.0]], 0.25, 0.33, 0.6, 0.05) == (
        0.3,
        -0.3,
    )


@settings(max_examples=200, deadline=None)
@given(
    d=st.floats(0.3, 3.0),
    v0=st.floats(0.0, 0.5),
    decel=st.floats(0.2, 2.0),
)
def test_governed_robot_stops_before_a_wall(d: float, v0: float, decel: float) -> None:
    """Invariant: driving straight at a point obstacle at d, with the governor after a
    planner that always asks for full speed and braking limited to `decel`, the disc never
    touches it (centre never nearer than the radius)."""
    dt, radius, vmax = 0.05, 0.25, 0.5
    x, v = 0.0, min(v0, governor.stop_speed(d - radius - 0.07, decel, dt))
    wall = np.array([[d, 0.0]])
    for _ in range(400):
        vr, _vl = governor.govern((x, 0.0, 0.0), vmax, vmax, wall, radius, 0.33, decel, dt)
        v = min(max(vr, v - decel * dt), v + 0.3 * dt)  # the world's acceleration limits
        x += v * dt
        assert d - x > radius - 1e-9
    assert d - x < radius + 0.2  # and it does get close (it is not just standing still)


# -- empty space -----------------------------------------------------------------------------


def _one_beam(heading: float = 0.0) -> np.ndarray:
    return np.array([[0.0, 0.0, heading]])


def test_echo_inside_space_seen_empty_is_moving() -> None:
    es = freespace.EmptySpace(_one_beam(), 4.0, math.radians(30), window=8, every=1)
    assert es.moving((0, 0, 0), [3.0]).tolist() == [False]  # nothing kept yet
    # the same beam now reads 1.5 m: its arc at 1.5 m lies inside the earlier 3 m cone
    assert es.moving((0, 0, 0), [1.5]).tolist() == [True]
    # a reading beyond the earlier one is not in space seen empty
    assert es.moving((0, 0, 0), [3.5]).tolist() == [False]


def test_static_wall_never_moving_while_the_robot_drives_along_it() -> None:
    """A wall at y = 1, the robot driving along y = 0: every echo of it is of the static
    map, and no past reading can have seen through it (each stopped at the wall)."""
    es = freespace.EmptySpace(P3DX_SONAR, 4.0, 0.0)
    from vtpc.world import shapes, sonar

    m = shapes.build_static_map((-5.0, -5.0, 30.0, 5.0), [], [([(-5, 1.0), (30, 1.0)], 0.1)], [])
    for k in range(200):
        pose = np.array([[0.05 * k, 0.0, 0.0]])
        r = sonar.scan(pose, np.array([0.25]), P3DX_SONAR, m, np.zeros((0, 3)), 4.0)[0]
        assert not es.moving(pose[0], r).any()


def test_moving_tests_arc_ends_first_with_the_all_points_answer() -> None:
    """`moving` tests the arcs' two ends first and the points between only on the arcs whose
    ends passed: the answer is the one of testing every arc point against every kept sector
    at once (`seen_empty` on all of them), over random scans that make both answers."""
    rng = np.random.default_rng(5)
    es = freespace.EmptySpace(P3DX_SONAR, 4.0, math.radians(30), window=8, every=1)
    moving = echoes = 0
    for k in range(30):
        pose = np.array([0.02 * k, 0.01 * k, 0.05 * k])
        r = np.minimum(rng.uniform(0.3, 5.0, 16), 4.0)  # 4.0: no echo
        beams = es._beams(pose, r)
        echo = beams[:, 3] < 4.0
        ang = beams[echo, 2:3] + es._arc
        px = beams[echo, 0:1] + beams[echo, 3:4] * np.cos(ang)
        py = beams[echo, 1:2] + beams[echo, 3:4] * np.sin(ang)
        want = np.zeros(16, dtype=bool)
        if k:
            seen = es.seen_empty(np.column_stack([px.ravel(), py.ravel()]))
            want[echo] = seen.reshape(px.shape).all(axis=1)
        assert es.moving(pose, r).tolist() == want.tolist()
        moving, echoes = moving + int(want.sum()), echoes + (int(echo.sum()) if k else 0)
    assert 10 < moving < echoes - 10  # both answers occur


def test_clipped_ranges_are_nan_to_num_then_the_range() -> None:
    r = np.array([1.5, np.nan, np.inf, -np.inf, 7.0, -0.5])
    for nan in (0.0, 4.0):
        want = np.minimum(np.nan_to_num(r, nan=nan), 4.0)
        assert readings.clipped(r, nan, 4.0).tobytes() == want.tobytes()
    # NaN -> 0, +∞ and 7 -> the 4 m range, -∞ -> the lowest float
    assert readings.clipped(r, 0.0, 4.0).tolist() == [
        1.5,
        0.0,
        4.0,
        -1.7976931348623157e308,
        4.0,
        -0.5,
    ]


# -- tracks ----------------------------------------------------------------------------------


def test_tracker_estimates_a_constant_velocity() -> None:
    tr = tracks.EchoTracker(0.05)
    for k in range(60):
        p = np.array([[2.0 - 0.4 * 0.05 * k, 0.0], [2.05 - 0.02 * k, 0.1]])
        live = tr.update(p, (0.0, 0.0))
    assert len(live) == 1
    assert live[0].vel == pytest.approx([-0.4, 0.0], abs=0.02)
    assert live[0].seen == 60


def test_clusters_link_near_points_only() -> None:
    assert tracks.clusters([[0.0, 0.0], [0.2, 0.0], [0.4, 0.0], [2.0, 2.0]], 0.3) == [
        [0, 1, 2],
        [3],
    ]


# -- escapes ---------------------------------------------------------------------------------


def test_a_threat_from_the_side_makes_the_robot_move_out_of_its_path() -> None:
    """A mover 1.2 m to the robot's left comes straight at it at 0.4 m/s while the planner
    asks the robot to stand still: the escape it picks keeps a gap of >= `safe` over the
    horizon in its own roll-out, where standing still would be hit (gap < 0)."""
    t = tracks.Track(0, np.array([0.0, 1.2]), np.array([0.0, -0.4]), np.array([0.0, 1.2]), seen=5)
    danger = avoid.threats([t], (0.0, 0.0))
    assert len(danger) == 1
    vr, vl = avoid.choose(
        (0, 0, 0), 0.0, 0.0, (0.0, 0.0), danger, [], 0.25, 0.33, 0.5, (0.3, 0.6, 1.74)
    )
    assert (vr, vl) != (0.0, 0.0)
    assert abs(0.5 * (vr + vl)) > 0.2  # it drives, forward or back, out of the way


def test_keep_gets_a_mover_alongside_farther_off() -> None:
    """A mover 0.75 m to the robot's left (centre; its disc 0.3 m behind the echo), going
    the robot's way at 0.3 m/s while the robot drives on at 0.3 m/s: the gap stays
    0.75 - 0.25 - 0.3 = 0.2 m >= `safe` all along, so without `keep` the planner's command
    stands. With `keep` = 0.8 m it is nearer than that: the command chosen ends farther from
    the mover after `keep_s` than the planner's would (0.2 m), and meets nothing."""
    mover = np.array([0.0, 0.75 - 0.3])  # its echo, on the side facing the robot
    t = tracks.Track(0, mover, np.array([0.3, 0.0]), mover, seen=5)
    danger = avoid.threats([t], (0.0, 0.0))

    def choose(p: avoid.AvoidParams) -> tuple[float, float]:
        return avoid.choose(
            (0, 0, 0), 0.3, 0.3, (0.3, 0.0), danger, [], 0.25, 0.33, 0.5, (0.3, 0.6, 1.74), p
        )

    assert choose(avoid.AvoidParams()) == (0.3, 0.3)
    keep = avoid.AvoidParams(keep=0.8)
    vr, vl = choose(keep)
    assert (vr, vl) != (0.3, 0.3)
    # the same roll-out the choice made: the planner's command first, then the grid
    cand = np.vstack([[0.3, 0.0], avoid._candidates(0.5, 0.33)])
    gap, _later, _into, dmin = avoid._roll_out(
        (0.0, 0.0, 0.0), cand, (0.3, 0.0), danger, np.zeros((0, 2)), 0.25, 0.33, 0.5,
        (0.3, 0.6, 1.74), keep,
    )  # fmt: skip
    away = dmin[round(keep.keep_s / keep.step) - 1]
    v, w = 0.5 * (vr + vl), (vr - vl) / 0.33
    (row,) = np.flatnonzero((np.abs(cand[1:, 0] - v) < 1e-9) & (np.abs(cand[1:, 1] - w) < 1e-9))
    assert away[0] == pytest.approx(0.2, abs=0.01)  # the planner's: alongside, 0.2 m
    assert gap[1 + row] >= 0.0 and away[1 + row] > away[0] + 0.05


def test_walled_tells_a_corridor_from_open_ground() -> None:
    """In a 2 m corridor along x (the fence at |y| = 1, hard cover from |y| = 0.75) a robot
    at (2, 0) heading along it has walls within 1.6 m on both sides: walled. Heading across
    it, its sides look along the corridor (the fence 4 m behind, 8 m ahead): not. In a
    10 m wide site: not."""
    corridor = _channel_route(1.0)
    assert corridor.walled(np.array([2.0, 0.0, 0.0]))
    assert not corridor.walled(np.array([2.0, 0.0, math.pi / 2]))
    assert not _channel_route(5.0).walled(np.array([2.0, 0.0, 0.0]))


def test_the_robot_brakes_for_a_moving_echo_close_ahead() -> None:
    """A young track (seen 2 pulses, its velocity not trusted) 0.5 m ahead and 0.2 m left of
    a robot driving at 0.5 m/s: its gap is √(0.5² + 0.2²) - 0.25 = 0.2885 m, which at the
    worst closing speed (0.5 m/s) it closes in T = 0.577 s; to stop by then after one 0.05 s
    pulse at 0.6 m/s² the robot may do 0.6 x (0.577 - 0.05) = 0.316 m/s, the turn part kept.
    The same echo behind it, or an older track moving away (radial -0.2/0.5385 = -0.371, plus
    the 0.15 m/s error, floored at 0.1 m/s: T = 2.9 s), caps nothing."""
    near = np.array([0.5, 0.2])
    young = tracks.Track(0, near, np.zeros(2), near, seen=2)
    vr, vl = close.brake((0, 0, 0), 0.6, 0.4, [young], 0.25, 0.6, 0.05)
    assert 0.5 * (vr + vl) == pytest.approx(0.6 * ((math.hypot(0.5, 0.2) - 0.25) / 0.5 - 0.05))
    assert 0.5 * (vr - vl) == pytest.approx(0.1)
    assert close.brake((0, 0, math.pi), 0.5, 0.5, [young], 0.25, 0.6, 0.05) == (0.5, 0.5)
    away = tracks.Track(1, near, np.array([0.4, 0.0]), near, seen=20)
    assert close.brake((0, 0, 0), 0.5, 0.5, [away], 0.25, 0.6, 0.05) == (0.5, 0.5)
    # backing towards it is braked the same way
    vr, vl = close.brake((0, 0, math.pi), -0.5, -0.5, [young], 0.25, 0.6, 0.05)
    assert vr == vl == pytest.approx(-0.316, abs=1e-3)
    # pure kinematics (no braking limit): the robot stops at once, nothing is capped
    assert close.brake((0, 0, 0), 0.5, 0.5, [young], 0.25, math.inf, 0.05) == (0.5, 0.5)


def test_the_robot_is_not_braked_for_an_echo_it_is_passing() -> None:
    """A track beside the robot's nose, (0.05, 0.4) m, coming down at 0.2 m/s: gap 0.403 -
    0.25 = 0.153 m, closing at 0.2 x 0.4 / 0.403 + 0.15 = 0.35 m/s, so it could touch in
    0.44 s. At 0.5 m/s the robot (less the body's 0 + 0.15 m/s along its heading) takes the
    body's centre, 0.05 + 0.3 x 0.05 / 0.403 = 0.087 m ahead of the axle, behind it in
    0.25 s: a contact after that is on the flank, not driven into, and nothing is capped. A
    young track there might follow at the worst 0.5 m/s: braked to 0.6 x (0.153 / 0.5 -
    0.05) = 0.154 m/s."""
    near = np.array([0.05, 0.4])
    side = tracks.Track(0, near, np.array([0.0, -0.2]), near, seen=20)
    assert close.brake((0, 0, 0), 0.5, 0.5, [side], 0.25, 0.6, 0.05) == (0.5, 0.5)
    young = tracks.Track(1, near, np.zeros(2), near, seen=2)
    vr, _ = close.brake((0, 0, 0), 0.5, 0.5, [young], 0.25, 0.6, 0.05)
    assert vr == pytest.approx(0.6 * ((math.hypot(0.05, 0.4) - 0.25) / 0.5 - 0.05))


def test_the_robot_brakes_for_the_body_ahead_of_a_cluster_of_two() -> None:
    """Movers 5728: a robot between two movers, 0.13 m from one behind its axle and closing
    on the other ahead; their echoes made one cluster, one track, whose nearest point was
    the one behind, and nothing braked the robot driving into the one ahead (at fault).
    The brake takes, per track, the nearest of its cluster's points on the side driven to:
    here (0.45, 0.2), gap √(0.45² + 0.2²) - 0.25 = 0.2424 m, young (0.5 m/s worst), so
    0.6 x (0.2424 / 0.5 - 0.05) = 0.2609 m/s; the point behind, (-0.3, 0.1), caps nothing
    by itself, and backing, the one behind is the one that counts."""
    behind, ahead = np.array([-0.3, 0.1]), np.array([0.45, 0.2])
    pair = tracks.Track(0, 0.5 * (behind + ahead), np.zeros(2), behind, seen=2)
    pair.points = [behind.tolist(), ahead.tolist()]
    vr, vl = close.brake((0, 0, 0), 0.5, 0.5, [pair], 0.25, 0.6, 0.05)
    assert vr == vl == pytest.approx(0.6 * ((math.hypot(0.45, 0.2) - 0.25) / 0.5 - 0.05))
    alone = tracks.Track(1, behind, np.zeros(2), behind, seen=2)  # no points: `near` only
    assert close.brake((0, 0, 0), 0.5, 0.5, [alone], 0.25, 0.6, 0.05) == (0.5, 0.5)
    vr, _ = close.brake((0, 0, 0), -0.5, -0.5, [pair], 0.25, 0.6, 0.05)
    assert vr == pytest.approx(-0.6 * ((math.hypot(0.3, 0.1) - 0.25) / 0.5 - 0.05))


def test_a_track_keeps_its_clusters_points() -> None:
    """The tracker gives each track this pulse's points of its cluster, in index order, and
    its nearest one as `near`: two echoes 0.2 m apart (one cluster, link 0.35 m) seen from
    the origin."""
    tr = tracks.EchoTracker(0.05)
    (t,) = tr.update(np.array([[1.0, 0.1], [0.9, -0.1]]), np.zeros(2))
    assert t.points == [[1.0, 0.1], [0.9, -0.1]]
    assert t.near.tolist() == [0.9, -0.1]


def test_a_moving_echo_at_the_body_stops_the_way_to_it() -> None:
    """Movers 4009: two movers closed on a robot from its front and from behind-right, one
    cluster and no track; it backed away from the first into the second, 0.05 m off (at
    fault). A moving echo within 0.1 m of the disc on the side the robot drives to zeroes
    the linear part, tracked or not; the turn part stays. At (0.3, 0): gap 0.05 m, ahead."""
    ahead = np.array([[0.3, 0.0]])
    assert close.touch((0, 0, 0), 0.6, 0.4, ahead, 0.25) == pytest.approx((0.1, -0.1))
    # driving away from it, or it 0.15 m off (outside 0.1), changes nothing
    assert close.touch((0, 0, 0), -0.3, -0.3, ahead, 0.25) == (-0.3, -0.3)
    assert close.touch((0, 0, 0), 0.5, 0.5, np.array([[0.4, 0.0]]), 0.25) == (0.5, 0.5)
    # behind-right, -117° off the heading, 0.05 m off the disc: backing stops
    behind = 0.3 * np.array([[math.cos(-2.05), math.sin(-2.05)]])
    assert close.touch((0, 0, 0), -0.2, -0.1, behind, 0.25) == pytest.approx((-0.05, 0.05))
    assert close.touch((0, 0, 0), 0.2, 0.2, behind, 0.25) == (0.2, 0.2)
    # backing at 0.25 m/s with 0.6 m/s² of braking the robot needs 0.25 / 0.6 = 0.417 s and
    # 0.052 m to stop, while an echo closing at 0.25 m/s covers 0.104 m: the reach is
    # 0.25 + 0.1 + 0.052 + 0.104 = 0.506 m, so an echo 0.45 m behind stops it, 0.55 m not
    mid, far = np.array([[-0.45, 0.0]]), np.array([[-0.55, 0.0]])
    assert close.touch((0, 0, 0), -0.5, -0.5, mid, 0.25) == (-0.5, -0.5)
    assert close.touch((0, 0, 0), -0.5, -0.5, mid, 0.25, -0.25, 0.6) == (0.0, 0.0)
    assert close.touch((0, 0, 0), -0.5, -0.5, far, 0.25, -0.25, 0.6) == (-0.5, -0.5)
    # driving forward the reach stays 0.1 m (the brake and the governor act ahead)
    assert close.touch((0, 0, 0), 0.5, 0.5, -mid, 0.25, 0.25, 0.6) == (0.5, 0.5)


@given(
    st.floats(-0.5, 0.5),
    st.floats(-0.5, 0.5),
    st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), max_size=8),
    st.floats(-math.pi, math.pi),
)
def test_touch_keeps_the_turn_and_only_ever_stops(
    vr: float, vl: float, pts: list[tuple[float, float]], th: float
) -> None:
    """Whatever the echoes: the turn part is kept, and the linear part is the command's or
    0; when it is 0 (and was not), some echo lies within 0.35 m on the driven side."""
    out_r, out_l = close.touch((0, 0, th), vr, vl, np.array(pts).reshape(-1, 2), 0.25)
    assert out_r - out_l == pytest.approx(vr - vl)
    v, w = 0.5 * (vr + vl), 0.5 * (out_r + out_l)
    assert w == pytest.approx(v) or w == pytest.approx(0.0)
    if abs(v) > 1e-9 and w == pytest.approx(0.0, abs=1e-12):
        hx, hy = math.cos(th), math.sin(th)
        assert any(math.hypot(x, y) <= 0.35 and v * (x * hx + y * hy) > 0.0 for x, y in pts), pts


def test_no_threat_no_change() -> None:
    """A track moving away ahead of a robot that follows at its own speed: the roll-out
    keeps the gap, so the planner's command passes unchanged."""
    receding = tracks.Track(0, np.array([2.0, 0]), np.array([0.4, 0]), np.array([2.0, 0]), seen=9)
    danger = avoid.threats([receding], (0, 0))
    assert len(danger) == 1
    acc = (0.3, 0.6, 1.74)
    assert avoid.choose((0, 0, 0), 0.3, 0.3, (0.3, 0), danger, [], 0.25, 0.33, 0.5, acc) == (
        0.3,
        0.3,
    )
    assert avoid.choose((0, 0, 0), 0.3, 0.2, (0, 0), [], [], 0.25, 0.33, 0.5, acc) == (0.3, 0.2)


def test_echo_points_are_beam_order() -> None:
    pts = echo_points((0, 0, 0), [1.0, 4.0], [[0.0, 0.0, 0.0], [0.0, 0.0, math.pi / 2]], 4.0)
    assert pts.tolist() == [[1.0, 0.0]]


# -- the route's grid ------------------------------------------------------------------------


def test_cones_keep_a_wall_they_pass_at_a_grazing_angle() -> None:
    """The robot drives 6 m along a wall 0.8 m to its left with 30° cones. Every 0.2 m cell
    the wall's face crosses beside its path must end occupied: cones carve only cells whose
    centre they saw empty (carving by sample point wore such walls away, and the route then
    led through them)."""
    from vtpc.agents.nav.route import SonarRoute
    from vtpc.world import shapes, sonar

    width = math.radians(30)
    m = shapes.build_static_map((-5.0, -5.0, 30.0, 5.0), [], [([(-5, 0.85), (30, 0.85)], 0.1)], [])
    route = SonarRoute((0, 0, 0), (20.0, 0.0), 0.25, P3DX_SONAR, 4.0, beam_width=width)
    for k in range(120):  # 6 m at 0.05 m a pulse
        pose = np.array([0.05 * k, 0.0, 0.0])
        r = sonar.scan(
            pose[None], np.array([0.25]), P3DX_SONAR, m, np.zeros((0, 3)), 4.0, beam_width=width
        )[0]
        route.update(pose, r)
    # the wall's face is at y = 0.8: cells j = floor(0.8 / 0.2) = 4, for x from 2 m (the
    # first metres are seen only obliquely, from the start) to 6 m: cells i = 10 .. 29
    j = 4 - route.j0
    row = [bool(route.occupied[i - route.i0, j]) for i in range(10, 30)]
    assert all(row), row


def test_every_ablation_switches_off_one_layer() -> None:
    from vtpc.agents.planners import REGISTRY, nav

    full = nav.NavPlanner
    layers = ("use_route", "use_tracks", "use_traffic", "governed")
    for name, layer in zip(
        ("vtpc-nav-no-route", "vtpc-nav-no-tracks", "vtpc-nav-no-traffic", "vtpc-nav-no-governor"),
        layers,
        strict=True,
    ):
        cls = REGISTRY[name]
        assert isinstance(cls, type) and issubclass(cls, full)
        assert [getattr(cls, a) for a in layers] == [a != layer for a in layers]


def test_near_the_goal_the_robot_turns_in_place_to_face_it() -> None:
    """Circle swaps ask for 1 cm. The fuzzy controller pivots on one wheel when the target
    lies far off the heading, which moves the centre round a circle of half the wheel base
    (0.165 m): a goal 0.09 m away inside that circle was orbited for the rest of the run
    (circle seed 1, robot 8). Within 0.3 m the stack turns in place instead: wheel speeds
    ±min(|error|, 2 rad/s)·b/2, towards the goal; aligned, or farther away, unchanged."""
    from vtpc.agents.planners.nav import NavPlanner
    from vtpc.world import families
    from vtpc.world.scenario import loads, task_for

    task = task_for(loads(families.text("circle", 1)), 8)
    nav = NavPlanner(task)
    gx, gy = (float(v) for v in task.goal)
    b = task.wheel_base
    # 0.09 m east of the goal, facing north: the goal is 90° to the left (error +π/2)
    vr, vl = nav._final_turn(np.array([gx + 0.09, gy, math.pi / 2]), 0.08, 0.0)
    assert (vr, vl) == pytest.approx(
        (min(math.pi / 2, 2.0) * b / 2, -min(math.pi / 2, 2.0) * b / 2)
    )
    # facing south: 90° to the right, the other way round
    vr, vl = nav._final_turn(np.array([gx + 0.09, gy, -math.pi / 2]), 0.0, 0.08)
    assert vr < 0.0 < vl and vr == pytest.approx(-vl)
    # facing the goal (west, error 0) or 1 m away: the controller's speeds, bit for bit
    assert nav._final_turn(np.array([gx + 0.09, gy, math.pi]), 0.05, 0.04) == (0.05, 0.04)
    assert nav._final_turn(np.array([gx + 1.0, gy, math.pi / 2]), 0.08, 0.0) == (0.08, 0.0)


def test_switching_a_layer_off_changes_what_the_robot_does() -> None:
    """The switches act, not just exist: seed 1 of the U trap is left by the full stack and
    not without its route (VTPC's local minimum, to the time limit); the traffic rule changes
    the path of seed 3 of the U trap (12.51 m against 12.87 without; seed 1 of the L trap,
    used here before, no longer meets its corner since the route's aimed targets); without
    the governor the registry hands out the bare planner."""
    from vtpc.agents import planners
    from vtpc.agents.nav.governor import Governed
    from vtpc.tools.launch import inproc
    from vtpc.world import families
    from vtpc.world.scenario import loads, task_for

    sc = loads(families.text("trap_u", 1))
    full = inproc.run(sc, "vtpc-nav")["robots"][0]
    no_route = inproc.run(sc, "vtpc-nav-no-route")["robots"][0]
    trap_u3 = loads(families.text("trap_u", 3))
    no_traffic = inproc.run(trap_u3, "vtpc-nav-no-traffic")["robots"][0]
    assert full["reached"] and not no_route["reached"]
    assert (
        no_traffic["path_length_m"] != inproc.run(trap_u3, "vtpc-nav")["robots"][0]["path_length_m"]
    )
    assert isinstance(planners.make("vtpc-nav", task_for(sc, 0)), Governed)
    assert not isinstance(planners.make("vtpc-nav-no-governor", task_for(sc, 0)), Governed)


CONE = math.radians(30)


def _scan_from(
    route_update: Callable[[np.ndarray, np.ndarray], None],
    smap: StaticMap,
    poses: Sequence[Sequence[float]],
    width: float = 0.0,
) -> None:
    """Feed `route_update` the scans taken at each of `poses` ((3,) each) in `smap`."""
    from vtpc.world import sonar

    for pose in poses:
        p = np.asarray(pose, dtype=float)
        r = sonar.scan(
            p[None], np.array([0.25]), P3DX_SONAR, smap, np.zeros((0, 3)), 4.0, beam_width=width
        )[0]
        route_update(p, r)


def test_a_robot_near_an_open_side_of_its_window_grows_the_window() -> None:
    """A first window of 1 m round start (4.2, 2.2) and goal (5.8, 2.2) ends at y = 3.2 (its
    top row of cells centred at 3.1). The window's edge is no wall, yet no route can use the
    room beyond it (door swap 8601: a door near the fence lay mostly outside the window, the
    route led along the jamb and the robot was held there). With `edge_cells` = 2 the
    window grows (its margin doubles, 1 -> 2 m) once the robot stands within 2 cells of
    that side (at y = 2.9: row 8 of 10), or once it has stood there `edge_wait` scans after
    the first; at (4.2, 2.2) it stays; without `edge_cells` it grows only once the robot has
    left it. A window the fence closes on every side has no open edge."""
    from vtpc.world import shapes

    smap = shapes.build_static_map((0.0, 0.0, 10.0, 8.0), [], [], [])
    margins = {}
    for cells in (2, 0):
        route = _window_route(edge_cells=cells)
        _scan_from(route.update, smap, [(4.2, 2.2, 0.0)], CONE)
        assert route.margin == 1.0 and not route.at_edge(route.ds.start, 2)
        _scan_from(route.update, smap, [(4.2, 2.9, 0.0)], CONE)
        margins[cells] = route.margin
        if cells:
            assert not route.at_edge(route.ds.start, 2)  # the grown window's top is 1 m on
    assert margins == {2: 2.0, 0: 1.0}
    # with `edge_wait` = 3 the robot must stand there 3 scans after the first
    waiting = _window_route(edge_cells=2, edge_wait=3)
    _scan_from(waiting.update, smap, [(4.2, 2.9, 0.0)] * 3, CONE)
    assert waiting.margin == 1.0
    _scan_from(waiting.update, smap, [(4.2, 2.9, 0.0)], CONE)
    assert waiting.margin == 2.0
    fenced = _window_route(8.0, bounds=(0.0, 0.0, 10.0, 6.0), edge_cells=2)
    assert not any(fenced.at_edge(c, 2) for c in range(fenced.nx * fenced.ny))


def test_the_fence_keeps_every_route_cell_inside_the_site() -> None:
    """A wall from the top edge of a 10 x 6 m site down to y = 1.5 leaves one way round: the
    gap below it. With the site's bounds as the fence the route crosses x = 5 in that gap
    (not round the top, outside the site, where no beam looks), and every cell of it has
    its centre at least the robot radius (0.25 m) inside the bounds."""
    from vtpc.agents.nav.route import SonarRoute
    from vtpc.world import shapes

    bounds = (0.0, 0.0, 10.0, 6.0)
    smap = shapes.build_static_map(bounds, [], [([(5.0, 1.5), (5.0, 6.0)], 0.1)], [])
    route = SonarRoute((2, 4, 0), (8.0, 4.0), 0.25, P3DX_SONAR, 4.0, bounds=bounds)
    _scan_from(route.update, smap, [(2.0, 4.0, k * math.pi / 4) for k in range(8)])
    path = [route._centre(c) for c in route.ds.path()]
    assert path[-1] == route._centre(route.ds.goal)
    assert all(0.25 <= x <= 9.75 and 0.25 <= y <= 5.75 for x, y in path), path
    crossing = [y for (x0, y), (x1, _) in itertools.pairwise(path) if x0 < 5.0 <= x1]
    assert len(crossing) == 1 and crossing[0] < 1.5, crossing


def _window_route(margin: float = 1.0, **options: object) -> SonarRoute:
    """A cone route from (4.2, 2.2) to (5.8, 2.2) with a first window of `margin` [m] round
    the two; `options` go to SonarRoute."""
    from vtpc.agents.nav.route import SonarRoute

    return SonarRoute(
        (4.2, 2.2, 0),
        (5.8, 2.2),
        0.25,
        P3DX_SONAR,
        4.0,
        CONE,
        margin=margin,
        exact=True,
        **options,  # type: ignore[arg-type]
    )


def _wall_end_route(**options: float | bool) -> SonarRoute:
    """The route of a robot that mapped the left side of a wall from the top of a 10 x 6 m
    site down to (5, 1.5), from (4.2, y) for y = 3.0, 2.6, 2.2, on its way to (5.8, 2.2);
    `options` go to SonarRoute."""
    from vtpc.world import shapes

    bounds = (0.0, 0.0, 10.0, 6.0)
    smap = shapes.build_static_map(bounds, [], [([(5.0, 1.5), (5.0, 6.0)], 0.1)], [])
    route = _window_route(4.0, bounds=bounds, sure_range=1.2, **options)
    poses = [(4.2, y, k * math.pi / 4) for y in (3.0, 2.6, 2.2) for k in range(8)]
    _scan_from(route.update, smap, poses, CONE)
    return route


def test_a_target_in_sight_does_not_lie_behind_a_wall_end() -> None:
    """A wall from the top of the site down to (5, 1.5); a robot that mapped its left side
    stands at (4.55, 1.2), below-left of the end, on its way round it. The point 1.5 m
    along the route lies up the far side, and the straight way to it cuts the wall end's
    hard cover; with `sight` the look-ahead shrinks until the way is open: the point is
    nearer along the route and the robot could drive straight to it."""
    from vtpc.agents.nav.route import SIGHT_MIN

    route = _wall_end_route()
    here = np.array([4.55, 1.2, 0.0])
    route.follow(here)
    far = route.waypoint(here[:2], 1.5)
    seen = route.waypoint(here[:2], 1.5, sight=True)
    assert far is not None and seen is not None
    assert not route.in_sight((4.55, 1.2), far) and far[0] > 5.0 and far[1] > 1.5, far
    assert route.in_sight((4.55, 1.2), seen), seen
    assert SIGHT_MIN <= math.dist(here[:2], seen) < math.dist(here[:2], far)
    # where the way is open the look-ahead is the same with or without sight
    near, near_seen = route.waypoint(here[:2], 0.7), route.waypoint(here[:2], 0.7, sight=True)
    assert near is not None and near_seen is not None
    assert np.array_equal(near, near_seen)


def test_a_wide_sight_keeps_the_target_out_of_a_wall_end_s_margin() -> None:
    """At (4.4, 1.3), below-left of the wall end, on the way round it: the point 0.7 m along
    the route is in sight of the hard cover only, and the straight way to it crosses the
    wall end's soft margin (the robot would cut the corner within 0.45 m of it: slalom
    1005 and 1027 stuck so at wall ends, held by the corner, backing off and coming back).
    With `sight_wide` the look-ahead first shrinks until the way is out of the margin too:
    nearer along the route, the same route."""
    here = (4.4, 1.3)
    pose = np.array([*here, 0.0])
    hard, wide = _wall_end_route(), _wall_end_route(sight_wide=True)
    hard.follow(pose)
    wide.follow(pose)
    a = hard.waypoint(pose[:2], 0.7, sight=True)
    b = wide.waypoint(pose[:2], 0.7, sight=True)
    assert a is not None and b is not None
    assert hard.in_sight(here, a) and not hard.in_sight(here, a, wide=True), a
    assert wide.in_sight(here, b, wide=True), b
    assert math.dist(here, b) < math.dist(here, a)
    assert hard.ds.cost() == wide.ds.cost()
    # where the way is out of every margin both give the full look-ahead's point
    far = np.array([4.5, 1.6, 0.0])
    hard.follow(far)
    wide.follow(far)
    c, d = hard.waypoint(far[:2], 0.7, True), wide.waypoint(far[:2], 0.7, True)
    assert c is not None and d is not None and np.array_equal(c, d)


def test_the_inner_margin_costs_more_than_the_outer() -> None:
    """With `near` = 0.1 m, a cell whose centre lies within radius + 0.1 = 0.35 m of a wall's
    echo costs NEAR_WEIGHT, up to radius + inflation = 0.45 m SOFT_WEIGHT, within the
    radius ∞: a route through a gap keeps to its middle where it can (slalom 1005: a robot
    cut round a wall end 0.08 m off it, held there). Cells of the mapped wall end's column
    x = 4.5..4.9 below it, by their centre's distance to the nearest echo."""
    from vtpc.agents.nav.dstar_lite import INF
    from vtpc.agents.nav.grid import NEAR_WEIGHT, SOFT_WEIGHT

    route = _wall_end_route(near=0.1)
    plain = _wall_end_route()
    occ = route.occupied.reshape(-1)
    ex, ey = route._px[occ], route._py[occ]
    seen = {INF: 0, NEAR_WEIGHT: 0, SOFT_WEIGHT: 0}
    for c in range(route.nx * route.ny):
        cx, cy = route._centre(c)
        if not (4.0 < cx < 5.0 and 0.9 < cy < 3.0) or occ[c]:
            continue
        d = float(np.min(np.hypot(ex - cx, ey - cy)))
        if abs(d - 0.25) < 1e-6 or abs(d - 0.35) < 1e-6 or abs(d - 0.45) < 1e-6:
            continue  # on a ring's edge
        want = INF if d < 0.25 else NEAR_WEIGHT if d < 0.35 else SOFT_WEIGHT if d < 0.45 else 1.0
        got = route._weights([c])[0]
        assert got == want, (cx, cy, d, got)
        if want in seen:
            seen[want] += 1
        # without `near` the inner margin is the outer one
        assert plain._weights([c])[0] == (SOFT_WEIGHT if want == NEAR_WEIGHT else want)
    assert min(seen.values()) > 0, seen


def test_a_way_point_into_a_wall_is_turned_until_the_way_is_open() -> None:
    """At (4.5, 2.5), 0.5 m left of the wall, a way-point 0.6 m east lies beyond it; turned
    towards a target down to the south-west in eighths of the angle between them (-107°
    from east), the first point whose straight way crosses no cover is taken: at 0.6 m,
    below the wall's hard cover (x < 4.7 needs cos(a) < 0.33, a below -70°), on the way
    round; one eighth less turned it still crosses the wall."""
    route = _wall_end_route()
    here = np.array([4.5, 2.5])
    east, target = np.array([5.1, 2.5]), np.array([4.2, 1.5])
    assert not route.in_sight((4.5, 2.5), east) and route.in_sight((4.5, 2.5), target)
    got = route.turned_into_sight(here, east, target)
    assert got is not None and route.in_sight((4.5, 2.5), got)
    assert math.dist(here, got) == pytest.approx(0.6)
    a = math.degrees(math.atan2(got[1] - 2.5, got[0] - 4.5))
    full = math.degrees(math.atan2(1.5 - 2.5, 4.2 - 4.5))  # -106.7°
    assert full <= a < -70.0, a
    back = math.radians(a - full / 8)  # one step less turned
    assert not route.in_sight((4.5, 2.5), here + 0.6 * np.array([math.cos(back), math.sin(back)]))
    # towards a target straight through the wall no direction is open: None
    assert route.turned_into_sight(here, east, np.array([5.5, 2.5])) is None


def test_the_stack_keeps_vtpc_s_way_point_out_of_mapped_walls() -> None:
    """VTPC's repulsion pushes the way-point away from the nearest echo, into the other side
    of a channel narrower than about 1 m (slalom seed 2008 ran out of time so between two
    fences of posts); with the target in sight, the stack turns the way-point towards it
    until the way is open. A way-point already in sight is VTPC's own, bit for bit."""
    import dataclasses

    from vtpc.agents import vtpc
    from vtpc.agents.planners.nav import NavPlanner
    from vtpc.world import families
    from vtpc.world.scenario import loads, task_for

    nav = NavPlanner(task_for(loads(families.text("slalom", 1)), 0))
    nav.route = _wall_end_route()
    here = np.array([4.5, 2.5])
    res = vtpc.PlanResult(
        np.array([5.1, 2.5]),
        np.zeros(2),
        np.zeros(2),
        np.zeros(2),
        np.zeros((0, 2)),
        np.zeros(0, bool),
    )
    got = nav._guard(here, np.array([4.2, 1.5]), res)
    assert nav.route.in_sight((4.5, 2.5), got.waypoint) and got.waypoint[1] < 2.5
    assert nav.guards == 1
    free = dataclasses.replace(res, waypoint=np.array([4.5, 3.1]))
    assert nav._guard(here, np.array([4.2, 1.5]), free) is free
    # the target itself behind the wall: VTPC's way-point stands
    assert nav._guard(here, np.array([5.5, 2.5]), res) is res


def test_a_transient_cell_that_stays_turns_into_a_wall() -> None:
    """Space the cones saw empty, then an echo there: the cell is transient (entering its
    disc costs TRANSIENT_WEIGHT, not ∞); after `transient_hold` more scans with it still
    there it is a wall (∞)."""
    from vtpc.agents.nav.dstar_lite import INF
    from vtpc.agents.nav.grid import TRANSIENT_WEIGHT
    from vtpc.agents.nav.route import SonarRoute
    from vtpc.world import shapes

    bounds = (-5.0, -5.0, 5.0, 5.0)
    empty = shapes.build_static_map(bounds)
    post = shapes.build_static_map(bounds, circles=[((2.0, 0.0), 0.5)])
    route = SonarRoute(
        (0, 0, 0), (4.0, 4.0), 0.25, P3DX_SONAR, 4.0, transient_scans=50, transient_hold=10
    )
    _scan_from(route.update, empty, [(0.0, 0.0, 0.0)] * 3)
    _scan_from(route.update, post, [(0.0, 0.0, 0.0)])
    # the front rays (±10°, from sonars at y = ±0.13 m) meet the post (radius 0.5 m at
    # x = 2) at x ≈ 1.5, y ≈ 0.2 and -0.3: cells (7, 1) and (7, -2) of the 0.2 m grid
    c = (7 - route.i0) * route.ny + (1 - route.j0)
    assert route.occupied.reshape(-1)[c] and route.transient.reshape(-1)[c]
    assert route.ds.weight[c] == TRANSIENT_WEIGHT
    _scan_from(route.update, post, [(0.0, 0.0, 0.0)] * 10)
    assert not route.transient.reshape(-1)[c] and route.ds.weight[c] == INF


def test_space_no_beam_reached_costs_more_until_a_beam_does() -> None:
    from vtpc.agents.nav.route import SonarRoute
    from vtpc.world import shapes

    route = SonarRoute((0, 0, 0), (3.0, 0.0), 0.25, P3DX_SONAR, 4.0, unknown_weight=2.0)
    c = (5 - route.i0) * route.ny + (0 - route.j0)  # the cell at x = 1.0-1.2 m, ahead
    assert route.ds.weight[c] == 2.0
    _scan_from(route.update, shapes.build_static_map((-5.0, -5.0, 5.0, 5.0)), [(0, 0, 0)])
    assert route.ds.weight[c] == 1.0


def _closed_channel_route(forget_young: int, forget_wait: int = 0) -> SonarRoute:
    """A route from (2, 0) to (8, 0) in the 1.6 m channel of the forgetting tests (the site
    (-2, -0.8)-(10, 0.8) itself), cones, far echoes only confirming walls."""
    from vtpc.agents.nav.route import SonarRoute

    bounds = (-2.0, -0.8, 10.0, 0.8)
    return SonarRoute(
        (2.0, 0, 0),
        (8.0, 0.0),
        0.25,
        P3DX_SONAR,
        4.0,
        CONE,
        bounds=bounds,
        forget_young=forget_young,
        forget_wait=forget_wait,
        sure_range=1.2,
    )


def test_walls_are_forgotten_only_once_no_way_out_has_lasted_forget_wait_scans() -> None:
    """The closed channel of the test below, with `forget_wait` = 3 scans: the first two
    scans with no way double the window up to its largest; the wait starts at the third
    (the first scan back at -1.5 m, where with no wait the walls went at once), so the
    third, fourth and fifth keep them and the sixth (3 scans after the third) forgets."""
    from vtpc.agents.nav.dstar_lite import INF
    from vtpc.world import shapes

    bounds = (-2.0, -0.8, 10.0, 0.8)
    blocked = shapes.build_static_map(bounds, walls=[([(3.0, -0.8), (3.0, 0.8)], 0.1)])
    clear = shapes.build_static_map(bounds)
    route = _closed_channel_route(100, forget_wait=3)
    _scan_from(route.update, blocked, [(2.0, 0.0, 0.0)] * 2, CONE)
    assert route.ds.cost() == INF and route.margin == 16.0
    back = [(-1.5, 0.0, math.pi)]
    for _ in range(3):  # scans 3, 4 and 5: waiting
        _scan_from(route.update, clear, back, CONE)
        assert route.ds.cost() == INF
    _scan_from(route.update, clear, back, CONE)  # scan 6: 3 scans since the wait began
    assert route.ds.cost() < INF


def test_with_no_way_out_young_walls_out_of_reach_are_forgotten() -> None:
    """A 1.6 m wide channel (the site itself) closed 1 m ahead of the robot by something
    that then leaves while the robot is back 3.5 m, looking the other way: its cells stay
    occupied, since no beam sees them again. Without forgetting the route stays closed;
    with it, those walls (young, farther than 1.5 m) go back to unknown once the window has
    stopped growing, and the way is open again."""
    from vtpc.agents.nav.dstar_lite import INF
    from vtpc.world import shapes

    bounds = (-2.0, -0.8, 10.0, 0.8)
    blocked = shapes.build_static_map(bounds, walls=[([(3.0, -0.8), (3.0, 0.8)], 0.1)])
    clear = shapes.build_static_map(bounds)
    costs = []
    for forget in (0, 100):
        route = _closed_channel_route(forget)
        # no way: these two pulses double the window (which cannot grow past the fence) ...
        _scan_from(route.update, blocked, [(2.0, 0.0, 0.0)] * 2, CONE)
        assert route.ds.cost() == INF and route.margin == 16.0
        # ... and the next one, 3.5 m back, forgets
        _scan_from(route.update, clear, [(-1.5, 0.0, math.pi)], CONE)
        costs.append(route.ds.cost())
    assert costs[0] == INF and costs[1] < INF, costs


def test_with_no_way_out_old_walls_where_a_beam_once_saw_space_are_forgotten() -> None:
    """Robots that stood in a corridor long enough to become walls, then left while this
    robot was out of range: the same 1.6 m channel closed 1 m ahead, scanned four times, then
    the robot 3.5 m back. With `forget_young` = 2 scans the wall is old by then; it is
    forgotten (the way opens) only if a beam had seen its cells empty before it came (one
    scan from where the robot stands, 40 scans before), never if no beam had."""
    from vtpc.agents.nav.dstar_lite import INF
    from vtpc.world import shapes

    bounds = (-2.0, -0.8, 10.0, 0.8)
    blocked = shapes.build_static_map(bounds, walls=[([(3.0, -0.8), (3.0, 0.8)], 0.1)])
    clear = shapes.build_static_map(bounds)
    costs = []
    for seen_empty_first in (False, True):
        route = _closed_channel_route(2)
        if seen_empty_first:
            _scan_from(route.update, clear, [(2.0, 0.0, 0.0)], CONE)
        # 40 scans facing away (no new wall goes where a beam saw space this recently)
        _scan_from(route.update, clear, [(-1.5, 0.0, math.pi)] * 40, CONE)
        _scan_from(route.update, blocked, [(2.0, 0.0, 0.0)] * 4, CONE)
        assert route.ds.cost() == INF and route.margin == 16.0
        _scan_from(route.update, clear, [(-1.5, 0.0, math.pi)] * 3, CONE)
        costs.append(route.ds.cost())
    assert costs[0] == INF and costs[1] < INF, costs


def test_with_no_headway_walls_where_moving_echoes_lay_are_forgotten() -> None:
    """A robot comes and stops beside the way (a post, 1 m to the left of the start): for
    scans 1-3 the planner calls every echo moving (`static` False: no wall; 114 cells noted
    in `moved`), then still (scans 4-8: the post's 2 cells placed). The robot drives 6 m
    along +x past it and past a wall that never moved (y = -1, x 2-4 m: 8 cells), 0.3 m a
    scan: its cost (0.2 m a cell along the row) falls 0.2-0.4 a scan, more than
    `stuck_drop` = 0.5 over every `stuck_scans` = 5, and every cell stays; its side sonars
    last hit the post at scans 16 and 22. It stops at (6, 0), 6.1 m from the post, cost
    4.0. The 4th scan there (scan 32) is the first whose last 6 costs (4.4 from the last
    drive scan but one, then 4.0 five times) never fall 0.5 below the first (3.9; at the
    3rd: 4.8, 4.4, then 4.0 < 4.3): the post's cells, where a moving echo lay 29 scans
    before (within `moved_keep` = 40) and no echo hit for 10 (more than `unhit_scans` = 5),
    go back to unknown; the wall's stay. With `moved_keep` = 20, or `unhit_scans` = 25, or
    `stuck_scans` = 0, all 10 stay."""
    from vtpc.agents.nav.route import SonarRoute
    from vtpc.world import shapes

    bounds = (-2.0, -4.0, 12.0, 4.0)
    wall = ([(2.0, -1.0), (4.0, -1.0)], 0.1)
    post = shapes.build_static_map(bounds, circles=[((0.0, 1.3), 0.25)], walls=[wall])
    still = np.ones(len(P3DX_SONAR), dtype=bool)
    up = (0.0, 0.0, math.pi / 2)
    cases = ((5, 40, 5, True), (5, 20, 5, False), (5, 40, 25, False), (0, 40, 5, False))
    for stuck, keep, unhit, forgotten in cases:
        route = SonarRoute(
            (0.0, 0, 0),
            (10.0, 0.0),
            0.25,
            P3DX_SONAR,
            4.0,
            CONE,
            bounds=bounds,
            sure_range=1.2,
            stuck_scans=stuck,
            moved_keep=keep,
            unhit_scans=unhit,
        )

        def scan(pose: tuple[float, float, float], static: np.ndarray, r: SonarRoute) -> None:
            _scan_from(lambda p, ranges: r.update(p, ranges, static), post, [pose], CONE)

        for _ in range(3):
            scan(up, ~still, route)  # every echo moving: nothing placed
        assert int(route.occupied.sum()) == 0 and len(route.moved) == 114
        for _ in range(5):
            scan(up, still, route)
        assert int(route.occupied.sum()) == 2
        costs = []
        for k in range(1, 21):
            scan((0.3 * k, 0.0, 0.0), still, route)
            costs.append(route.ds.cost())
        assert all(a - b >= 0.19 for a, b in itertools.pairwise(costs)), costs
        assert int(route.occupied.sum()) == 10  # the post's 2 and the wall's 8
        held = []
        for _ in range(8):
            scan((6.0, 0.0, 0.0), still, route)
            held.append(int(route.occupied.sum()))
        assert held == ([10] * 3 + [8] * 5 if forgotten else [10] * 8), (stuck, keep, held)
        ys = [route._centre(int(c))[1] for c in np.flatnonzero(route.occupied)]
        assert sum(y > 0.5 for y in ys) == (0 if forgotten else 2)  # the post's cells


def test_a_moving_echo_on_a_wall_does_not_mark_the_wall_as_moved() -> None:
    """The post of the test above, placed first (5 still scans: cells (-1, 5) and (0, 5) of
    the 0.2 m grid, and 10 cells of the fence the other beams meet); then a scan whose every
    echo is called moving notes 84 cells round the echoes in `moved`, the post's
    neighbours among them, but none of the 12 a wall stands on: a robot driving along a
    wall does not make it one that moved."""
    from vtpc.agents.nav.route import SonarRoute
    from vtpc.world import shapes

    bounds = (-2.0, -4.0, 12.0, 4.0)
    post = shapes.build_static_map(bounds, circles=[((0.0, 1.3), 0.25)])
    still = np.ones(len(P3DX_SONAR), dtype=bool)
    route = SonarRoute(
        (0.0, 0, 0), (10.0, 0.0), 0.25, P3DX_SONAR, 4.0, CONE, bounds=bounds, moved_keep=40
    )
    up = [(0.0, 0.0, math.pi / 2)]
    for _ in range(5):
        _scan_from(lambda p, r: route.update(p, r, still), post, up, CONE)
    walls = {(i + route.i0, j + route.j0) for i, j in zip(*np.nonzero(route.occupied), strict=True)}
    assert {(-1, 5), (0, 5)} <= walls and len(walls) == 12 and not route.moved
    _scan_from(lambda p, r: route.update(p, r, ~still), post, up, CONE)
    assert len(route.moved) == 84 and (-1, 4) in route.moved and (0, 6) in route.moved
    assert not walls & set(route.moved)


def _channel_route(half_width: float) -> SonarRoute:
    """A route along +x in a site `half_width` [m] either side of y = 0: the fence is its
    only wall, hard for cell centres within 0.25 m of it, soft within 0.45 m."""
    from vtpc.agents.nav.route import SonarRoute

    bounds = (-2.0, -half_width, 10.0, half_width)
    return SonarRoute((0, 0, 0), (8.0, 0.0), 0.25, P3DX_SONAR, 4.0, bounds=bounds)


def test_the_lane_moves_the_target_right_in_a_corridor_only() -> None:
    """The standing keep-right lane (SonarRoute.lane). A 2 m corridor: cell centres at
    |y| = 0.7, 0.9 are covered (0.3 m, 0.1 m from the fence), |y| <= 0.5 are clear. From
    (2, 0) towards (2.7, 0) the target moves 0.4 m to the right (-y) in four 0.1 m steps,
    the way to (2.7, -0.4) staying on clear cells; asked for 1 m it stops in the last clear
    row (y >= -0.6). From a soft cell (y = 0.7) it stays. On open ground (a 10 m wide site:
    no wall within 1.6 m either side) it stays."""
    pos, target = np.array([2.0, 0.0]), np.array([2.7, 0.0])
    corridor = _channel_route(1.0)
    assert corridor.lane(pos, target, 0.4) == pytest.approx([2.7, -0.4])
    far = corridor.lane(pos, target, 1.0)
    assert far[0] == pytest.approx(2.7) and -0.6 <= far[1] <= -0.5
    assert corridor.lane(np.array([2.0, 0.7]), np.array([2.7, 0.7]), 0.4) == pytest.approx(
        [2.7, 0.7]
    )
    assert _channel_route(5.0).lane(pos, target, 0.4) == pytest.approx([2.7, 0.0])


def test_the_lane_is_kept_only_after_meeting_a_moving_echo() -> None:
    """vtpc-nav applies the lane for `lane_memory_s` after the last track seen 3 pulses."""
    from vtpc.agents.planners.nav import NavPlanner
    from vtpc.world import scenario

    sc = scenario.load("fig13_crossing")
    p = NavPlanner(scenario.task_for(sc, 0))
    assert not p._lane_on()  # met nobody yet
    p._met, p._pulse = 0, round(p.lane_memory_s / p.dt)
    assert p._lane_on()
    p._pulse += 1
    assert not p._lane_on()


def test_keeping_off_waits_for_a_track_to_linger() -> None:
    """`_lingering`: a track whose near echo stays 0.5 m from the robot's centre (its disc
    0.25 m off, under `avoid_keep` = 0.8 m) counts from its first pulse; at dt = 0.05 s it
    lingers from the 20th (20 x 0.05 = 1.0 s = `keep_linger_s`). One that leaves for a pulse
    starts again from 0; another track's count is its own."""
    from vtpc.agents.planners.nav import NavPlanner
    from vtpc.world import scenario

    sc = scenario.load("fig13_crossing")
    p = NavPlanner(scenario.task_for(sc, 0))
    assert p.dt == 0.05 and p.keep_linger_s == 1.0
    pose = np.array([0.0, 0.0, 0.0])
    near = tracks.Track(7, np.array([0.5, 0.0]), np.zeros(2), np.array([0.5, 0.0]), seen=5)
    far = tracks.Track(8, np.array([2.0, 0.0]), np.zeros(2), np.array([2.0, 0.0]), seen=5)
    assert [p._lingering(pose, [near, far], False) for _ in range(20)] == [False] * 19 + [True]
    assert not p._lingering(pose, [far], False)  # gone for a pulse: its count is dropped
    assert not p._lingering(pose, [near], False)


def test_keeping_off_applies_on_open_ground_while_a_track_lingers() -> None:
    """`_avoid_params`: the escape keeps off (`keep` = `avoid_keep` = 0.8 m) only while a
    track lingers and the robot stands on open ground (a 10 m wide site); in a 2 m corridor
    (walls 1 m either side, `SonarRoute.walled`), or with nothing lingering, the defaults
    (`keep` = 0: off)."""
    from vtpc.agents.planners.nav import NavPlanner
    from vtpc.world import scenario

    sc = scenario.load("fig13_crossing")
    p = NavPlanner(scenario.task_for(sc, 0))
    pose = np.array([2.0, 0.0, 0.0])
    p.route = _channel_route(5.0)
    assert p._avoid_params(pose, True).keep == p.avoid_keep == 0.8
    assert p._avoid_params(pose, False).keep == 0.0
    p.route = _channel_route(1.0)
    assert p._avoid_params(pose, True).keep == 0.0


def test_keeping_off_stays_off_in_a_crowd() -> None:
    """`_lingering` with `keep_crowd` = 2: one track 0.5 m off lingers from its 20th pulse,
    as above; with two more confirmed tracks within `keep_crowd_range` = 2 m of the disc
    (centres 1.5 m off: discs 1.25 m off) three are near and no pulse lingers, the near
    one's count still kept; once the crowd thins to two, it lingers at once (count 25)."""
    from vtpc.agents.planners.nav import NavPlanner
    from vtpc.world import scenario

    sc = scenario.load("fig13_crossing")
    p = NavPlanner(scenario.task_for(sc, 0))
    assert p.keep_crowd == 2 and p.keep_crowd_range == 2.0
    pose = np.array([0.0, 0.0, 0.0])

    def track(k: int, x: float, y: float) -> tracks.Track:
        return tracks.Track(k, np.array([x, y]), np.zeros(2), np.array([x, y]), seen=5)

    near = track(7, 0.5, 0.0)
    crowd = [near, track(8, 0.0, 1.5), track(9, 0.0, -1.5)]
    assert p._crowded(pose, crowd) and not p._crowded(pose, crowd[:2])
    assert [p._lingering(pose, crowd, p._crowded(pose, crowd)) for _ in range(24)] == [False] * 24
    assert p._near[7] == 24
    assert p._lingering(pose, crowd[:2], p._crowded(pose, crowd[:2]))  # 25 pulses >= 20
    # a track 2.24 m from the centre (1.99 m from the disc) counts, one 2.26 m off does not
    # (2.01 m); a missed or unconfirmed one never does
    edge = [near, track(8, 0.0, 2.24), track(9, 0.0, -1.5)]
    assert p._crowded(pose, edge)
    edge[1] = track(8, 0.0, 2.26)
    assert not p._crowded(pose, edge)
    for t in (dataclasses.replace(crowd[1], missed=1), dataclasses.replace(crowd[1], seen=1)):
        assert not p._crowded(pose, [near, t, crowd[2]])


def test_a_crowd_on_open_ground_turns_the_target_right() -> None:
    """`_roundabout`: robot at (2, 0) facing +x, target 1 m ahead at (3, 0): on open ground
    (a 10 m wide site) and 5 m from the goal it turns 0.8 rad clockwise about the robot, to
    (2 + cos 0.8, -sin 0.8) = (2.6967, -0.7174); within `roundabout_goal` = 3 m of the goal,
    or between walls 1 m either side, it stays."""
    from vtpc.agents.planners.nav import NavPlanner
    from vtpc.world import scenario

    sc = scenario.load("fig13_crossing")
    p = NavPlanner(scenario.task_for(sc, 0))
    assert p.roundabout == 0.8 and p.roundabout_goal == 3.0
    pose, target = np.array([2.0, 0.0, 0.0]), np.array([3.0, 0.0])
    p.route = _channel_route(5.0)
    assert p._roundabout(pose, target, 5.0) == pytest.approx([2.6967, -0.7174], abs=1e-4)
    assert p._roundabout(pose, target, 3.0) == pytest.approx([3.0, 0.0])
    p.route = _channel_route(1.0)
    assert p._roundabout(pose, target, 5.0) == pytest.approx([3.0, 0.0])
    # with no route (the `-no-route` ablation) there is no map to call open ground
    p.route, p.use_route = _channel_route(5.0), False
    assert p._roundabout(pose, target, 5.0) == pytest.approx([3.0, 0.0])


def test_an_aimed_target_does_not_swing_with_the_route_s_staircase() -> None:
    """Open 10 x 6 m site, nothing scanned, route from (1, 1) to (9, 4.3): the 8-connected
    route is a staircase of 0.2 m cells. A robot on the straight line between them, at 120
    points 0.025 m apart: the point 0.7 m along the route swings off the line's bearing by
    up to 0.21 rad and jumps by up to 0.31 rad from one point to the next (each new cell);
    aimed at the farthest vertex in sight within 2 m (`aim`), at most 0.1 rad off and
    0.11 rad a jump (measured: 0.213 / 0.307 against 0.100 / 0.112), and always 0.7 m
    from the robot. Where the route's next 2 m pass a wall's soft margin (a door, a wall
    end: one route cell 6 steps, 1.2-1.7 m, ahead put under soft cover by hand) the point
    is the route's own, as without `aim`."""
    from vtpc.agents.nav.route import SonarRoute

    start, goal = np.array([1.0, 1.0]), np.array([9.0, 4.3])
    u = (goal - start) / np.linalg.norm(goal - start)
    line = math.atan2(u[1], u[0])
    swings: dict[float, tuple[float, float]] = {}
    for aim in (0.0, 2.0):
        route = SonarRoute(
            (1.0, 1.0, 0.0),
            (9.0, 4.3),
            0.25,
            P3DX_SONAR,
            4.0,
            bounds=(0, 0, 10, 6),
            sight_wide=True,
        )
        off = []
        for k in range(120):
            pos = start + 0.025 * k * u
            route.follow(np.array([*pos, 0.0]))
            wp = route.waypoint(pos, 0.7, 3.0, True, aim)
            assert wp is not None
            if aim:
                assert math.dist(wp, pos) == pytest.approx(0.7)
            off.append(math.remainder(math.atan2(wp[1] - pos[1], wp[0] - pos[0]) - line, math.tau))
        swings[aim] = (max(map(abs, off)), max(abs(b - a) for a, b in itertools.pairwise(off)))
    assert swings[0.0][0] > 0.2 and swings[0.0][1] > 0.3, swings
    assert swings[2.0][0] <= 0.1 + 1e-3 and swings[2.0][1] < 0.12, swings
    pos = start + 0.3 * u
    route.follow(np.array([*pos, 0.0]))
    own, aimed = route.waypoint(pos, 0.7, 3.0, True), route.waypoint(pos, 0.7, 3.0, True, 2.0)
    assert own is not None and aimed is not None and not np.allclose(own, aimed)
    cells = route.ds.path(max_len=12)
    route.soft[cells[6]] = 1  # the 7th cell: 6 steps of 0.2-0.28 m along, within 2 m
    again = route.waypoint(pos, 0.7, 3.0, True, 2.0)
    assert again is not None and np.array_equal(again, own)


def test_the_roundabout_turn_rises_and_falls_with_the_crowd() -> None:
    """`_crowd_turn` with dt = 0.05 s: 10 crowded pulses raise the share by 0.05 / 1 s each,
    to 0.5 (0.4 rad of the 0.8); 10 more and it is full (0.8 rad), and stays so; then each
    pulse out of the crowd takes 0.05 / 3 s off: 30 pulses leave 0.5 (0.4 rad), 60 leave 0.
    One pulse out of a crowd, as `_crowded` flickers, costs 0.0133 rad, not the whole turn."""
    from vtpc.agents.planners.nav import NavPlanner
    from vtpc.world import scenario

    p = NavPlanner(scenario.task_for(scenario.load("fig13_crossing"), 0))
    assert (p.dt, p.roundabout, p.roundabout_rise_s, p.roundabout_fall_s) == (0.05, 0.8, 1.0, 3.0)
    turns = [p._crowd_turn(True) for _ in range(10)]
    assert turns[0] == pytest.approx(0.04) and turns[-1] == pytest.approx(0.4)
    assert [p._crowd_turn(True) for _ in range(15)][-1] == pytest.approx(0.8)
    assert p._crowd_turn(False) == pytest.approx(0.8 - 0.8 * 0.05 / 3.0)
    assert [p._crowd_turn(False) for _ in range(29)][-1] == pytest.approx(0.4)
    assert [p._crowd_turn(False) for _ in range(40)][-1] == 0.0


def test_exact_walls_keep_a_channel_the_cell_centres_close() -> None:
    """A channel 0.76 m wide (faces at y = ±0.38, ideal rays): a robot of radius 0.25 fits
    on the cells whose centres are at y = ±0.1 (0.28 m from each face). Discs drawn round
    the wall cells' centres (y = ±0.3) cover those cells and close the channel; discs drawn
    round where the echoes lay (y = ±0.38) leave it open."""
    from vtpc.agents.nav.dstar_lite import INF

    costs = [_scanned_channel_cost(0.38, exact=exact) for exact in (False, True)]
    assert costs[0] == INF and costs[1] < INF, costs


def _scanned_channel_cost(half_width: float, **options: float | bool | None) -> float:
    """Route cost from the origin to (8, 0) along a straight channel |y| < `half_width` [m]
    (the site's bounds, x in [-2, 10]) after ideal-ray scans from x = 0 to 2.9 m on its axis;
    `options` go to SonarRoute."""
    from vtpc.agents.nav.route import SonarRoute
    from vtpc.world import shapes

    bounds = (-2.0, -half_width, 10.0, half_width)
    route = SonarRoute(
        (0, 0, 0),
        (8.0, 0.0),
        0.25,
        P3DX_SONAR,
        4.0,
        bounds=bounds,
        **options,  # type: ignore[arg-type]
    )
    smap = shapes.build_static_map(bounds)
    _scan_from(route.update, smap, [(0.1 * k, 0.0, 0.0) for k in range(30)])
    return float(route.ds.cost())


def test_far_cone_echoes_put_no_wall_across_a_corridor() -> None:
    """In a 1.6 m corridor the front cones' nearest echo is the side walls at the cone's
    edge, 1.9 m ahead. Credited to the arc cell nearest the axis it is a wall across the
    corridor's middle (|y| < 0.5 m); with `sure_range` = 1.2 m a far echo places no new
    wall, and the middle stays clear."""
    from vtpc.agents.nav.route import SonarRoute
    from vtpc.world import shapes

    bounds = (-2.0, -0.8, 10.0, 0.8)
    smap = shapes.build_static_map(bounds)
    middle = []
    for sure in (0.0, 1.2):
        route = SonarRoute(
            (0, 0, 0), (8.0, 0.0), 0.25, P3DX_SONAR, 4.0, CONE, bounds=bounds, sure_range=sure
        )
        _scan_from(route.update, smap, [(0.0, 0.0, 0.0)] * 3, CONE)
        _, j = np.nonzero(route.occupied)
        y = (j + route.j0 + 0.5) * route.res
        middle.append(int(np.sum(np.abs(y) < 0.5)))
    assert middle[0] > 0 and middle[1] == 0, middle


def test_bench_pulse_times_every_pulse_of_each_planner() -> None:
    """`vtpc-bench pulse` times each planner pulse: on clutter seed 1 for 40 ticks, 3 robots
    drive every tick (none reaches in 2 s), so 3 x 40 = 120 samples per planner, all > 0,
    and the first planner's ratio is 1."""
    import subprocess
    import sys

    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "vtpc.tools.bench.cli",
            "pulse",
            "--planners",
            "vtpc-nav,vtpc",
            "--families",
            "clutter",
            "--ticks",
            "40",
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    ).stdout
    rows = [line.split("|")[1:-1] for line in out.splitlines()[2:]]
    assert [(r[0].strip(), r[1].strip(), int(r[2])) for r in rows] == [
        ("vtpc-nav", "clutter", 120),
        ("vtpc", "clutter", 120),
    ], out
    assert float(rows[0][6]) == 1.0 and all(float(r[3]) > 0.0 for r in rows), out


def test_passing_right_is_for_robots_met_lately() -> None:
    """`_vtpc_params`: while the traffic rule yields (10 s after a back-off), VTPC plans
    with the pass-on-the-right share only if a moving echo was tracked within
    `yield_met_s` = 10 s: never met, the plain parameters; met 200 pulses ago (200 x 0.05 =
    10 s), the share; 201 pulses ago (10.05 s), the plain ones again. Not yielding: plain."""
    from vtpc.agents.planners.nav import NavPlanner
    from vtpc.world import scenario

    sc = scenario.load("fig13_crossing")
    p = NavPlanner(scenario.task_for(sc, 0))
    rule = p.traffic
    assert rule is not None and p.yield_met_s == 10.0 and p.dt == 0.05
    assert p.yield_params != p.params
    rule._yield = 5.0  # [s] of passing right left, as after a back-off
    assert rule.yielding
    p._pulse = 1000
    assert p._vtpc_params(rule) is p.params  # no track ever
    p._met = 800
    assert p._vtpc_params(rule) is p.yield_params
    p._met = 799
    assert p._vtpc_params(rule) is p.params
    p._met = 1000
    rule._yield = 0.0
    assert p._vtpc_params(rule) is p.params


def _swap_sweeps(n: int, roundabout: float) -> tuple[float, int, int, list[float]]:
    """The n-robot circle swap (`vtpc-bench scale`'s, seed 1) with `vtpc-nav` turning a
    crowd's target `roundabout` [rad]: (makespan [s], robots reached, collisions, each
    robot's angle [rad] swept about the circle's centre, counterclockwise positive)."""
    from vtpc.agents import planners
    from vtpc.agents.nav.governor import Governed
    from vtpc.agents.planners.nav import NavPlanner
    from vtpc.world import swaps
    from vtpc.world.scenario import loads, task_for
    from vtpc.world.sim import DRIVING, REACHED, World

    sc = loads(swaps.text(n, cluttered=False, max_time=None, seed=1, sonar_model=None))
    w, c = World(sc), sc.bounds[2] / 2
    robots = [planners.make("vtpc-nav", task_for(sc, i, "vtpc-nav")) for i in range(w.n)]
    for r in robots:
        assert isinstance(r, Governed) and isinstance(r.planner, NavPlanner)
        r.planner.roundabout = roundabout
    prev = np.arctan2(w.poses[:, 1] - c, w.poses[:, 0] - c)
    swept, collisions = np.zeros(w.n), 0
    while not w.done() and w.tick < round(sc.max_time / sc.dt):
        scans = w.scans()
        vr, vl = np.zeros(w.n), np.zeros(w.n)
        for i in np.flatnonzero(w.status == DRIVING).tolist():
            vr[i], vl[i], _ = robots[i].step(w.poses[i].copy(), scans[i])
        collisions += len(w.step(vr, vl).collided)
        a = np.arctan2(w.poses[:, 1] - c, w.poses[:, 0] - c)
        swept += np.remainder(a - prev + math.pi, math.tau) - math.pi
        prev = a
    return w.t, int(np.count_nonzero(w.status == REACHED)), collisions, swept.tolist()


def test_a_crowd_swap_turns_into_one_roundabout() -> None:
    """The 16-robot swap (R = 4 m): with the roundabout every robot reaches its goal round
    the centre counterclockwise, the one sense, sweeping pi + GOAL_TURN (the swap's goals are
    turned 0.05 rad past antipodal) = 3.19 rad; without it the crowd packs the centre:
    seed 1 takes 36.85 s with the roundabout, 69.25 s without (ratio 0.53), both with no
    collision. Without it the robots now also pass the centre counterclockwise (keeping
    right on straight aimed targets, `NavPlanner.route_aim`); before the aimed targets some
    swept -(pi - 0.05) = -3.09 and the two runs took 49.8 s and 100.4 s (61.6 s with a
    full turn at every crowded pulse, before `_crowd_turn`; with it 40.3 s while a wall,
    too, blocked only within 0.15 m: `NavPlanner.route_squeeze`)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from vtpc.world.swaps import GOAL_TURN

    # the two runs side by side, each in a spawned worker (as conftest's inproc_runs)
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        runs = list(pool.map(_swap_sweeps, [16, 16], [0.8, 0.0]))
    (t_on, reached_on, coll_on, on), (t_off, reached_off, coll_off, _) = runs
    assert (reached_on, coll_on, reached_off, coll_off) == (16, 0, 16, 0)
    assert on == pytest.approx([math.pi + GOAL_TURN] * 16, abs=0.01)
    assert t_on < 0.65 * t_off, (t_on, t_off)


def test_a_hard_disc_under_the_radius_keeps_a_neck_open() -> None:
    """A channel 0.66 m wide (faces at y = ±0.33, ideal rays, exact walls): the cells
    nearest its middle have their centres at y = ±0.1, 0.23 m from each face, under the
    robot radius (0.25 m): the route is closed. With `hard` = 0.15 m (the radius less half
    a cell; `vtpc-nav` squeezes only transient cells so, `hard_transient`) they are inner
    margin (within radius + `near` = 0.35 m: dear, not blocked), and the route runs through
    the neck."""
    from vtpc.agents.nav.dstar_lite import INF
    from vtpc.agents.nav.grid import SOFT_WEIGHT

    costs = [_scanned_channel_cost(0.33, exact=True, near=0.1, hard=h) for h in (None, 0.15)]
    assert costs[0] == INF and costs[1] < INF, costs
    # the neck is inner margin (NEAR_WEIGHT), dearer than 8 m of plain margin (SOFT_WEIGHT)
    assert costs[1] > 8.0 * SOFT_WEIGHT, costs


@pytest.mark.parametrize("exact", [False, True])
def test_a_transient_cell_blocks_a_smaller_disc_than_a_wall(exact: bool) -> None:
    """With `hard_transient` = 0.15 m (`vtpc-nav`: something that came, another robot) a
    transient cell blocks the cells whose centre lies within 0.15 m of its echo (of its
    centre without `exact`), a wall's the full radius, 0.25 m: the route keeps a way
    between two robots passing in a corridor, not between the posts of a fence. Counted
    against every cell of the window, drawn once for each kind at the same place."""
    from vtpc.agents.nav.route import SonarRoute

    echo = (2.03, 0.41)  # [m] inside cell (10, 2) of the 0.2 m grid
    counts = []
    for transient in (True, False):
        route = SonarRoute(
            (0, 0, 0), (8.0, 0.0), 0.25, P3DX_SONAR, 4.0, exact=exact, hard_transient=0.15
        )
        i, j = 10 - route.i0, 2 - route.j0
        c = i * route.ny + j
        route._px[c], route._py[c] = echo if exact else route._centre(c)
        route._cover(i, j, +1, transient)
        cover = route.hard_t if transient else route.hard
        px, py = float(route._px[c]), float(route._py[c])
        want = {
            k
            for k in range(route.nx * route.ny)
            if math.dist(route._centre(k), (px, py)) <= (0.15 if transient else 0.25) + 1e-9
        }
        got = {k for k, n in enumerate(cover) if n}
        assert got == want, (transient, sorted(got ^ want))
        assert not any(route.hard if transient else route.hard_t)  # the other kind untouched
        counts.append(len(got))
    # round the centre (2.1, 0.5): its neighbours lie 0.2 m off, so 1 cell within 0.15 m and
    # the 5-cell cross within 0.25 (the diagonals lie 0.28 m off); round the echo (2.03,
    # 0.41): the centres (2.1, 0.5) and (2.1, 0.3) lie 0.114 and 0.130 m off, (1.9, 0.5)
    # and (1.9, 0.3) 0.158 and 0.170 m: 2 cells within 0.15, 4 within 0.25
    assert counts == ([2, 4] if exact else [1, 5]), counts


def test_the_governor_lets_a_disc_squeeze_past_an_echo_it_is_already_near() -> None:
    # robot at the origin facing +x, clearance 0.3 (radius 0.25 + margin 0.05), contact 0.28
    # (radius + a squeeze of 0.03; the governor's default is 0.02). An echo 0.05 m ahead and
    # 0.285 m to the left is 0.2894 m away (sqrt(0.05² + 0.285²)): inside the clearance and
    # ahead, so without `contact` going forward is blocked at once; with it, straight on
    # never comes nearer than the 0.285 m abeam, over 0.28: nothing in the way.
    beside = [[0.05, 0.285]]
    assert governor.free_length((0, 0, 0), 0.5, 0.0, beside, 0.3, 1.0, 0.05) == 0.0
    assert governor.free_length((0, 0, 0), 0.5, 0.0, beside, 0.3, 1.0, 0.05, 0.28) == math.inf
    # 0.13 m ahead, 0.27 m to the left: 0.2997 m away, inside; within 0.28 once
    # |dx| < 0.0742 (sqrt(0.28² - 0.27²)), after 0.0558 m. On samples 0.01 m apart (a fifth
    # of the step) the first within is s = 0.06: the disc may go to the one before, 0.05
    nearer = [[0.13, 0.27]]
    assert governor.free_length((0, 0, 0), 0.5, 0.0, nearer, 0.3, 1.0, 0.05, 0.28) == (
        pytest.approx(0.05)
    )
    # already within contact (0.2648 m: 0.05 ahead, 0.26 to the left): no nearer than now,
    # and the first sample on (0.01 m) is nearer, so no way on; reversing moves away from it
    close = [[0.05, 0.26]]
    assert governor.free_length((0, 0, 0), 0.5, 0.0, close, 0.3, 1.0, 0.05, 0.28) == 0.0
    assert governor.free_length((0, 0, 0), -0.5, 0.0, close, 0.3, 1.0, 0.05, 0.28) == math.inf
    # an echo not yet inside the clearance still blocks at the clearance: dead ahead at
    # 0.5 m, the first sample nearer than 0.3 m is s = 0.25 (at s = 0.2 it is exactly 0.3)
    ahead = [[0.5, 0.0]]
    assert governor.free_length((0, 0, 0), 0.5, 0.0, ahead, 0.3, 1.0, 0.05, 0.28) == 0.25
