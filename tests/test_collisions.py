"""Collisions told honestly (issue 12 item 4): each one with its time, the other party and
whether the robot was driving into it, in the world, metrics.json, the console table, the
finish line, paths.png and the in-process runner."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from vtpc.tools.launch import inproc
from vtpc.tools.launch.procs import script
from vtpc.tools.launch.table import finish_text, table
from vtpc.tools.viz.plot import MapFrame, collision_points
from vtpc.world.metrics import RobotMetrics, RunMetrics, from_state, to_state
from vtpc.world.scenario import loads
from vtpc.world.sim import COLLIDED, World

HEAD_ON = """
name = "head_on"
bounds = [0.0, 0.0, 10.0, 4.0]
[robot]
dynamics = "kinematic"
[[robots]]
id = 0
start = [1.0, 2.0, 0.0]
goal = [9.0, 2.0]
[[robots]]
id = 7
start = [2.01, 2.0, 3.14159]
goal = [0.5, 0.5]
"""

# A robot whose goal lies 0.1 m in front of a wall, closer than its own 0.25 m radius: the
# vtpc planner drives it into the wall (a static collision, at fault) once the safety governor,
# which would stop it short, is switched off.
INTO_THE_WALL = """
name = "into_the_wall"
description = "goal 0.1 m before a wall: reaching it means driving into the wall"
dt = 0.05
max_time = 40.0
seed = 1
bounds = [0.0, 0.0, 10.0, 4.0]
[robot]
planner = "vtpc"
governor = false
[[robots]]
id = 0
start = [1.0, 2.0, 0.0]
goal = [7.9, 2.0]
[[walls]]
points = [[8.05, 0.5], [8.05, 3.5]]
thickness = 0.1
"""


def test_the_robot_standing_still_is_not_at_fault() -> None:
    w = World(loads(HEAD_ON))
    events = []
    for _ in range(40):
        # robot 0 drives at 0.5 m/s toward robot 7, which stands still
        events += w.step(np.array([0.5, 0.0]), np.array([0.5, 0.0])).collided
        if w.done():
            break
    # gap 1.01 - 0.5 = 0.51 m closes by 0.025 m a tick: 0.01 m left after 20, -0.015 after 21
    assert w.tick == 21 and list(w.status) == [COLLIDED, COLLIDED]
    by_robot = {w.ids[c.index]: c for c in events}
    assert set(by_robot) == {0, 7}
    assert by_robot[0].other == "robot 7" and by_robot[0].at_fault
    assert by_robot[7].other == "robot 0" and not by_robot[7].at_fault
    assert by_robot[0].t == by_robot[7].t == 1.05  # 21 x 0.05 s


def test_metrics_record_every_collision_and_survive_a_checkpoint() -> None:
    rm = RunMetrics(
        "s", "lockstep", 0.05, 1, [RobotMetrics(i, "vtpc", (0, 0), (1, 1)) for i in (0, 2)]
    )
    rm.collided(0, "robot 2", True, 12.3)
    rm.collided(1, "robot 0", False, 12.3)
    for d in (
        rm.as_dict(1.0, "all_done"),
        from_state(json.loads(json.dumps(to_state(rm)))).as_dict(1.0, "all_done"),
    ):
        assert d["collisions"] == 2
        assert d["collision_events"] == [
            {"t": 12.3, "robot": 0, "other": "robot 2", "at_fault": True},
            {"t": 12.3, "robot": 2, "other": "robot 0", "at_fault": False},
        ]
        rows = {r["id"]: r for r in d["robots"]}
        assert (rows[0]["collisions"], rows[0]["collisions_at_fault"]) == (1, 1)
        assert (rows[2]["collisions"], rows[2]["collisions_at_fault"]) == (1, 0)


def _fake(events: list[dict[str, Any]]) -> dict[str, Any]:
    robots = []
    for rid in (0, 2, 3):
        mine = [e for e in events if e["robot"] == rid]
        robots.append(
            {
                "id": rid,
                "planner": "vtpc",
                "reached": not mine,
                "path_length_m": 5.0,
                "computational_time_s": 0.01,
                "pulse_time_ms": 0.1,
                "pulse_time_p50_ms": 0.1,
                "pulse_time_p99_ms": 0.2,
                "time_to_goal_s": None if mine else 12.0,
                "min_clearance_m": -0.01 if mine else 0.3,
                "collisions": len(mine),
                "collisions_at_fault": sum(e["at_fault"] for e in mine),
                "missed_ticks": 0,
            }
        )
    return {
        "scenario": "s",
        "ticks": 246,
        "sim_time_s": 12.3,
        "wall_time_s": 1.0,
        "finish_reason": "all_done",
        "collisions": len(events),
        "collision_events": events,
        "loop_latency_ms": {"p50": 0.5, "p99": 1.0},
        "robots": robots,
    }


def test_finish_line_and_table_name_the_collisions() -> None:
    events = [
        {"t": 12.3, "robot": 0, "other": "robot 2", "at_fault": True},
        {"t": 12.3, "robot": 2, "other": "robot 0", "at_fault": False},
    ]
    m = _fake(events)
    assert finish_text(m) == "all_done, 2 collisions (1 at fault)"
    text = table(m)
    head, _, row0, row2, row3, *rest = text.splitlines()
    assert head.endswith("collided")
    assert row0.split()[2] == "NO" and row0.endswith("robot 2, at fault")
    assert row2.endswith("robot 0, hit")
    assert row3.split()[2] == "yes" and row3.endswith("-")
    assert rest[0].startswith("legend: robot: its id; planner:") and "at fault" in " ".join(rest)
    assert "(all_done, 2 collisions (1 at fault))" in rest[-1]
    clean = _fake([])
    assert finish_text(clean) == "all_done"
    assert table(clean).splitlines()[-1].count("(all_done)") == 1


def test_inproc_counts_the_at_fault_collisions() -> None:
    res = inproc.run(loads(INTO_THE_WALL))
    assert res["collisions"] == 1 and res["collisions_at_fault"] == 1
    assert res["reached"] == 0 and res["finish"] == "all_done"
    for key in ("n", "ticks", "sim_time_s", "wall_s", "success", "path_m_mean", "min_clearance_m"):
        assert key in res  # the other keys stay (a suite builds on them)


def test_vtpc_run_reports_a_collision_with_a_wall(tmp_path: Path) -> None:
    scen = tmp_path / "into_the_wall.toml"
    scen.write_text(INTO_THE_WALL)
    out = tmp_path / "run"
    done = subprocess.run(
        [script("vtpc-run"), str(scen), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 1, done.stderr  # the robot did not reach: exit 1
    m = json.loads((out / "metrics.json").read_text())
    assert m["finish_reason"] == "all_done" and m["collisions"] == 1
    (event,) = m["collision_events"]
    assert event["robot"] == 0 and event["other"] == "static" and event["at_fault"] is True
    assert event["t"] == m["sim_time_s"]  # the run ended when its only robot collided
    (row,) = m["robots"]
    assert row["collisions"] == 1 and row["collisions_at_fault"] == 1 and not row["reached"]
    assert "(all_done, 1 collision (1 at fault))" in done.stdout
    assert "static, at fault" in done.stdout
    # paths.png: a red X where the robot was at that time (its last pose: it stopped there)
    ((x, y),) = collision_points(out, 0.05)
    last = json.loads((out / "trajectory.jsonl").read_text().splitlines()[-1])
    assert (x, y) == tuple(last["robots"][0]["pose"][:2])
    img = Image.open(out / "paths.png").convert("RGB")
    frame = MapFrame(loads(INTO_THE_WALL).bounds)  # where draw put the map (test_figures.py)
    # a 10 x 4 m map at 40 px/m, two 50 px margins, the 150 px legend panel right of it
    assert img.size == frame.size == (10 * 40 + 2 * 50 + 150, 4 * 40 + 2 * 50)
    col, row = frame.pixel(x, y)
    assert img.getpixel((int(col), int(row))) == (220, 0, 0)  # the X's red, palette.RED
    assert (out / "paths.pdf").read_bytes()[:5] == b"%PDF-"  # and the vector copy beside it
