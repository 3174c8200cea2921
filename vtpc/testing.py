"""vtpc's pytest plugin (entry point ``pytest11``): scripted multi-robot tests in a few lines.

    from vtpc.testing import assert_all_reached, assert_no_collision_at_fault

    def test_my_planner_crosses(fleet):
        result = fleet("fig13_crossing", planner="mypkg.planner:Mine")
        assert_all_reached(result)
        assert_no_collision_at_fault(result)

``fleet(scenario, planner=None, seed=None, distributed=None, **overrides)`` is ``vtpc.run``
(vtpc/api.py) with the test's own run folders: in-process by default, real world and agent
processes on free loopback ports with ``distributed=True`` or, for every call of a session,
``pytest --vtpc-distributed``. The helpers raise AssertionError with one line per robot
at fault, naming the scenario and, distributed, the run folder with the logs.

Loaded by every pytest run where vtpc is installed, so nothing is imported until a test
asks for ``fleet``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from vtpc.result import RunResult
    from vtpc.world.scenario_types import Scenario

DISTRIBUTED = "--vtpc-distributed"


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.getgroup("vtpc").addoption(
        DISTRIBUTED,
        action="store_true",
        help="run every `fleet(...)` of the session as real world and agent processes",
    )


class Fleet:
    """The ``fleet`` fixture: call it to run a scenario (``vtpc.run``'s arguments)."""

    def __init__(self, tmp: Path, distributed: bool) -> None:
        self.tmp = tmp
        self.distributed = distributed  # the default of each call (--vtpc-distributed)
        self.results: list[RunResult] = []  # every run of the test, in order

    def __call__(
        self,
        scenario: str | Path | Scenario,
        planner: str | None = None,
        seed: int | None = None,
        distributed: bool | None = None,
        **overrides: object,
    ) -> RunResult:
        from vtpc.api import run

        dist = self.distributed if distributed is None else distributed
        out = self.tmp / f"run{len(self.results)}" if dist else None
        res = run(scenario, planner, seed, dist, out=out, **overrides)
        self.results.append(res)
        return res


@pytest.fixture
def fleet(request: pytest.FixtureRequest, tmp_path: Path) -> Fleet:
    """Runs scenarios for this test and returns their ``RunResult``s (vtpc/testing.py)."""
    return Fleet(tmp_path, bool(request.config.getoption(DISTRIBUTED)))


# --- assertions ------------------------------------------------------------------------------


def _n(count: int, noun: str) -> str:
    """``1 robot``, ``2 robots``."""
    return f"{count} {noun}{'' if count == 1 else 's'}"


def _fail(res: RunResult, what: str, lines: list[str]) -> None:
    where = f" (run folder {res.run_dir})" if res.run_dir is not None else ""
    head = f"{res.scenario} seed {res.seed}, {res.finish_reason} at {res.sim_time_s:g} s{where}"
    raise AssertionError("\n".join([f"{head}: {what}", *(f"  {ln}" for ln in lines)]))


def assert_all_reached(res: RunResult) -> None:
    """Every robot reached its goal."""
    __tracebackhide__ = True
    late = [r for r in res.robots if not r.reached]
    if late:
        _fail(
            res,
            f"{len(late)} of {_n(len(res.robots), 'robot')} did not reach their goal",
            [
                f"robot {r.id} ({r.planner}): drove {r.path_length_m:.2f} m of "
                f"{r.straight_line_m:.2f} m straight, {_n(r.collisions, 'collision')}"
                for r in late
            ],
        )


def assert_no_collision_at_fault(res: RunResult) -> None:
    """No robot drove into anything (being hit by another robot or a mover is not its fault)."""
    __tracebackhide__ = True
    fault = [c for c in res.collisions if c.at_fault]
    if fault:
        _fail(
            res,
            f"{_n(len(fault), 'collision')} at fault",
            [f"robot {c.robot} drove into {c.other} at t = {c.t:g} s" for c in fault],
        )


def assert_clearance_at_least(res: RunResult, gap_m: float) -> None:
    """Every robot kept at least ``gap_m`` [m] between its disc and anything else."""
    __tracebackhide__ = True
    close = [r for r in res.robots if r.min_clearance_m is None or r.min_clearance_m < gap_m]
    if close:
        _fail(
            res,
            f"{_n(len(close), 'robot')} came closer than {gap_m:g} m to something",
            [f"robot {r.id}: smallest gap {r.min_clearance_m} m" for r in close],
        )


def assert_time_to_goal_at_most(res: RunResult, limit_s: float) -> None:
    """Every robot reached its goal within ``limit_s`` [s] of sim time."""
    __tracebackhide__ = True
    slow = [r for r in res.robots if r.time_to_goal_s is None or r.time_to_goal_s > limit_s]
    if slow:
        _fail(
            res,
            f"{_n(len(slow), 'robot')} took longer than {limit_s:g} s to reach the goal",
            [
                f"robot {r.id}: "
                + (f"{r.time_to_goal_s:g} s" if r.time_to_goal_s is not None else "not reached")
                for r in slow
            ],
        )
