"""Run metrics (DESIGN.md, "Run record and metrics"): accumulated per tick, written once.

The one home of the accounting: the world server and the in-process runner
(``tools/inproc.py``) both build a ``RunMetrics`` with ``RunMetrics.of`` and call
``account`` after every ``World.step``, so a path length, a clearance or a time to goal is
summed the same way wherever a run happens.

``computational_time_s`` and ``pulse_time_ms`` are the paper's Table III columns: the sum
and the mean of the agent's per-pulse ``compute_s``. ``collision_events`` lists every
collision as it happened: time, robot, the other party (``"robot K"``, ``"mover J"`` or
``"static"``) and whether the robot was driving into it (``at_fault``); ``collisions`` is
their count, and each robot's row counts its own and its at-fault ones.
"""

from __future__ import annotations

import base64
import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from vtpc.protocol.types import FinishReason

if TYPE_CHECKING:
    from vtpc.world.scenario_types import Scenario
    from vtpc.world.sim import StepEvents, World


def _pct(xs: list[float], q: float) -> float:
    return float(np.percentile(xs, q)) if xs else 0.0


@dataclass
class RobotMetrics:
    id: int
    planner: str
    start: tuple[float, float]
    goal: tuple[float, float]
    path_length_m: float = 0.0
    min_clearance_m: float = math.inf
    reached: bool = False
    time_to_goal_s: float | None = None
    collisions: int = 0
    collisions_at_fault: int = 0
    compute_s: list[float] = field(default_factory=list)
    missed_ticks: int = 0

    def outcome(self) -> dict[str, Any]:
        """How the robot's run went (metrics.json's names and order): reached,
        time_to_goal_s, path_length_m, straight_line_m, min_clearance_m, collisions and
        collisions_at_fault."""
        return {
            "reached": self.reached,
            "time_to_goal_s": self.time_to_goal_s,
            "path_length_m": round(self.path_length_m, 6),
            "straight_line_m": round(math.dist(self.start, self.goal), 6),
            "min_clearance_m": round(self.min_clearance_m, 6)
            if math.isfinite(self.min_clearance_m)
            else None,
            "collisions": self.collisions,
            "collisions_at_fault": self.collisions_at_fault,
        }

    def as_dict(self) -> dict[str, Any]:
        """The robot's row of metrics.json: its outcome and its planner's pulse times."""
        c = self.compute_s
        return {
            "id": self.id,
            "planner": self.planner,
            **self.outcome(),
            "computational_time_s": round(float(sum(c)), 6),
            "pulse_time_ms": round(1e3 * float(np.mean(c)), 6) if c else 0.0,
            "pulse_time_p50_ms": round(1e3 * _pct(c, 50), 6),
            "pulse_time_p99_ms": round(1e3 * _pct(c, 99), 6),
            "planner_calls": len(c),
            "missed_ticks": self.missed_ticks,
        }


@dataclass
class RunMetrics:
    scenario: str
    clock: str
    dt: float
    seed: int
    robots: list[RobotMetrics]
    ticks: int = 0
    latency_s: list[float] = field(default_factory=list)
    step_s: list[float] = field(default_factory=list)
    rejected: dict[str, int] = field(default_factory=dict)
    cmd_age_s: list[float] = field(default_factory=list)  # realtime: newest command's age/tick
    missed_deadlines: int = 0  # realtime: ticks the world itself started late
    resends: int = 0  # lockstep: scans sent again because their command was late
    collision_events: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def of(cls, sc: Scenario, clock: str, planner: str | None = None) -> RunMetrics:
        """Empty accumulators for a run of ``sc``; ``planner`` overrides every robot's."""
        return cls(
            scenario=sc.name,
            clock=clock,
            dt=sc.dt,
            seed=sc.seed,
            robots=[
                RobotMetrics(r.id, planner or r.planner, (r.start[0], r.start[1]), r.goal)
                for r in sc.robots
            ],
        )

    def clearance(self, gap_m: np.ndarray) -> None:
        """Take in every robot's gap to anything else, (N,) [m]."""
        for rm, gap in zip(self.robots, gap_m.tolist(), strict=True):
            rm.min_clearance_m = min(rm.min_clearance_m, gap)

    def account(self, w: World, before_xy: np.ndarray, ev: StepEvents) -> None:
        """One ``World.step`` that went from positions ``before_xy`` (N, 2) [m] to ``w``'s,
        with the events it returned: path lengths, clearances, arrivals, collisions."""
        self.ticks = w.tick
        step = np.hypot(*(w.poses[:, :2] - before_xy).T)
        for rm, d in zip(self.robots, step.tolist(), strict=True):
            rm.path_length_m += d
        self.clearance(w.last_clearance)
        for i in ev.reached:
            self.robots[i].reached = True
            self.robots[i].time_to_goal_s = round(w.t, 6)
        for col in ev.collided:
            self.collided(col.index, col.other, col.at_fault, col.t)

    def command(self, index: int, compute_s: float, latency_s: float | None) -> None:
        """Take in an admitted command of robot ``index``: its planner's wall time [s] (a
        value outside [0, 10) s is not believed) and scan-to-command latency [s], if known."""
        if latency_s is not None:
            self.latency_s.append(latency_s)
        if 0.0 <= compute_s < 10.0:
            self.robots[index].compute_s.append(compute_s)

    def outcomes(self) -> list[dict[str, Any]]:
        """Per robot: its id, ``RobotMetrics.outcome`` and ``collided_with`` (the other
        parties, in order): the rows of an in-process run."""
        return [
            {
                "id": rm.id,
                **rm.outcome(),
                "collided_with": [e["other"] for e in self.collision_events if e["robot"] == rm.id],
            }
            for rm in self.robots
        ]

    def collided(self, index: int, other: str, at_fault: bool, t: float) -> None:
        """Record that robot ``index`` (0..N-1) collided with ``other`` at sim time t [s]."""
        rm = self.robots[index]
        rm.collisions += 1
        rm.collisions_at_fault += int(at_fault)
        self.collision_events.append(
            {"t": round(t, 6), "robot": rm.id, "other": other, "at_fault": bool(at_fault)}
        )

    def reject(self, kind: str) -> bool:
        """Count a rejected message; True the first time this kind is seen (log it once)."""
        n = self.rejected.get(kind, 0)
        self.rejected[kind] = n + 1
        return n == 0

    def as_dict(self, wall_time_s: float, finish_reason: FinishReason) -> dict[str, Any]:
        lat = self.latency_s
        return {
            "scenario": self.scenario,
            "clock": self.clock,
            "dt": self.dt,
            "seed": self.seed,
            "ticks": self.ticks,
            "sim_time_s": round(self.ticks * self.dt, 6),
            "wall_time_s": round(wall_time_s, 3),
            "all_reached": all(r.reached for r in self.robots),
            "collisions": len(self.collision_events),
            "collision_events": list(self.collision_events),
            "finish_reason": finish_reason,
            "loop_latency_ms": {
                "p50": round(1e3 * _pct(lat, 50), 4),
                "p99": round(1e3 * _pct(lat, 99), 4),
            },
            "world_step_ms": {
                "p50": round(1e3 * _pct(self.step_s, 50), 4),
                "p99": round(1e3 * _pct(self.step_s, 99), 4),
            },
            "command_age_ms": {
                "p50": round(1e3 * _pct(self.cmd_age_s, 50), 4),
                "p99": round(1e3 * _pct(self.cmd_age_s, 99), 4),
            },
            "missed_deadlines": self.missed_deadlines,
            "scan_resends": self.resends,
            "rejected": dict(sorted(self.rejected.items())),
            "robots": [r.as_dict() for r in self.robots],
        }


def _pack(xs: list[float]) -> str:
    return base64.b64encode(np.asarray(xs, dtype=np.float64).tobytes()).decode()


def _unpack(text: str) -> list[float]:
    xs: list[float] = np.frombuffer(base64.b64decode(text), dtype=np.float64).tolist()
    return xs


_SERIES = ("compute_s", "latency_s", "step_s", "cmd_age_s")


def to_state(rm: RunMetrics) -> dict[str, Any]:
    """A JSON-able snapshot of the accumulators (long float series packed as base64)."""

    def dump(obj: Any) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in fields(obj):
            v = getattr(obj, f.name)
            if f.name in _SERIES:
                out[f.name] = _pack(v)
            elif f.name == "robots":
                out[f.name] = [dump(r) for r in v]
            elif isinstance(v, float) and not math.isfinite(v):
                out[f.name] = None  # min_clearance before the first tick
            else:
                out[f.name] = v
        return out

    return dump(rm)


def from_state(st: dict[str, Any]) -> RunMetrics:
    def load_robot(d: dict[str, Any]) -> RobotMetrics:
        d = dict(d)
        d["compute_s"] = _unpack(d["compute_s"])
        d["start"], d["goal"] = tuple(d["start"]), tuple(d["goal"])
        if d["min_clearance_m"] is None:
            d["min_clearance_m"] = math.inf
        return RobotMetrics(**d)

    d = dict(st)
    d["robots"] = [load_robot(r) for r in d["robots"]]
    for name in ("latency_s", "step_s", "cmd_age_s"):
        d[name] = _unpack(d[name])
    return RunMetrics(**d)
