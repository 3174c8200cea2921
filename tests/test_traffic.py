"""The fleet traffic rule (agents/traffic.py) and the pass-on-the-right share in vtpc.plan:
exact numbers on hand-made echoes, invariants under hypothesis, and in-process circle swaps
that collide without the rule and succeed with it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.conftest import inproc_runs
from vtpc.agents import traffic, vtpc
from vtpc.agents.traffic import Gaps, TrafficParams, TrafficRule, gaps
from vtpc.world import generate, swaps
from vtpc.world.scenario import loads, task_for
from vtpc.world.scenario_types import Scenario

R = 0.25  # [m] robot radius in these tests
VMAX = 0.5  # [m/s]
DT = 0.05  # [s]


def rule(seed: int = 3, robot: int = 0, **kw: object) -> TrafficRule:
    return TrafficRule(R, VMAX, DT, seed, robot, TrafficParams(**kw))  # type: ignore[arg-type]


# --- gaps ------------------------------------------------------------------------------------


def test_gaps_exact() -> None:
    pts = [
        (1.0, 0.0),  # in the lane ahead: 1.0 - 0.25 = 0.75
        (-0.5, 0.1),  # in the lane behind: 0.5 - 0.25 = 0.25
        (0.3, 0.4),  # beside, ahead of the centre: hypot = 0.5, 0.5 - 0.25 = 0.25
        (0.0, 0.3),  # exactly abeam (x = 0): neither ahead nor behind, not counted
        (-0.48, -0.36),  # beside and behind: hypot = 0.6, 0.6 - 0.25 = 0.35
    ]
    assert gaps((0.0, 0.0, 0.0), pts, R) == Gaps(0.75, 0.25, 0.25, 0.35)
    # the same scene turned by +90 degrees about (1, 1): the gaps are body-frame
    # (without the abeam point: rotated, its x is a rounding error of either sign)
    turned = [(1.0 - y, 1.0 + x) for x, y in pts if x != 0.0]
    g = gaps((1.0, 1.0, math.pi / 2), turned, R)
    assert (g.front, g.rear, g.side, g.rear_side) == pytest.approx(
        (0.75, 0.25, 0.25, 0.35), abs=1e-12
    )
    assert gaps((0.0, 0.0, 0.0), np.zeros((0, 2)), R) == Gaps(*[math.inf] * 4)


# --- the governor ----------------------------------------------------------------------------


def test_nothing_near_leaves_the_controller_alone() -> None:
    r = rule()
    assert r.apply((0, 0, 0), [(3.0, 0.0), (-3.0, 0.5)], 0.4, 0.3) == (0.4, 0.3)
    assert not r.yielding and r.backoffs == 0


def test_lane_gap_scales_the_forward_part_only() -> None:
    # lane gap 0.275 m: k = (0.275 - 0.05) / (0.5 - 0.05) = 0.5
    r = rule()
    vr, vl = r.apply((0, 0, 0), [(0.525, 0.0)], 0.5, 0.3)
    # v = (0.5 + 0.3) / 2 * 0.5 = 0.2, turn = (0.5 - 0.3) / 2 = 0.1 -> (0.3, 0.1)
    assert (vr, vl) == pytest.approx((0.3, 0.1), abs=1e-12)
    # at the stop gap the robot turns in place: v = 0, turn kept
    vr, vl = rule().apply((0, 0, 0), [(0.3, 0.0)], 0.5, 0.3)
    assert (vr, vl) == pytest.approx((0.1, -0.1), abs=1e-12)


def test_side_gap_ahead_slows_a_robot_squeezed_from_the_side() -> None:
    # a neighbour's echo beside and ahead at gap 0.11 m: k = (0.11 - 0.06) / (0.16 - 0.06) = 0.5
    # the echo 0.36 m from the centre at bearing 1.2 rad (69 deg): x = 0.130 > 0, ahead of
    # the centre; |y| = 0.336 > R, outside the lane
    x, y = 0.36 * math.cos(1.2), 0.36 * math.sin(1.2)
    assert x > 0 and y > R
    vr, vl = rule().apply((0.0, 0.0, 0.0), [(x, y)], 0.4, 0.4)
    assert (vr, vl) == pytest.approx((0.2, 0.2), abs=1e-12)


def test_side_points_stand_in_for_the_side_test_only() -> None:
    """`vtpc-nav` gives the side-ahead test its moving echoes only: the echo of the test
    above, a wall beside the robot, no longer slows it when the moving echoes are none, and
    the lane test still reads every echo (lane gap 0.275 m: k = 0.5, as above)."""
    x, y = 0.36 * math.cos(1.2), 0.36 * math.sin(1.2)  # side gap 0.11 m: k = 0.5 if read
    assert rule().apply((0, 0, 0), [(x, y)], 0.4, 0.4, np.zeros((0, 2))) == (0.4, 0.4)
    # the same echo among the moving ones slows it as before
    assert rule().apply((0, 0, 0), [(x, y)], 0.4, 0.4, [(x, y)]) == pytest.approx((0.2, 0.2))
    vr, vl = rule().apply((0, 0, 0), [(0.525, 0.0), (x, y)], 0.5, 0.3, np.zeros((0, 2)))
    assert (vr, vl) == pytest.approx((0.3, 0.1), abs=1e-12)


# --- back-off --------------------------------------------------------------------------------


def _patience(seed: int, robot: int) -> float:
    """The first patience a rule draws: uniform(0.5, 3.0) from default_rng([seed, robot])."""
    return float(np.random.default_rng([seed, robot]).uniform(0.5, 3.0))


def test_held_for_its_patience_it_backs_off_then_yields() -> None:
    r = rule(seed=3, robot=5)
    wall = [(0.28, 0.0)]  # lane gap 0.03 m < stop gap: held, k = 0
    held = math.ceil(_patience(3, 5) / DT - 1e-9)  # pulses until held time >= patience
    for i in range(held - 1):
        assert r.apply((0, 0, 0), wall, 0.5, 0.5) == (0.0, 0.0), i
    assert r.backoffs == 0 and not r.yielding
    r.apply((0, 0, 0), wall, 0.5, 0.5)  # the pulse that runs out of patience
    assert r.backoffs == 1 and r.yielding
    # next pulse: straight back at backoff_speed * vmax = 0.5 * 0.5 = 0.25 m/s, nothing behind
    assert r.apply((0, 0, 0), wall, 0.5, 0.5) == (-0.25, -0.25)


def test_a_robot_stalled_after_the_rule_backs_off_after_its_patience() -> None:
    """Nothing near, but every pulse `stalled` (the governor, after the rule, holds the
    robot at a wall end): the commands pass unchanged until the held time reaches the
    patience, and the robot backs off as if the rule itself held it."""
    r = rule(seed=3, robot=5)
    held = math.ceil(_patience(3, 5) / DT - 1e-9)
    for i in range(held - 1):
        assert r.apply((0, 0, 0), [(3.0, 0.0)], 0.5, 0.5, None, True) == (0.5, 0.5), i
    assert r.backoffs == 0
    r.apply((0, 0, 0), [(3.0, 0.0)], 0.5, 0.5, None, True)
    assert r.backoffs == 1 and r.yielding
    assert r.apply((0, 0, 0), [(3.0, 0.0)], 0.5, 0.5) == (-0.25, -0.25)
    # one pulse not stalled in between starts the count again
    r2 = rule(seed=3, robot=5)
    for _ in range(held - 1):
        r2.apply((0, 0, 0), [(3.0, 0.0)], 0.5, 0.5, None, True)
    r2.apply((0, 0, 0), [(3.0, 0.0)], 0.5, 0.5)
    r2.apply((0, 0, 0), [(3.0, 0.0)], 0.5, 0.5, None, True)
    assert r2.backoffs == 0


def test_no_back_off_into_something_behind() -> None:
    r = rule(seed=1, robot=0)
    # held in front, and an echo 0.1 m behind the disc (< stop gap + 0.1 = 0.15 m)
    scene = [(0.28, 0.0), (-0.35, 0.0)]
    out = [r.apply((0, 0, 0), scene, 0.5, 0.5) for _ in range(200)]  # 10 s, patience <= 3 s
    assert r.backoffs >= 1  # it tried ...
    assert all(vr >= 0.0 and vl >= 0.0 for vr, vl in out)  # ... and never reversed
    # nor crept forward: the front echo is inside the stop gap (k = 0) and the controller
    # asked for no turn (0.5, 0.5), so every pulse is a standstill
    assert all(o == (0.0, 0.0) for o in out)


def test_back_off_slows_for_a_neighbour_behind_and_beside() -> None:
    # held in front; a neighbour's echo behind-right at gap 0.11 m (hypot 0.36 m, outside
    # the lane): the reverse is scaled by (0.11 - 0.06) / (0.16 - 0.06) = 0.5 -> -0.125 m/s
    x, y = -0.36 * math.cos(1.2), -0.36 * math.sin(1.2)
    r = rule(seed=3, robot=5)
    scene = [(0.28, 0.0), (x, y)]
    while not r.backoffs:
        r.apply((0, 0, 0), scene, 0.5, 0.5)
    assert r.apply((0, 0, 0), scene, 0.5, 0.5) == pytest.approx((-0.125, -0.125), abs=1e-12)
    # touching (gap below side_stop): no reverse at all, the back-off is given up
    x, y = -0.3 * math.cos(1.2), -0.3 * math.sin(1.2)  # gap 0.05 m
    r = rule(seed=3, robot=5)
    scene = [(0.28, 0.0), (x, y)]
    out = [r.apply((0, 0, 0), scene, 0.5, 0.5) for _ in range(200)]
    assert r.backoffs >= 1 and all(vr >= 0.0 and vl >= 0.0 for vr, vl in out)
    assert all(o == (0.0, 0.0) for o in out)  # held in front too: a standstill throughout


def test_patience_is_seeded_per_robot() -> None:
    wall = [(0.28, 0.0)]

    def first_backoff(seed: int, robot: int) -> int:
        r = rule(seed=seed, robot=robot)
        for i in range(200):
            r.apply((0, 0, 0), wall, 0.5, 0.5)
            if r.backoffs:
                return i
        raise AssertionError("never backed off")

    assert first_backoff(7, 2) == first_backoff(7, 2)  # deterministic
    assert len({first_backoff(7, k) for k in range(6)}) > 1  # but robots differ
    # each robot's first back-off comes on the pulse its own [seed, robot] patience runs out
    for k in range(6):
        assert first_backoff(7, k) == math.ceil(_patience(7, k) / DT - 1e-9) - 1, k


@settings(max_examples=300, deadline=None)
@given(
    pose=st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-10, 10)),
    pts=st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), max_size=16),
    speeds=st.lists(st.tuples(st.floats(0, VMAX), st.floats(0, VMAX)), min_size=1, max_size=80),
)
def test_output_stays_within_the_wheel_limit(
    pose: tuple[float, float, float],
    pts: list[tuple[float, float]],
    speeds: list[tuple[float, float]],
) -> None:
    r = rule()
    world_pts = [(pose[0] + x, pose[1] + y) for x, y in pts]
    for vr, vl in speeds:
        out = r.apply(pose, world_pts, vr, vl)
        assert all(math.isfinite(v) and abs(v) <= VMAX + 1e-12 for v in out)


def test_params_are_checked() -> None:
    with pytest.raises(ValueError, match="stop_gap"):
        TrafficParams(stop_gap=0.6)
    with pytest.raises(ValueError, match="patience"):
        TrafficParams(patience=(0.0, 1.0))
    with pytest.raises(ValueError, match="radius"):
        TrafficRule(0.0, VMAX, DT, 0, 0)


# --- pass on the right in vtpc.plan -----------------------------------------------------------


def test_vortex_adds_a_rightward_share_for_lane_echoes_only() -> None:
    sonar = [(0.0, 0.0, 0.0), (0.0, 0.0, math.pi / 2)]  # one beam ahead, one to the left
    pose, goal = (0.0, 0.0, 0.0), (10.0, 0.0)
    # echo at (0.5, 0): Rob = 0.5, weight 1 / Rob^3 = 8; radial push (-0.5 * 8, 0) = (-4, 0)
    ahead = [0.5, 9.0]
    plain = vtpc.plan(pose, goal, ahead, sonar, 4.0, vtpc.VtpcParams())
    assert plain.f_rep.tolist() == pytest.approx([-4.0, 0.0])
    p = vtpc.VtpcParams(vortex=1.0, vortex_ahead=1.05, vortex_half_width=0.35)
    turned = vtpc.plan(pose, goal, ahead, sonar, 4.0, p)
    # + vortex * (p - x) turned +90 deg: (0, -0.5) * 8 = (0, -4), i.e. to the robot's right
    assert turned.f_rep.tolist() == pytest.approx([-4.0, -4.0])
    # an echo beside the robot, (0, 0.5), is outside the lane: the same push with and
    # without (goal (0, 10) so that the echo is inside the target circle and repels)
    beside = [9.0, 0.5]
    a = vtpc.plan(pose, (0.0, 10.0), beside, sonar, 4.0, vtpc.VtpcParams())
    b = vtpc.plan(pose, (0.0, 10.0), beside, sonar, 4.0, p)
    assert a.f_rep.tolist() == b.f_rep.tolist() == pytest.approx([0.0, -4.0])


# --- the rule end to end, in process (the distributed run is tests/test_scale.py) ------------


def _swap(n: int, traffic_on: bool, paper: bool = False) -> Scenario:
    """The bench's n-robot circle swap, to the bench's time limit, for a run with World +
    planners in one process (tools/launch/inproc.py: the world server's lockstep);
    ``paper``: in the paper's model (pure kinematics, exact rays, no safety governor), else
    the P3-DX's."""
    text = swaps.text(n, cluttered=False, max_time=None, traffic=traffic_on)
    text = text.replace('planner = "vtpc-nav"', 'planner = "vtpc"')  # the rule on the paper's
    if paper:
        text = text.replace('dynamics = "p3dx"', 'dynamics = "kinematic"')
        text = text.replace("governor = true", "governor = false")
        text = text.replace('sonar_model = "cone"', 'sonar_model = "ray"')
    sc = loads(text)
    assert all(r.traffic == traffic_on for r in sc.robots)
    assert all((r.dynamics == "kinematic") == paper for r in sc.robots)
    return sc


def test_circle_swap_of_8_collides_without_the_rule_and_succeeds_with_it() -> None:
    # (reached, collided) of each run; the four run together (conftest's inproc_runs)
    (off_paper, on_paper, on, off) = [
        (row["reached"], row["collisions"])
        for row in inproc_runs(
            [
                _swap(8, traffic_on=False, paper=True),
                _swap(8, traffic_on=True, paper=True),
                _swap(8, traffic_on=True),
                _swap(8, traffic_on=False),
            ]
        )
    ]
    # the paper's planner alone, in the paper's model: collisions
    assert off_paper[1] > 0
    assert on_paper == (8, 0)  # every robot reached, none collided
    assert on == (8, 0)  # and under the P3-DX models (the default)
    # there, 30 deg cones and braking let the planner alone through too (measured: 69.5 s)
    assert off == (8, 0)


def test_traffic_flag_reaches_the_task() -> None:
    sc = loads(generate.dumps(generate.circle(2, 4.0, seed=9)))
    t = task_for(sc, 1)
    assert t.params.traffic is True and t.params.traffic_seed == 9
    # and off when the scenario says so: the flag is carried, not always on
    off = task_for(loads(generate.dumps(generate.circle(2, 4.0, seed=9, traffic=False))), 1)
    assert off.params.traffic is False and off.params.traffic_seed == 9
    assert traffic.TrafficParams().vortex > 0  # the share the planner switches on
