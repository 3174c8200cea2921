"""Moving obstacles: invariants over long runs, determinism, scripted legs, the checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from vtpc.world import shapes
from vtpc.world.movers import MARGIN, GapField, Movers, check, simulate
from vtpc.world.scenario_types import Mover

# A 12 m x 10 m room with a bit of everything: a rotated box, a thick wall reaching the
# boundary, a thin diagonal wall, a box and a pillar.
ROOM = shapes.build_static_map(
    (0.0, 0.0, 12.0, 10.0),
    [((5.0, 5.0), (2.0, 1.0), 0.3), ((9.0, 3.0), (1.0, 2.0), 0.0)],
    [([(2.0, 0.0), (2.0, 6.0)], 0.2), ([(6.0, 8.0), (10.0, 9.0)], 0.1)],
    [((7.0, 8.0), 0.5)],
)
DT = 0.05  # [s]


def _gaps(track: np.ndarray, radius: float) -> np.ndarray:
    """(T,) exact gap [m] of a mover's disc to the static map along its track (T, 2)."""
    return shapes.clearance(track, np.full(track.shape[0], radius), ROOM)


def _walker(
    start: tuple[float, float], waypoints: list[tuple[float, float]], *, loop: bool
) -> Mover:
    """A scripted mover: a 0.2 m disc at 0.5 m/s along ``waypoints`` from ``start``."""
    return Mover(
        radius=0.2, start=start, max_speed=0.5, motion="waypoints", waypoints=waypoints, loop=loop
    )


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(-(2**63), 2**63 - 1),
    x=st.floats(0.5, 11.5),
    y=st.floats(0.5, 9.5),
    radius=st.floats(0.15, 0.45),
    speed=st.floats(0.05, 1.5),
)
def test_random_movers_stay_in_their_area_and_clear_of_obstacles(
    seed: int, x: float, y: float, radius: float, speed: float
) -> None:
    area = (0.0, 0.0, 12.0, 10.0) if x < 6.0 else (5.0, 1.0, 11.5, 9.5)  # whole room or a box
    mover = Mover(radius=radius, start=(x, y), max_speed=speed, area=area)
    assume(not check([mover], ROOM))  # a start the file checks would accept
    small = Mover(radius=0.2, start=(3.0, 3.0), max_speed=0.4, area=(2.5, 2.5, 4.5, 4.5))
    track = simulate([mover, small], ROOM, seed, DT, 2000)  # 100 s
    for k, spec in enumerate((mover, small)):
        xy = track[:, k]
        assert np.all(_gaps(xy, spec.radius) > 0.0), "a mover touched the static map"
        assert spec.area is not None
        ax0, ay0, ax1, ay1 = spec.area
        assert np.all((xy[:, 0] - spec.radius >= ax0) & (xy[:, 0] + spec.radius <= ax1))
        assert np.all((xy[:, 1] - spec.radius >= ay0) & (xy[:, 1] + spec.radius <= ay1))
        step = np.hypot(*np.diff(xy, axis=0).T)
        assert step.max() <= spec.max_speed * DT + 1e-12  # never faster than max_speed
        assert step.sum() > 0.2 * spec.max_speed * 100.0 * 0.5  # and it does move
    assert np.all(_gaps(track[:, 0], radius) > MARGIN - 1e-9)  # the gap it promises


def test_same_seed_same_trajectory_other_seed_other_trajectory() -> None:
    specs = [
        Mover(radius=0.3, start=(4.0, 2.0), max_speed=0.5, area=(0.0, 0.0, 12.0, 10.0)),
        Mover(radius=0.3, start=(8.0, 5.0), max_speed=0.8, area=(6.0, 2.0, 11.0, 9.0)),
    ]
    a = simulate(specs, ROOM, 7, DT, 600)
    b = simulate(specs, ROOM, 7, DT, 600)
    c = simulate(specs, ROOM, 8, DT, 600)
    assert np.array_equal(a, b)
    assert not np.allclose(a[-1], c[-1])


def test_a_movers_motion_does_not_depend_on_the_others() -> None:
    # mover i draws from its own stream: adding a second mover leaves the first unchanged
    first = Mover(radius=0.3, start=(4.0, 2.0), max_speed=0.5, area=(0.0, 0.0, 12.0, 10.0))
    other = Mover(radius=0.3, start=(8.0, 5.0), max_speed=0.8, area=(6.0, 2.0, 11.0, 9.0))
    alone = simulate([first], ROOM, 3, DT, 400)
    both = simulate([first, other], ROOM, 3, DT, 400)
    assert np.array_equal(alone[:, 0], both[:, 0])


def test_state_round_trip_continues_identically() -> None:
    specs = [
        Mover(radius=0.3, start=(4.0, 2.0), max_speed=0.5, area=(0.0, 0.0, 12.0, 10.0)),
        Mover(
            radius=0.2,
            start=(1.0, 8.0),
            max_speed=0.5,
            motion="waypoints",
            waypoints=[(1.0, 9.0), (3.0, 9.0)],
        ),
    ]
    a = Movers(specs, ROOM, 5)
    for _ in range(100):
        a.step(DT)
    b = Movers(specs, ROOM, 99)  # another seed, then the saved state
    b.set_state(a.get_state())
    for _ in range(200):
        a.step(DT)
        b.step(DT)
    assert np.array_equal(a.positions, b.positions)


def test_waypoints_legs_at_max_speed_and_loop() -> None:
    # 0.5 m/s for 0.1 s ticks = 0.05 m a tick: 20 ticks to (1, 8) -> (1, 9), 1 m.
    mover = _walker((1.0, 8.0), [(1.0, 9.0), (3.0, 9.0)], loop=True)
    tr = simulate([mover], ROOM, 0, 0.1, 120)[:, 0]
    assert tr[10] == pytest.approx((1.0, 8.5))
    assert tr[20] == pytest.approx((1.0, 9.0))
    assert tr[60] == pytest.approx((3.0, 9.0))  # +2 m along y = 9
    # looping: back to the first way-point, (3, 9) -> (1, 9) is 2 m, another 40 ticks
    assert tr[100] == pytest.approx((1.0, 9.0))
    assert tr[110] == pytest.approx((1.5, 9.0))  # and round again
    assert np.hypot(*np.diff(tr, axis=0).T).max() == pytest.approx(0.05)


def test_waypoints_without_loop_stop_at_the_last_point() -> None:
    mover = _walker((1.0, 8.0), [(1.0, 9.0)], loop=False)
    tr = simulate([mover], ROOM, 0, 0.1, 50)[:, 0]
    assert tr[20] == pytest.approx((1.0, 9.0))
    assert np.array_equal(tr[20:], np.repeat(tr[20:21], 31, axis=0))


def test_single_point_loop_does_not_hang() -> None:
    mover = _walker((1.0, 8.0), [(1.0, 8.0)], loop=True)
    tr = simulate([mover], ROOM, 0, 0.1, 5)[:, 0]
    assert np.array_equal(tr, np.full((6, 2), (1.0, 8.0)))


def test_a_scripted_leg_through_a_wall_waits_in_front_of_it_and_is_reported() -> None:
    # (1, 3) -> (3, 3) crosses the wall x = 2 (faces at 1.9 and 2.1)
    mover = _walker((1.0, 3.0), [(3.0, 3.0)], loop=False)
    problems = check([mover], ROOM)
    assert len(problems) == 1 and problems[0].startswith("$.movers[0].waypoints[0]: ")
    tr = simulate([mover], ROOM, 0, DT, 200)[:, 0]
    assert np.all(_gaps(tr, 0.2) > MARGIN)
    assert tr[-1, 0] < 1.9 - 0.2  # stopped on its side of the wall
    # ... in front of it: it walked the leg up to the wall (0.675 m) rather than never moving
    assert tr[-1, 0] > 1.9 - 0.2 - 0.1 and tr[-1, 1] == pytest.approx(3.0)


def test_check_reports_bad_starts_and_areas_by_field() -> None:
    inside = Mover(radius=0.3, start=(5.0, 5.0), max_speed=0.5, area=(0.0, 0.0, 12.0, 10.0))
    outside = Mover(radius=0.3, start=(1.0, 1.0), max_speed=0.5, area=(6.0, 2.0, 11.0, 9.0))
    tiny = Mover(radius=0.3, start=(1.0, 1.0), max_speed=0.5, area=(0.5, 0.5, 1.0, 1.0))
    out = check([inside, outside, tiny], ROOM)
    assert [p.split(":")[0] for p in out] == [
        "$.movers[0].start",
        "$.movers[1].start",
        "$.movers[2].area",
    ]
    assert "inside or touching an obstacle" in out[0]
    assert "inside its area" in out[1]


def test_boxed_in_mover_waits_instead_of_jumping() -> None:
    # an area just larger than the disc: almost no step is free, none may leave it
    mover = Mover(radius=0.3, start=(4.0, 8.0), max_speed=1.0, area=(3.69, 7.69, 4.31, 8.31))
    tr = simulate([mover], ROOM, 1, DT, 300)[:, 0]
    assert np.all(np.abs(tr - (4.0, 8.0)) <= 0.01 + 1e-12)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.floats(-1.0, 13.0), st.floats(-1.0, 11.0)), min_size=1, max_size=50))
def test_gap_field_never_overestimates(points: list[tuple[float, float]]) -> None:
    field = _FIELD
    xy = np.array(points)
    exact = shapes.clearance(xy, 0.0, ROOM)
    low = np.array([field.at(x, y) for x, y in points])
    assert np.all(low <= exact + 1e-12)
    inside = np.isfinite(low)
    # at most one cell diagonal too low (see GapField)
    assert np.all(exact[inside] - low[inside] <= field.cell * math.sqrt(2) + 1e-12)


_FIELD = GapField(ROOM, (0.0, 0.0, 12.0, 10.0))
