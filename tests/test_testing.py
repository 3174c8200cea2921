"""The pytest plugin ``vtpc.testing`` (entry point ``pytest11``): its assertion messages, and
its ``fleet`` fixture used from a scratch project that knows nothing of this repository."""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path

import pytest

from vtpc.result import Collision, Reached, RobotRow, RunResult
from vtpc.testing import (
    assert_all_reached,
    assert_clearance_at_least,
    assert_no_collision_at_fault,
    assert_time_to_goal_at_most,
)


def _row(rid: int, reached: bool, clear: float, collisions: int = 0, fault: int = 0) -> RobotRow:
    return RobotRow(
        id=rid,
        planner="vtpc",
        reached=reached,
        time_to_goal_s=40.0 + rid if reached else None,
        path_length_m=12.5,
        straight_line_m=20.0,
        min_clearance_m=clear,
        collisions=collisions,
        collisions_at_fault=fault,
    )


RES = RunResult(
    scenario="crossing",
    seed=7,
    distributed=True,
    finish_reason="all_done",
    ticks=900,
    sim_time_s=45.0,
    wall_time_s=3.0,
    robots=(_row(0, True, 0.12), _row(1, False, 0.0, 1, 1), _row(2, False, 0.0, 1)),
    events=(
        Collision(12.5, 1, "robot 2", True),
        Collision(12.5, 2, "robot 1", False),
        Reached(40.0, 0),
    ),
    run_dir=Path("/runs/x"),
)
HEAD = "crossing seed 7, all_done at 45 s (run folder /runs/x): "


def _message(check: Callable[..., None], *args: float) -> str:
    with pytest.raises(AssertionError, match=re.escape(HEAD)) as err:  # every one names the run
        check(RES, *args)
    return str(err.value)


def test_each_helper_names_the_robots_that_fail_it() -> None:
    assert _message(assert_all_reached) == HEAD + (
        "2 of 3 robots did not reach their goal\n"
        "  robot 1 (vtpc): drove 12.50 m of 20.00 m straight, 1 collision\n"
        "  robot 2 (vtpc): drove 12.50 m of 20.00 m straight, 1 collision"
    )
    assert _message(assert_no_collision_at_fault) == HEAD + (
        "1 collision at fault\n  robot 1 drove into robot 2 at t = 12.5 s"
    )  # robot 2 was hit: not its fault
    assert _message(assert_clearance_at_least, 0.1) == HEAD + (
        "2 robots came closer than 0.1 m to something\n"
        "  robot 1: smallest gap 0.0 m\n  robot 2: smallest gap 0.0 m"
    )
    assert _message(assert_time_to_goal_at_most, 30.0) == HEAD + (
        "3 robots took longer than 30 s to reach the goal\n"
        "  robot 0: 40 s\n  robot 1: not reached\n  robot 2: not reached"
    )


def test_the_helpers_pass_a_run_that_meets_them() -> None:
    ok = RunResult("one", 0, False, "all_done", 10, 0.5, 0.1, (_row(0, True, 0.12),), ())
    assert_all_reached(ok)
    assert_no_collision_at_fault(ok)
    assert_clearance_at_least(ok, 0.12)  # at least: 0.12 m passes
    assert_time_to_goal_at_most(ok, 40.0)  # robot 0 reached at 40 s


SCRATCH = """
from vtpc.testing import (
    assert_all_reached, assert_clearance_at_least, assert_no_collision_at_fault,
    assert_time_to_goal_at_most,
)

def test_crossing_in_process(fleet):
    result = fleet("fig13_crossing", planner="vtpc")
    assert_all_reached(result)
    assert_no_collision_at_fault(result)
    assert_time_to_goal_at_most(result, 60.0)

def test_crossing_across_processes(fleet, tmp_path):
    result = fleet("fig13_crossing", distributed=True, max_time=5.0)
    assert result.distributed and result.run_dir.parent == tmp_path
    assert result.finish_reason == "max_time" and result.ticks == 100

def test_crossing_keeps_its_distance(fleet):
    assert_clearance_at_least(fleet("fig13_crossing"), 0.1)
"""


def test_a_scratch_project_uses_the_fleet_fixture(tmp_path: Path) -> None:
    (tmp_path / "test_my_fleet.py").write_text(textwrap.dedent(SCRATCH))
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_my_fleet.py"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    out = done.stdout
    assert done.returncode == 1, out + done.stderr  # the third test fails, on purpose
    assert "1 failed, 2 passed" in out
    # fig13's robot 0 passes 0.064 m from an obstacle (its in-process row)
    assert "fig13_crossing seed 13, all_done at 50.75 s: 1 robot came closer than 0.1 m" in out
    assert "robot 0: smallest gap 0.06412 m" in out
