"""The tables of ``vtpc-bench suite``: one row per robot run (``suite_runs.csv``) and one
per family x planner with an ``all`` row per planner (``suite.md``, ``suite.csv``), their
columns and the notes under them."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from vtpc.tools.bench.report import Column
from vtpc.tools.bench.suite_jobs import Job
from vtpc.world.scenario import loads

FAMILY_COLUMNS = (
    Column("family", "family", 0),
    Column("planner", "planner", 0),
    Column("scenarios", "scenarios", 0),
    Column("success", "success", 2),
    Column("reached", "robots reached", 0),
    Column("robots", "robots", 0),
    Column("collisions_at_fault", "collisions at fault", 0),
    Column("collisions_other", "collisions not at fault", 0),
    Column("path_ratio", "path / straight", 3),
    Column("time_to_goal_s", "time to goal [s]", 1),
    Column("errors", "errors", 0),
    Column("wall_s", "wall [s]", 1),
)
# What one robot's run decided: the per-robot columns of the suite's and the sweep's tables.
OUTCOME_COLUMNS = (
    Column("reached", "reached", 0),
    Column("time_to_goal_s", "time to goal [s]", 2),
    Column("path_length_m", "path [m]", 3),
    Column("straight_line_m", "straight [m]", 3),
    Column("path_ratio", "path / straight", 3),
    Column("collisions", "collisions", 0),
    Column("collisions_at_fault", "at fault", 0),
    Column("collided_with", "collided with", 0),
    Column("min_clearance_m", "min clearance [m]", 3),
    Column("finish", "finish", 0, left=True),
    Column("sim_time_s", "sim time [s]", 1),
)
RUN_COLUMNS = (
    Column("family", "family", 0),
    Column("seed", "seed", 0),
    Column("scenario", "scenario", 0),
    Column("planner", "planner", 0),
    Column("robot", "robot", 0),
    *OUTCOME_COLUMNS,
    Column("wall_s", "wall [s]", 1),
    Column("error", "error", 0),
)


def run_rows(jobs: Sequence[Job], results: Sequence[dict[str, Any] | None]) -> list[dict[str, Any]]:
    """One row per (scenario, planner, robot) that ran."""
    rows = []
    for job, res in zip(jobs, results, strict=True):
        if res is not None:
            base = {"family": job.family, "seed": job.seed, "scenario": job.name}
            rows += robot_rows({**base, "planner": job.planner}, job, res)
    return rows


def robot_rows(base: dict[str, Any], job: Job, res: dict[str, Any]) -> list[dict[str, Any]]:
    """``base`` (the columns that name the run) and each robot's outcome in ``res``, the
    job's result; a run that raised gives each robot of the scenario its error."""
    if "error" in res:
        sc = loads(job.text, job.name)
        return [{**base, "robot": r.id, "reached": False, "error": res["error"]} for r in sc.robots]
    rows = []
    for r in res["robots"]:
        ratio = r["path_length_m"] / r["straight_line_m"] if r["straight_line_m"] > 0 else None
        rows.append(
            {
                **base,
                "robot": r["id"],
                **{k: r[k] for k in ("reached", "time_to_goal_s", "path_length_m")},
                **{k: r[k] for k in ("straight_line_m", "collisions", "collisions_at_fault")},
                "path_ratio": round(ratio, 4) if ratio is not None else None,
                "collided_with": ";".join(r["collided_with"]),
                "min_clearance_m": r["min_clearance_m"],
                "finish": res["finish"],
                "sim_time_s": res["sim_time_s"],
                "wall_s": res["wall_s"],
            }
        )
    return rows


def outcomes(rows: Sequence[dict[str, Any]], run: str = "scenario") -> dict[str, Any]:
    """What a group of per-robot rows adds up to; a run is the rows sharing the ``run`` key:
    how many runs, the fraction in which every robot reached, the robots reached, the
    collisions at fault and not, the means over the robots that reached (path / straight,
    path length, time to goal), the runs that raised, their wall time summed."""
    by_run: dict[Any, list[dict[str, Any]]] = {}
    for r in rows:
        by_run.setdefault(r[run], []).append(r)
    arrived = [r for r in rows if r["reached"]]

    def mean(key: str) -> float | None:
        vals = [r[key] for r in arrived if r.get(key) is not None]
        return round(sum(vals) / len(vals), 4) if vals else None

    fault = sum(int(r.get("collisions_at_fault") or 0) for r in rows)
    return {
        "runs": len(by_run),
        "success": round(
            sum(all(r["reached"] for r in rs) for rs in by_run.values()) / len(by_run), 4
        )
        if by_run
        else 0.0,
        "reached": len(arrived),
        "robots": len(rows),
        "collisions_at_fault": fault,
        "collisions_other": sum(int(r.get("collisions") or 0) for r in rows) - fault,
        "path_ratio": mean("path_ratio"),
        "path_length_m": mean("path_length_m"),
        "time_to_goal_s": mean("time_to_goal_s"),
        "errors": len({r[run] for r in rows if r.get("error")}),
        "wall_s": round(sum({r[run]: r.get("wall_s") or 0.0 for r in rows}.values()), 1),
    }


def summarise(family: str, planner: str, rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """A family x planner row from its per-robot rows (a run: a scenario)."""
    o = outcomes(rows)
    return {"family": family, "planner": planner, "scenarios": o.pop("runs"), **o}


def family_rows(
    fams: Sequence[str], planner_names: Sequence[str], runs: Sequence[dict[str, Any]]
) -> list[dict[str, Any]]:
    """Per family and planner (planners side by side), then an ``all`` row per planner."""
    out = []
    for fam in [*fams, "all"]:
        for pl in planner_names:
            rows = [r for r in runs if r["planner"] == pl and fam in ("all", r["family"])]
            if rows:
                out.append(summarise(fam, pl, rows))
    return out


NOTES = """\
success: the fraction of scenarios in which every robot reached its goal. robots reached:
robots that reached, of all robots run. Collisions are the world's (world/sim.py): a robot's
disc overlapping anything ends its run; "at fault" when its own velocity had a component
toward the contact, "not at fault" when it was hit standing or turning. path / straight and
time to goal: means over the robots that reached. wall: the in-process runs' wall time, summed.
Every scenario names no planner and keeps the loader's robot defaults (`world.scenario`); the
planner column is the one every robot ran. The scenarios are in `scenarios/` (run one with
`vtpc-run scenarios/NAME.toml --planner P`); `suite_runs.csv` has one row per robot.
"""
