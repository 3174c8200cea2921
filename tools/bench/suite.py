"""``vtpc-bench suite``: every scenario family (world/families.py) x seeds x planners.

    vtpc-bench suite --out DIR [--families a,b] [--seeds 1-6] [--planners a,b] [--jobs N]
                     [--distributed K]

Each (scenario, planner) pair runs whole in one worker of a process pool (``suite_jobs``:
tools/launch/inproc.py, the world and every robot's planner in lockstep without Zenoh, the
same trajectories as a distributed run), --jobs of them at a time. DIR gets
``scenarios/NAME.toml`` (any of them runs with ``vtpc-run``), ``suite.md`` and ``suite.csv``
(one row per family x planner and an ``all`` row per planner), ``suite_runs.csv`` (one row
per scenario x planner x robot; the tables: ``suite_tables``) and ``suite.png`` (per-family
success per planner). ``--distributed K`` then runs K of the pairs, evenly spaced over the
list, through ``tools.launch.run.run_scenario`` (one ``vtpc-world`` and one ``vtpc-agent``
process per robot over Zenoh) and checks that every robot's reached, collided, time to goal
and path length equal the in-process run's.

Exit 0 when every run finished and the distributed sample matched; 1 otherwise (a planner's
failures are results, not errors); 130 when interrupted.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import sys
import threading
import time
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

from vtpc.tools.bench.report import markdown, to_csv
from vtpc.tools.bench.suite_jobs import Job, make_jobs, run_all
from vtpc.tools.bench.suite_tables import FAMILY_COLUMNS, NOTES, RUN_COLUMNS, family_rows, run_rows
from vtpc.tools.launch.procs import signals_stop
from vtpc.world import families
from vtpc.world.scenario import loads, task_for
from vtpc.world.scenario_types import RobotDefaults

HELP = "the generated scenario families x planners, in process and in parallel"
DEFAULT_SEEDS = "1-6"  # 11 families x 6 seeds = 66 scenarios
BASELINES = ("vtpc", "dstar")  # the paper's planner and the sonar-map baseline
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
PATH_TOL = 2e-6  # [m] both sides round path lengths to 1e-6 m


def default_planners() -> list[str]:
    """The loader's default planner (the one a scenario naming none runs), then the baselines."""
    return list(dict.fromkeys([RobotDefaults().planner, *BASELINES]))


# --- argument parsing ----------------------------------------------------------------------


_SEEDS = re.compile(r"(-?\d+)(?:-(-?\d+))?")


def seed_list(text: str) -> list[int]:
    """``"1-6"``, ``"1,3,5"`` or ``"1-3,7"`` -> sorted distinct seeds."""
    seeds: set[int] = set()
    for part in (p.strip() for p in text.split(",")):
        m = _SEEDS.fullmatch(part)
        if m is None or (m[2] is not None and int(m[2]) < int(m[1])):
            raise argparse.ArgumentTypeError(
                f"--seeds {text!r}: expected a range A-B or a comma list, e.g. 1-6 or 1,4,9"
            )
        seeds.update(range(int(m[1]), int(m[2] or m[1]) + 1))
    return sorted(seeds)


def _names(text: str) -> list[str]:
    return list(dict.fromkeys(p.strip() for p in text.split(",") if p.strip()))


def family_list(text: str) -> list[str]:
    names = _names(text)
    bad = [n for n in names if n not in families.FAMILIES]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"--families: unknown {', '.join(bad) or '(none given)'}; "
            f"families: {', '.join(families.FAMILIES)}"
        )
    return names


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="writes scenarios/, suite.md, suite.csv, suite_runs.csv and suite.png",
    )
    p.add_argument(
        "--families",
        type=family_list,
        default=list(families.FAMILIES),
        metavar="A,B",
        help=f"default: all ({','.join(families.FAMILIES)})",
    )
    p.add_argument(
        "--seeds",
        type=seed_list,
        default=seed_list(DEFAULT_SEEDS),
        metavar="1-6|1,3",
        help=f"seeds per family (default {DEFAULT_SEEDS})",
    )
    p.add_argument(
        "--planners",
        type=_names,
        metavar="A,B",
        help=f"default: {','.join(default_planners())} (the scenario default, then the baselines)",
    )
    p.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        metavar="N",
        help="worker processes (default: the CPU count)",
    )
    p.add_argument(
        "--distributed",
        type=int,
        default=0,
        metavar="K",
        help="also run K sampled (scenario, planner) pairs as real processes and compare",
    )


# --- distributed sample --------------------------------------------------------------------


def sample(n: int, k: int) -> list[int]:
    """``k`` of ``range(n)``, evenly spaced (the middle one for k = 1)."""
    k = min(k, n)
    return sorted({int((i + 0.5) * n / k) for i in range(k)})


def compare(inproc_rows: Sequence[dict[str, Any]], metrics: dict[str, Any]) -> list[str]:
    """Differences between a run's in-process robot rows and its metrics.json robots."""
    out = []
    dist = {r["id"]: r for r in metrics["robots"]}
    for a in inproc_rows:
        b = dist.get(a["id"])
        if b is None:
            out.append(f"robot {a['id']}: missing from the distributed run")
            continue
        pairs = {
            "reached": (a["reached"], b["reached"]),
            "collided": (a["collisions"] > 0, b["collisions"] > 0),
            "time to goal": (a["time_to_goal_s"], b["time_to_goal_s"]),
        }
        for what, (x, y) in pairs.items():
            if x != y:
                out.append(f"robot {a['id']}: {what} {x} in process, {y} distributed")
        if abs(a["path_length_m"] - b["path_length_m"]) > PATH_TOL:
            out.append(
                f"robot {a['id']}: path {a['path_length_m']:.6f} m in process, "
                f"{b['path_length_m']:.6f} m distributed"
            )
    return out


def run_distributed(
    jobs: Sequence[Job],
    results: Sequence[dict[str, Any] | None],
    k: int,
    out: Path,
    stop: threading.Event,
) -> tuple[list[str], bool]:
    """Markdown lines about the sample and whether every sampled run matched."""
    from vtpc.tools.launch.run import run_scenario

    lines: list[str] = []
    ok = True
    picks = [i for i in sample(len(jobs), k) if results[i] is not None]
    for n, i in enumerate(picks, 1):
        if stop.is_set():
            return lines, False
        job, res = jobs[i], results[i]
        assert res is not None
        folder = out / "distributed" / f"{job.name}-{job.planner}"
        t0 = time.monotonic()
        print(f"suite: distributed {n}/{len(picks)} {job.name} {job.planner} ...", file=sys.stderr)
        try:
            metrics = run_scenario(
                str((out / "scenarios" / f"{job.name}.toml").resolve()),
                folder,
                planner=job.planner,
                stop=stop,
            )
            diffs = compare(res["robots"], metrics) if "error" not in res else [res["error"]]
        except RuntimeError as e:
            diffs = [str(e)]
        ok &= not diffs
        verdict = "same" if not diffs else "DIFFERENT: " + "; ".join(diffs)
        reached = sum(r["reached"] for r in res["robots"])
        line = (
            f"- `{job.name}` with `{job.planner}` ({len(res['robots'])} robots, {reached} reached"
            f"; {time.monotonic() - t0:.1f} s as processes): {verdict}"
        )
        print(f"suite: distributed {job.name} {job.planner}: {verdict}", file=sys.stderr)
        lines.append(line)
    return lines, ok


# --- command -------------------------------------------------------------------------------


def cmd_suite(args: argparse.Namespace) -> int:
    planner_names: list[str] = args.planners or default_planners()
    if args.jobs < 1 or args.distributed < 0:
        print("vtpc-bench suite: --jobs must be >= 1 and --distributed >= 0", file=sys.stderr)
        return EXIT_USAGE
    jobs = make_jobs(args.families, args.seeds, planner_names)
    probe = loads(jobs[0].text)
    from vtpc.agents import planners

    for pl in planner_names:
        try:
            planners.make(pl, task_for(probe, 0, pl))
        except ValueError as e:
            print(f"vtpc-bench suite: --planners: {e}", file=sys.stderr)
            return EXIT_USAGE
    out: Path = args.out
    (out / "scenarios").mkdir(parents=True, exist_ok=True)
    for job in jobs:
        (out / "scenarios" / f"{job.name}.toml").write_text(job.text)
    with signals_stop() as stop:
        t0 = time.monotonic()
        results, complete = run_all(jobs, args.jobs, stop)
        wall = time.monotonic() - t0
        runs = run_rows(jobs, results)
        table = family_rows(args.families, planner_names, runs)
        dist_lines: list[str] = []
        dist_ok = True
        if complete and args.distributed:
            dist_lines, dist_ok = run_distributed(jobs, results, args.distributed, out, stop)
    ran = sum(r is not None for r in results)
    wall_note = f"{ran} of {len(jobs)} runs in {wall:.1f} s{'' if complete else ' (interrupted)'}"
    write_report(out, args, planner_names, table, runs, wall_note, dist_lines)
    print(markdown(table, FAMILY_COLUMNS), end="")
    for line in dist_lines:
        print(line)
    print(
        f"suite: {wall_note} on {args.jobs} workers; wrote "
        f"{out / 'suite.md'}, suite.csv, suite_runs.csv, suite.png",
        file=sys.stderr,
    )
    if stop.is_set() or not complete:
        return stop.exit_code(EXIT_INTERRUPTED)
    errors = any(r.get("error") for r in runs)
    return EXIT_OK if dist_ok and not errors else EXIT_FAILED


def write_report(
    out: Path,
    args: argparse.Namespace,
    planner_names: Sequence[str],
    table: Sequence[dict[str, Any]],
    runs: Sequence[dict[str, Any]],
    wall_note: str,
    dist_lines: Sequence[str],
) -> None:
    from vtpc.tools.viz.charts import bars

    seeds = ",".join(map(str, args.seeds))
    scenarios = len({r["scenario"] for r in runs})
    head = (
        f"# vtpc-bench suite\n\n`vtpc-bench suite --families {','.join(args.families)} "
        f"--seeds {seeds} --planners {','.join(planner_names)} --jobs {args.jobs}`\n\n"
        f"{datetime.now():%Y-%m-%d %H:%M}, {platform.node()}: {os.cpu_count()} CPUs; "
        f"{scenarios} scenarios x {len(planner_names)} planners: {wall_note} wall "
        f"({args.jobs} workers, in process). Default planner (scenarios name none): "
        f"`{RobotDefaults().planner}`.\n\n"
    )
    dist = ""
    if dist_lines:
        dist = "\n## Distributed sample (real processes over Zenoh)\n\n" + "\n".join(dist_lines)
        dist += "\n"
    md = head + markdown(table, FAMILY_COLUMNS) + "\n" + NOTES + dist
    (out / "suite.md").write_text(md)
    (out / "suite.csv").write_text(to_csv(table, FAMILY_COLUMNS))
    (out / "suite_runs.csv").write_text(to_csv(runs, RUN_COLUMNS))
    groups = [*args.families, "all"]
    series = [
        (
            pl,
            [
                next((r["success"] for r in table if r["family"] == g and r["planner"] == pl), 0.0)
                for g in groups
            ],
        )
        for pl in planner_names
    ]
    bars(groups, series, out / "suite.png", "vtpc-bench suite: success (every robot reached)")
