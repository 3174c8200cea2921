"""Run metrics' one accounting (world/metrics.py), as the world server and the in-process
runner both use it: ``RunMetrics.account`` after each ``World.step``."""

from __future__ import annotations

import math

import numpy as np

from vtpc.world import families
from vtpc.world.metrics import RunMetrics
from vtpc.world.scenario import loads
from vtpc.world.sim import REACHED, Collision, StepEvents, World

# One kinematic robot 1 m from the left and the bottom walls, heading +x at a goal 0.1 m
# ahead: both wheels at 0.5 m/s move it 0.5 * 0.05 = 0.025 m a tick, 4 ticks to the goal.
STRAIGHT = """
name = "straight"
dt = 0.05
bounds = [0.0, 0.0, 10.0, 4.0]
[robot]
dynamics = "kinematic"
goal_tolerance = 0.01
[[robots]]
id = 3
start = [1.0, 1.0, 0.0]
goal = [1.1, 1.0]
"""


def test_account_sums_the_path_and_takes_the_time_to_goal() -> None:
    sc = loads(STRAIGHT)
    w = World(sc)
    rm = RunMetrics.of(sc, "lockstep")
    for _ in range(4):
        before = w.poses[:, :2].copy()
        rm.account(w, before, w.step(np.array([0.5]), np.array([0.5])))
    assert w.status[0] == REACHED and rm.ticks == 4
    (row,) = rm.outcomes()
    assert row["id"] == 3 and row["reached"] and row["time_to_goal_s"] == 0.2  # 4 x 0.05 s
    assert row["path_length_m"] == 0.1  # 4 x 0.025 m
    assert row["straight_line_m"] == 0.1
    # the disc (radius 0.25 m) stays 1 m above the bottom wall: a 0.75 m gap
    assert row["min_clearance_m"] == 0.75
    assert row["collisions"] == 0 and row["collided_with"] == []


def test_outcomes_count_each_collision_and_its_fault() -> None:
    sc = loads(families.text("door", 1))  # door_s1: 2 robots
    rm = RunMetrics.of(sc, "lockstep")
    w = World(sc)
    ev = StepEvents(reached=[0], collided=[Collision(1, "static", True, 3.0)])
    w.tick = 250  # 12.5 s at dt 0.05
    rm.account(w, w.poses[:, :2].copy(), ev)
    rows = rm.outcomes()
    assert [r["reached"] for r in rows] == [True, False]
    assert rows[0]["time_to_goal_s"] == 12.5 and rows[1]["time_to_goal_s"] is None
    assert [(r["collisions"], r["collisions_at_fault"]) for r in rows] == [(0, 0), (1, 1)]
    assert rows[1]["collided_with"] == ["static"] and rows[0]["path_length_m"] == 0.0
    r0 = sc.robots[0]
    assert rows[0]["straight_line_m"] == round(math.dist(r0.start[:2], r0.goal), 6)
    assert rm.as_dict(1.0, "all_done")["collision_events"] == [
        {"t": 3.0, "robot": sc.robots[1].id, "other": "static", "at_fault": True}
    ]


def test_a_command_counts_its_pulse_and_latency_when_believable() -> None:
    rm = RunMetrics.of(loads(STRAIGHT), "lockstep", planner="apf")
    rm.command(0, 0.002, 0.0005)
    rm.command(0, 12.0, None)  # 12 s for one pulse: not believed, not counted
    rm.command(0, -1.0, 0.001)
    row = rm.as_dict(1.0, "all_done")["robots"][0]
    assert row["planner"] == "apf" and row["planner_calls"] == 1
    assert row["computational_time_s"] == 0.002 and row["pulse_time_ms"] == 2.0
    assert rm.latency_s == [0.0005, 0.001]
