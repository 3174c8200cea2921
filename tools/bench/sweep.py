"""``vtpc-bench sweep``: experiments over scenarios x ``--set`` values x seeds x planners.

    vtpc-bench sweep SCENARIO... --out DIR [--planners a,b] [--seeds 1-50]
                     [--set robot.max_wheel_speed=0.3,0.5]... [--jobs N | --scheduler ADDR]
                     [--limit K]

SCENARIO: a TOML file, a built-in name or ``family:NAME`` (``sweep_grid`` says what a seed
means for each). Every point of the product runs whole in process (``launch.inproc``, the
same trajectories as a distributed run), --jobs at a time on this machine (the suite's
machinery, ``suite_jobs``) or on a Dask cluster with ``--scheduler tcp://HOST:8786``, with
done/total and the ETA on stderr. DIR gets ``sweep.jsonl`` (the journal: one line per
finished run, so a restart with the same arguments runs only the rest; ``sweep_store``),
``runs.csv`` (one row per run x robot; ``runs.parquet`` too with the ``parquet`` extra),
``sweep.md`` / ``sweep.csv`` (the summary per scenario, settings and planner) and
``sweep.png`` / ``.pdf`` (success per planner, path / straight distribution).

Exit 0 when every run finished without error; 1 when a run raised; 2 for bad arguments (one
line saying which); 130 when interrupted or stopped by ``--limit`` (the journal keeps what
finished: run the same command again to go on).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

from vtpc.tools.bench import sweep_store
from vtpc.tools.bench.dask_jobs import SchedulerError
from vtpc.tools.bench.report import markdown, to_csv
from vtpc.tools.bench.suite import seed_list
from vtpc.tools.bench.suite_jobs import Job, Result, run_all
from vtpc.tools.bench.sweep_grid import SETTINGS_HELP, grid, parse_set
from vtpc.tools.bench.sweep_tables import (
    SUMMARY_COLUMNS,
    rows_of,
    run_columns,
    summary,
    write_parquet,
)
from vtpc.tools.launch.procs import signals_stop
from vtpc.world.scenario import ScenarioError, loads, task_for

HELP = "experiment sweeps: scenarios x --set values x seeds x planners, resumable"
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
NOTES = """\
success: the fraction of runs in which every robot reached its goal. robots reached: of all
robots run. Collisions are the world's (world/sim.py), "at fault" when the robot drove into
the contact. path / straight, path and time to goal: means over the robots that reached.
wall: the runs' wall time, summed (runs of earlier calls of a resumed sweep included).
`runs.csv` has one row per run and robot; `sweep.jsonl` is the journal a restart resumes from.
"""


def _names(text: str) -> list[str]:
    return list(dict.fromkeys(p.strip() for p in text.split(",") if p.strip()))


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenarios",
        nargs="+",
        metavar="SCENARIO",
        help="a TOML file, a built-in name or family:NAME (a suite family)",
    )
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="output folder: sweep.jsonl (the journal), runs.csv, sweep.md/.csv/.png",
    )
    p.add_argument(
        "--planners",
        type=_names,
        default=[],
        metavar="A,B",
        help="every robot runs each in turn (default: each robot its scenario's planner)",
    )
    p.add_argument(
        "--seeds",
        type=seed_list,
        metavar="1-50|1,3",
        help="the scenario's seed field, or a family's generator seed "
        "(default: a file's own seed; a family needs --seeds)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=V1,V2",
        dest="settings",
        help=f"a setting's values, one axis of the product; repeatable. Keys: {SETTINGS_HELP}",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        metavar="N",
        help="worker processes on this machine (default: the CPU count)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="run on this Dask cluster instead (tcp://HOST:8786; the distributed extra; "
        "default: none, --jobs here)",
    )
    p.add_argument(
        "--limit",
        type=int,
        metavar="K",
        help="run at most K of the runs still to do, then stop (run again to go on; default: all)",
    )


def _usage(msg: str) -> int:
    print(f"vtpc-bench sweep: {msg}", file=sys.stderr)
    return EXIT_USAGE


def _check_planners(names: Sequence[str], job: Job) -> None:
    """ValueError naming an unknown planner (tried on the first scenario's robot 0)."""
    from vtpc.agents import planners

    sc = loads(job.text, job.name)
    for pl in names:
        planners.make(pl, task_for(sc, 0, pl))


def cmd_sweep(args: argparse.Namespace) -> int:
    if args.jobs < 1 or (args.limit is not None and args.limit < 0):
        return _usage("--jobs must be >= 1 and --limit >= 0")
    try:
        axes = parse_set(args.settings)
        points = grid(args.scenarios, args.seeds, axes, args.planners)
        _check_planners(args.planners, points[0][1])
    except (ScenarioError, ValueError) as e:
        return _usage(str(e).splitlines()[0])
    out: Path = args.out
    keys = [run.key(sweep_store.digest(job.text)) for run, job in points]
    finished = sweep_store.read(out)
    left = [i for i, k in enumerate(keys) if k not in finished]
    todo = left if args.limit is None else left[: args.limit]
    where = args.scheduler or f"{args.jobs} local workers"
    print(
        f"sweep: {len(points)} runs, {len(points) - len(left)} finished before (skipped), "
        f"{len(todo)} to run on {where}",
        file=sys.stderr,
        flush=True,
    )
    with signals_stop() as stop, sweep_store.Journal(out) as journal:

        def keep(i: int, res: Result) -> None:
            finished[keys[todo[i]]] = res
            journal.add(keys[todo[i]], res)

        t0 = time.monotonic()
        try:
            _, complete = run_all(
                [points[i][1] for i in todo],
                args.jobs,
                stop,
                label="sweep",
                skipped=len(points) - len(left),
                total=len(points),
                on_result=keep,
                scheduler=args.scheduler,
            )
        except SchedulerError as e:
            return _usage(str(e))
        wall = time.monotonic() - t0
    results = [finished.get(k) for k in keys]
    rows = [
        row
        for i, ((run, job), res) in enumerate(zip(points, results, strict=True))
        if res is not None
        for row in rows_of(i, run, job, res)
    ]
    ran = sum(r is not None for r in results)
    note = f"{ran} of {len(points)} runs finished ({len(todo)} in this call, {wall:.1f} s)"
    write_report(out, args, [k for k, _ in axes], rows, note)
    print(markdown(summary(rows), SUMMARY_COLUMNS), end="")
    print(f"sweep: {note}; wrote {out}/runs.csv, sweep.md, sweep.csv, sweep.png", file=sys.stderr)
    if stop.is_set() or not complete or ran < len(points):
        return stop.exit_code(EXIT_INTERRUPTED)  # 143 after SIGTERM
    return EXIT_FAILED if any(r.get("error") for r in rows) else EXIT_OK


def write_report(
    out: Path,
    args: argparse.Namespace,
    setting_keys: Sequence[str],
    rows: Sequence[dict[str, Any]],
    note: str,
) -> None:
    """runs.csv (+ .parquet), sweep.md, sweep.csv and sweep.png / .pdf from ``rows``."""
    from vtpc.tools.viz.charts import sweep as sweep_chart

    columns = run_columns(setting_keys)
    (out / "runs.csv").write_text(to_csv(rows, columns))
    write_parquet(rows, columns, out / "runs.parquet")
    table = summary(rows)
    cmd = " ".join(["vtpc-bench sweep", *args.scenarios, *_flags(args)])
    head = (
        f"# vtpc-bench sweep\n\n`{cmd}`\n\n{datetime.now():%Y-%m-%d %H:%M}, {platform.node()}: "
        f"{os.cpu_count()} CPUs; {note}.\n\n"
    )
    (out / "sweep.md").write_text(head + markdown(table, SUMMARY_COLUMNS) + "\n" + NOTES)
    (out / "sweep.csv").write_text(to_csv(table, SUMMARY_COLUMNS))
    # the picture: per settings and planner, over all scenarios (their "all" rows) if several
    many = len({r["scenario"] for r in rows}) > 1
    shown = [t for t in table if t["scenario"] == "all" or not many]
    ratios: dict[tuple[str, str], list[float]] = {}
    for r in rows:
        if r.get("reached") and r.get("path_ratio") is not None:
            ratios.setdefault((_group(r["settings"]), r["planner"]), []).append(r["path_ratio"])
    sweep_chart(
        list(dict.fromkeys(_group(t["settings"]) for t in shown)),
        list(dict.fromkeys(t["planner"] for t in shown)),
        {(_group(t["settings"]), t["planner"]): t["success"] for t in shown},
        ratios,
        out / "sweep.png",
        f"vtpc-bench sweep: {', '.join(args.scenarios)}",
    )


def _group(settings: str) -> str:
    """A settings combination as the picture's group label: one line per key."""
    return settings.replace(",", "\n") or "all runs"


def _flags(args: argparse.Namespace) -> list[str]:
    parts = ["--out", str(args.out)]
    if args.planners:
        parts += ["--planners", ",".join(args.planners)]
    if args.seeds:
        parts += ["--seeds", ",".join(map(str, args.seeds))]
    for s in args.settings:
        parts += ["--set", s]
    return parts
