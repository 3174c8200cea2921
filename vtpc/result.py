"""What ``vtpc.run`` returns: a run's per-robot rows and events as plain frozen dataclasses.

The rows carry metrics.json's names and units (DESIGN.md, "Run record and metrics"), so a
result reads the same whether the run was in-process or distributed; only the planner's
timings (``computational_time_s``, ``pulse_time_ms``) are measured by distributed runs alone
(an agent times its own pulses; the in-process runner does not), and are None otherwise.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class RobotRow:
    """How one robot's run went."""

    id: int
    planner: str
    reached: bool
    time_to_goal_s: float | None  # [s] sim time; None: not reached
    path_length_m: float  # [m] driven
    straight_line_m: float  # [m] start to goal
    min_clearance_m: float | None  # [m] smallest gap between its disc and anything else
    collisions: int
    collisions_at_fault: int  # those it was driving into
    missed_ticks: int = 0  # ticks the world went on without its command
    computational_time_s: float | None = None  # [s] planner + controller, summed (Table III)
    pulse_time_ms: float | None = None  # [ms] the same, mean per pulse (Table III)


@dataclass(frozen=True)
class Reached:
    """Robot ``robot`` reached its goal at sim time ``t`` [s]."""

    t: float
    robot: int


@dataclass(frozen=True)
class Collision:
    """Robot ``robot`` touched ``other`` ("robot K", "mover J" or "static") at sim time
    ``t`` [s]; ``at_fault``: it was driving into it."""

    t: float
    robot: int
    other: str
    at_fault: bool


Event = Reached | Collision


@dataclass(frozen=True)
class RunResult:
    """One run: its scenario, how it ended, one row per robot (in the scenario's order) and
    its events in time order. ``run_dir``: the run folder of a distributed run
    (metrics.json, trajectory.jsonl, logs/), None in-process. ``raw``: the runner's own
    dict (metrics.json for a distributed run), for what the rows leave out (loop latency)."""

    scenario: str
    seed: int
    distributed: bool
    finish_reason: str  # "all_done" | "max_time" | "interrupted"
    ticks: int
    sim_time_s: float  # [s]
    wall_time_s: float  # [s]
    robots: tuple[RobotRow, ...]
    events: tuple[Event, ...]
    run_dir: Path | None = None
    raw: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def all_reached(self) -> bool:
        return all(r.reached for r in self.robots)

    @property
    def collisions(self) -> tuple[Collision, ...]:
        return tuple(e for e in self.events if isinstance(e, Collision))

    @property
    def success(self) -> float:
        """The share of robots that reached their goal, 0..1."""
        return sum(r.reached for r in self.robots) / len(self.robots) if self.robots else 0.0

    def robot(self, robot_id: int) -> RobotRow:
        for r in self.robots:
            if r.id == robot_id:
                return r
        raise KeyError(f"{self.scenario} has no robot {robot_id}")

    def rows(self) -> list[dict[str, Any]]:
        """One dict per robot, ``RobotRow``'s fields in order."""
        return [dataclasses.asdict(r) for r in self.robots]

    def table(self) -> dict[str, list[Any]]:
        """The rows as columns: ``{"id": [0, 1], "reached": [True, True], ...}``."""
        names = [f.name for f in dataclasses.fields(RobotRow)]
        return {n: [getattr(r, n) for r in self.robots] for n in names}

    def to_pandas(self) -> Any:
        """The rows as a ``pandas.DataFrame`` (the ``pandas`` extra: ``pip install
        'vtpc[pandas]'``)."""
        try:
            import pandas as pd  # type: ignore[import-untyped]  # pandas ships no stubs
        except ImportError:
            raise ImportError(
                "RunResult.to_pandas needs pandas: pip install 'vtpc[pandas]'"
            ) from None
        return pd.DataFrame(self.table())


def _row(d: Mapping[str, Any], planner: str) -> RobotRow:
    return RobotRow(
        id=d["id"],
        planner=planner,
        reached=d["reached"],
        time_to_goal_s=d["time_to_goal_s"],
        path_length_m=d["path_length_m"],
        straight_line_m=d["straight_line_m"],
        min_clearance_m=d["min_clearance_m"],
        collisions=d["collisions"],
        collisions_at_fault=d["collisions_at_fault"],
        missed_ticks=d.get("missed_ticks", 0),
        computational_time_s=d.get("computational_time_s"),
        pulse_time_ms=d.get("pulse_time_ms"),
    )


def _events(rows: Iterable[RobotRow], collisions: Iterable[Mapping[str, Any]]) -> tuple[Event, ...]:
    out: list[Event] = [
        Reached(r.time_to_goal_s, r.id) for r in rows if r.time_to_goal_s is not None
    ]
    out += [Collision(c["t"], c["robot"], c["other"], c["at_fault"]) for c in collisions]
    return tuple(sorted(out, key=lambda e: e.t))  # stable: a tick's arrivals before its contacts


def from_metrics(metrics: Mapping[str, Any], run_dir: Path) -> RunResult:
    """The result of a distributed run from its metrics.json."""
    rows = tuple(_row(d, d["planner"]) for d in metrics["robots"])
    return RunResult(
        scenario=metrics["scenario"],
        seed=metrics["seed"],
        distributed=True,
        finish_reason=metrics["finish_reason"],
        ticks=metrics["ticks"],
        sim_time_s=metrics["sim_time_s"],
        wall_time_s=metrics["wall_time_s"],
        robots=rows,
        events=_events(rows, metrics["collision_events"]),
        run_dir=run_dir,
        raw=metrics,
    )


def from_inproc(
    run: Mapping[str, Any], scenario: str, seed: int, planners: Iterable[str]
) -> RunResult:
    """The result of ``tools.launch.inproc.run``; ``planners``: each robot's, in order (its
    rows do not name them)."""
    rows = tuple(_row(d, p) for d, p in zip(run["robots"], planners, strict=True))
    return RunResult(
        scenario=scenario,
        seed=seed,
        distributed=False,
        finish_reason=run["finish"],
        ticks=run["ticks"],
        sim_time_s=run["sim_time_s"],
        wall_time_s=run["wall_s"],
        robots=rows,
        events=_events(rows, run["collision_events"]),
        raw=run,
    )
