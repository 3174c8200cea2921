"""The tables of ``vtpc-bench sweep``: ``runs.csv`` (and ``runs.parquet``), one row per
(run, robot), and the summary, one row per (scenario, settings, planner) with an ``all`` row
per (settings, planner) when the sweep has several scenarios (``sweep.md``, ``sweep.csv``).

``runs.csv`` holds only what the run decides (no wall time), so a resumed sweep's file is
byte for byte an uninterrupted one's; the wall times are in the summary.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from vtpc.tools.bench.report import Column
from vtpc.tools.bench.suite_jobs import Job
from vtpc.tools.bench.suite_tables import OUTCOME_COLUMNS, outcomes, robot_rows
from vtpc.tools.bench.sweep_grid import Run
from vtpc.world.scenario import loads

HEAD_COLUMNS = (
    Column("scenario", "scenario", 0, left=True),
    Column("name", "name", 0, left=True),
    Column("seed", "seed", 0),
)
ROBOT_COLUMNS = (
    Column("planner", "planner", 0, left=True),
    Column("robot", "robot", 0),
    *OUTCOME_COLUMNS,
    Column("error", "error", 0),
)
SUMMARY_COLUMNS = (
    Column("scenario", "scenario", 0, left=True),
    Column("settings", "settings", 0, left=True),
    Column("planner", "planner", 0, left=True),
    Column("runs", "runs", 0),
    Column("success", "success", 2),
    Column("reached", "robots reached", 0),
    Column("robots", "robots", 0),
    Column("collisions_at_fault", "collisions at fault", 0),
    Column("collisions_other", "collisions not at fault", 0),
    Column("path_ratio", "path / straight", 3),
    Column("path_length_m", "path [m]", 2),
    Column("time_to_goal_s", "time to goal [s]", 1),
    Column("errors", "errors", 0),
    Column("wall_s", "wall [s]", 1),
)


def run_columns(setting_keys: Sequence[str]) -> tuple[Column, ...]:
    """``runs.csv``'s columns: the run's scenario and seed, one column per ``--set`` key
    (named as the key), then the robot's outcome."""
    return (*HEAD_COLUMNS, *(Column(k, k, 3) for k in setting_keys), *ROBOT_COLUMNS)


def rows_of(index: int, run: Run, job: Job, res: dict[str, Any]) -> list[dict[str, Any]]:
    """The per-robot rows of the sweep's run ``index``; ``planner`` is the one every robot
    ran, or each robot's own when the sweep named none."""
    base = {"run": index, "scenario": run.scenario, "name": job.name, "seed": run.seed}
    settings = ",".join(f"{k}={v}" for k, v in run.settings)
    base |= {**dict(run.values), "settings": settings, "planner": run.planner}
    rows = robot_rows(base, job, res)
    if not run.planner:
        own = {r.id: r.planner for r in loads(job.text, job.name).robots}
        rows = [{**r, "planner": own[r["robot"]]} for r in rows]
    return rows


def summary(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per scenario, settings and planner (in the sweep's order), then, with several
    scenarios, ``all`` of them per settings and planner; a run is one ``run`` index."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["scenario"], r["settings"], r["planner"]), []).append(r)
    if len({r["scenario"] for r in rows}) > 1:
        for r in rows:
            groups.setdefault(("all", r["settings"], r["planner"]), []).append(r)
    return [
        {"scenario": s, "settings": st, "planner": pl, **outcomes(rs, run="run")}
        for (s, st, pl), rs in groups.items()
    ]


def write_parquet(rows: Sequence[dict[str, Any]], columns: Sequence[Column], path: Path) -> bool:
    """``rows`` as a Parquet file of ``columns`` if pyarrow (the ``parquet`` extra) is
    installed; False if it is not."""
    try:
        import pyarrow as pa  # type: ignore[import-untyped]  # pyarrow ships no type hints
        import pyarrow.parquet as pq  # type: ignore[import-untyped]
    except ImportError:
        return False
    table = pa.table({c.key: [r.get(c.key) for r in rows] for c in columns})
    pq.write_table(table, path)
    return True
