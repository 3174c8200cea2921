"""``vtpc-bench scale``: how the runtime grows with N robots (issue 8).

Antipodal circle swaps (``world.swaps``: the radius rule, goals turned off the antipodes,
optional clutter) at each N. Per N, through the distributed runtime in lockstep (one
``vtpc-world``, agent processes over Zenoh on loopback, ``launch.run.run_scenario``):
ticks/s and sim-time/real-time (``tick_clock``), world step time, loop latency scan -> cmd,
planner pulse time, RSS of the world and of each agent process (``rss``), success rate and
collisions. ``--world-only`` times the pure ``world.sim.World`` instead (``world_only``)
with stand-in commands and no Zenoh: the simulator's own cost; ``--in-process`` runs world
and planners in one process (``launch.inproc``). Writes the scenarios, one run folder per N,
and the mode's table (``scale_tables``): ``scale.md``, ``scale.csv`` and ``scale.png`` (one
panel per figure against N), ``scale_world.*`` or ``scale_inproc.*``, so all three can share
a folder.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import threading
import time
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from vtpc.protocol.cli import exit_code
from vtpc.tools.bench.report import fmt, markdown, to_csv
from vtpc.tools.bench.rss import RssSampler
from vtpc.tools.bench.scale_tables import MODES
from vtpc.tools.bench.tick_clock import TickClock
from vtpc.tools.bench.world_only import world_only
from vtpc.tools.launch import inproc
from vtpc.tools.launch.fleet import Fleet, agent_name
from vtpc.tools.launch.procs import signals_stop
from vtpc.tools.launch.run import agent_groups, run_scenario
from vtpc.tools.viz.charts import chart
from vtpc.world import swaps
from vtpc.world.scenario import load, loads
from vtpc.world.scenario_types import Scenario
from vtpc.world.swaps import circle_radius

DEFAULT_N = (2, 8, 32, 64, 128, 256)
WORLD_ONLY_N = (100, 1000)  # added to the default list by --world-only
WORLD_ONLY_TIME = 30.0  # [s] sim time of a --world-only run unless --max-time
MAX_PROCESSES = 64  # default: one process per robot up to this many robots ...
HOSTED_PROCESSES = 8  # ... beyond it the robots are shared out over this many processes
RSS_EVERY = 0.5  # [s] RSS sampling period
TICK_POLL = 0.01  # [s] how often the run is polled: the tick stamps' resolution

HELP = "ticks/s, latency, step time, RSS and success of circle swaps against N robots"


# --- distributed ---------------------------------------------------------------------------


def default_hosts(n: int) -> int:
    """Robots per agent process when --hosts-per-process is not given."""
    return 1 if n <= MAX_PROCESSES else math.ceil(n / HOSTED_PROCESSES)


def run_distributed(
    path: Path,
    out: Path,
    hosts_per_process: int,
    stop: threading.Event,
    planner: str | None = None,
) -> dict[str, Any]:
    """Run the scenario file through ``vtpc-world`` + agent processes in lockstep, sampling
    every process's RSS and stamping the ticks; returns the row of figures (metrics.json plus
    what is measured here). Every process started is ended on return."""
    sc = load(str(path))
    agents = [agent_name(g) for g in agent_groups([r.id for r in sc.robots], hosts_per_process)]
    # every agent process imports numpy, scipy and zenoh before its token is up: on a small
    # machine N of them take a while
    agent_timeout = 60.0 + 3.0 * len(agents)
    rss = RssSampler(every=RSS_EVERY)
    clock = TickClock(out / "trajectory.jsonl")

    def sample(fleet: Fleet) -> None:
        clock.poll()
        rss.sample(fleet.procs)

    try:
        metrics = run_scenario(
            str(path.resolve()),
            out,
            planner=planner,
            hosts_per_process=hosts_per_process,
            timeout=agent_timeout + sc.max_time * 20 + 60,
            stop=stop,
            agent_timeout=agent_timeout,
            on_poll=sample,
            every=TICK_POLL,
        )
    finally:
        clock.close()
    return figures(sc, metrics, rss, agents, clock)


def figures(
    sc: Scenario,
    metrics: dict[str, Any],
    rss: RssSampler,
    agent_names: Sequence[str],
    clock: TickClock,
) -> dict[str, Any]:
    """One table row from a run's metrics.json and what was measured beside it (the RSS of
    the world and of the agent processes ``agent_names``, the tick stamps)."""
    robots = metrics["robots"]
    ticks = int(metrics["ticks"])
    # lockstep wall time: from tick 0 (all agents up) to the last tick written
    stamps = clock.stamps
    wall = stamps[-1] - stamps[0] if len(stamps) > 1 else float(metrics["wall_time_s"])
    wall = max(wall, 1e-9)
    stop = clock.first_stop()
    driving = ticks if stop is None else min(stop, ticks)
    agents = [rss.peak(name) for name in agent_names]
    p50s = [r["pulse_time_p50_ms"] for r in robots if r["planner_calls"]]
    p99s = [r["pulse_time_p99_ms"] for r in robots if r["planner_calls"]]
    reached = sum(bool(r["reached"]) for r in robots)
    return {
        "n": len(robots),
        "radius_m": circle_radius(len(robots)),
        "processes": len(agent_names),
        "ticks": ticks,
        "sim_s": round(ticks * sc.dt, 2),
        "lockstep_wall_s": round(wall, 2),
        "ticks_per_s": round(ticks / wall, 1),
        "driving_ticks": driving,
        "ticks_per_s_driving": clock.rate(driving),
        "sim_per_real": round(ticks * sc.dt / wall, 2),
        "step_ms_p50": metrics["world_step_ms"]["p50"],
        "step_ms_p99": metrics["world_step_ms"]["p99"],
        "latency_ms_p50": metrics["loop_latency_ms"]["p50"],
        "latency_ms_p99": metrics["loop_latency_ms"]["p99"],
        "pulse_ms_p50": round(statistics.median(p50s), 4) if p50s else 0.0,
        "pulse_ms_p99": round(max(p99s), 4) if p99s else 0.0,
        "rss_world_mb": round(rss.peak("world"), 1),
        "rss_agent_mb": round(statistics.median(agents), 1) if agents else 0.0,
        "rss_agent_max_mb": round(max(agents), 1) if agents else 0.0,
        "reached": reached,
        "success": round(reached / len(robots), 3) if robots else 0.0,
        "collisions": int(metrics["collisions"]),
        "missed_ticks": sum(int(r["missed_ticks"]) for r in robots),
        "finish": metrics["finish_reason"],
    }


# --- command -------------------------------------------------------------------------------


def _n_list(text: str) -> list[int]:
    try:
        ns = sorted({int(x) for x in text.split(",") if x.strip()})
    except ValueError:
        raise argparse.ArgumentTypeError(f"--n {text!r}: expected a comma list of counts") from None
    if not ns or ns[0] < 1:
        raise argparse.ArgumentTypeError(f"--n {text!r}: counts must be >= 1")
    return ns


def configure(p: argparse.ArgumentParser) -> None:
    """The arguments of ``vtpc-bench scale``."""
    from vtpc.agents.catalog import planner_help

    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="scenarios, run folders, scale.md/.csv/.png (scale_world.* with --world-only, "
        "scale_inproc.* with --in-process)",
    )
    p.add_argument(
        "--n",
        type=_n_list,
        metavar="N,N,...",
        help=f"robot counts (default {','.join(map(str, DEFAULT_N))}; with "
        f"--world-only also {','.join(map(str, WORLD_ONLY_N))})",
    )
    p.add_argument(
        "--world-only",
        action="store_true",
        help="time the pure World with stand-in commands, no Zenoh",
    )
    p.add_argument(
        "--in-process",
        action="store_true",
        help="world and planners in one process, no Zenoh (tools/launch/inproc.py): success and "
        "collisions only, for large N",
    )
    p.add_argument(
        "--cluttered",
        action="store_true",
        help=f"rectangles every {swaps.CLUTTER_PITCH} m inside the circle",
    )
    p.add_argument(
        "--hosts-per-process",
        type=int,
        metavar="K",
        help=f"robots per agent process (default: 1 up to N = {MAX_PROCESSES}, "
        f"beyond that N / {HOSTED_PROCESSES})",
    )
    p.add_argument(
        "--max-time",
        type=float,
        metavar="S",
        help="sim-time limit per run [s] (default: 8R / v + 60 s; --world-only "
        f"{WORLD_ONLY_TIME:g} s)",
    )
    p.add_argument(
        "--planner",
        help=planner_help("every robot's planner (default: the scenario's, vtpc)"),
    )
    p.add_argument("--seed", type=int, default=1, help="clutter seed (default 1)")
    p.add_argument(
        "--sonar-model",
        choices=("cone", "ray"),
        help="the robots' sonar model (default: the scenario default, cone)",
    )


def cmd_scale(args: argparse.Namespace) -> int:
    if args.hosts_per_process is not None and args.hosts_per_process < 1:
        print("vtpc-bench scale: --hosts-per-process must be >= 1", file=sys.stderr)
        return 2
    if args.max_time is not None and not args.max_time > 0:
        print("vtpc-bench scale: --max-time must be > 0", file=sys.stderr)
        return 2
    if args.world_only and args.in_process:
        print("vtpc-bench scale: --world-only and --in-process exclude each other", file=sys.stderr)
        return 2
    with signals_stop() as stop:
        return _scale(args, stop)


def _scale(args: argparse.Namespace, stop: threading.Event) -> int:
    out: Path = args.out
    (out / "scenarios").mkdir(parents=True, exist_ok=True)
    world_only_mode = bool(args.world_only)
    ns = (
        list(args.n)
        if args.n
        else sorted(set(DEFAULT_N) | (set(WORLD_ONLY_N) if world_only_mode else set()))
    )
    rows: list[dict[str, Any]] = []
    mode = "world" if world_only_mode else ("inproc" if args.in_process else "distributed")
    table = MODES[mode]
    columns = table.columns
    max_time = (
        args.max_time
        if args.max_time is not None
        else (WORLD_ONLY_TIME if world_only_mode else None)
    )
    ok = True
    for n in ns:
        if stop.is_set():
            print("vtpc-bench scale: interrupted", file=sys.stderr)
            return exit_code(stop)
        text = swaps.text(
            n,
            cluttered=args.cluttered,
            max_time=max_time,
            seed=args.seed,
            sonar_model=args.sonar_model,
        )
        sc, path = load_text(text, out / "scenarios")
        t0 = time.monotonic()
        if world_only_mode:
            row = world_only(sc, sc.max_time)
        elif args.in_process:
            row = {**inproc.run(sc, args.planner, stop), "radius_m": circle_radius(n)}
            ok &= row["collisions"] == 0 and row["success"] == 1.0
        else:
            k = args.hosts_per_process or default_hosts(n)
            try:
                row = run_distributed(path, out / "runs" / sc.name, k, stop, args.planner)
            except RuntimeError as e:
                print(f"vtpc-bench scale: N={n}: {e}", file=sys.stderr)
                ok = False
                continue
            ok &= row["collisions"] == 0 and row["success"] == 1.0
        rows.append(row)
        print(
            f"scale: N={n} ({time.monotonic() - t0:.1f} s): "
            + ", ".join(f"{c.title} {fmt(row.get(c.key), c.digits)}" for c in columns[1:]),
            file=sys.stderr,
            flush=True,
        )
    stem = table.stem
    write_report(out, rows, args, mode)
    print(markdown(rows, columns), end="")
    print(
        f"wrote {out / (stem + '.md')}, {out / (stem + '.csv')}, {out / (stem + '.png')}",
        file=sys.stderr,
    )
    return 0 if ok else 1


def load_text(text: str, folder: Path) -> tuple[Scenario, Path]:
    """Load the scenario TOML and write it into ``folder`` as NAME.toml; both."""
    sc = loads(text, "<vtpc-bench scale>")
    path = folder / f"{sc.name}.toml"
    path.write_text(text)
    return sc, path


def write_report(
    out: Path,
    rows: Sequence[dict[str, Any]],
    args: argparse.Namespace,
    mode: str,
) -> None:
    """OUT/STEM.md (the command, the machine, the table and its notes), STEM.csv, STEM.png."""
    table = MODES[mode]
    cmd = "vtpc-bench scale " + " ".join(_argv(args))
    variant = "cluttered" if args.cluttered else "open"
    title = f"vtpc-bench scale ({table.label}, {variant})"
    head = (
        f"# {title}\n\n`{cmd}`\n\n"
        f"{datetime.now():%Y-%m-%d %H:%M}, {platform.node()}: {os.cpu_count()} CPUs, "
        f"load average {', '.join(f'{x:.1f}' for x in os.getloadavg())} at the end, "
        f"Python {platform.python_version()}, numpy {np.__version__}.\n\n"
        "Antipodal circle swaps; radius rule R = max(4 m, N * 1.5 m / 2pi): neighbours' centres "
        "1.5 m apart along the circle (one robot diameter plus two diameters of free arc); "
        f"max wheel speed {swaps.SPEED} m/s, dt 0.05 s.\n\n"
    )
    stem = out / table.stem
    stem.with_suffix(".md").write_text(head + markdown(rows, table.columns) + "\n" + table.notes)
    stem.with_suffix(".csv").write_text(to_csv(rows, table.columns))
    chart(rows, table.panels, stem.with_suffix(".png"), title)


def _argv(args: argparse.Namespace) -> list[str]:
    parts = ["--out", str(args.out)]
    if args.n:
        parts += ["--n", ",".join(map(str, args.n))]
    if args.world_only:
        parts.append("--world-only")
    if args.in_process:
        parts.append("--in-process")
    if args.cluttered:
        parts.append("--cluttered")
    if args.hosts_per_process is not None:
        parts += ["--hosts-per-process", str(args.hosts_per_process)]
    if args.max_time is not None:
        parts += ["--max-time", f"{args.max_time:g}"]
    if args.planner:
        parts += ["--planner", args.planner]
    if args.seed != 1:
        parts += ["--seed", str(args.seed)]
    if args.sonar_model:
        parts += ["--sonar-model", args.sonar_model]
    return parts
