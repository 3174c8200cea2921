"""``vtpc-bench pulse``: what one planner pulse costs, per planner and family, in one run.

Each family's seed-``S`` scenario runs in process under lockstep (world/sim.py), every robot
with the planner as the registry makes it (behind the governor unless it is switched off);
the wall time of each ``step(pose, ranges)`` call is a sample. Printed per planner and
family: pulses timed, p50 / p90 / p99 [ms], and the p50 over the first planner's in the same
run (a ratio, so a loaded machine moves both alike). The issue's targets (p50 at most 0.5 ms
for the default stack, 0.2 ms for ``vtpc``) are read off this table; nothing here asserts
them.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from vtpc.tools.bench.report import Column, markdown
from vtpc.tools.bench.suite import family_list
from vtpc.world import families
from vtpc.world.scenario import loads, task_for
from vtpc.world.sim import DRIVING, World

HELP = "the cost of one planner pulse (p50/p90/p99) per planner and family, in process"
COLUMNS = (
    Column("planner", "planner", left=True),
    Column("family", "family", left=True),
    Column("pulses", "pulses"),
    Column("p50_ms", "p50 [ms]", 3),
    Column("p90_ms", "p90 [ms]", 3),
    Column("p99_ms", "p99 [ms]", 3),
    Column("ratio", "p50 / first planner's", 2),
)


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--planners",
        default="vtpc-nav,vtpc",
        metavar="A,B",
        help="comma-separated planners; the ratio is over the first (default: %(default)s)",
    )
    p.add_argument(
        "--families",
        type=family_list,
        default=["clutter", "movers", "circle"],
        metavar="A,B",
        help="comma-separated suite families (default: clutter,movers,circle)",
    )
    p.add_argument("--seed", type=int, default=1, help="the families' seed (default: %(default)s)")
    p.add_argument(
        "--ticks",
        type=int,
        default=1200,
        help="at most this many lockstep ticks per scenario (default: %(default)s)",
    )
    p.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="also write pulse.md (default: none)"
    )


def time_pulses(planner: str, family: str, seed: int, ticks: int) -> list[float]:
    """[s] the wall time of every planner pulse of the family's seed-``seed`` scenario run in
    process with ``planner`` for at most ``ticks`` ticks."""
    from vtpc.agents import planners

    sc = loads(families.text(family, seed))
    world = World(sc)
    robots = [planners.make(planner, task_for(sc, i, planner)) for i in range(world.n)]
    out: list[float] = []
    while not world.done() and world.tick < ticks:
        scans = world.scans()
        vr, vl = np.zeros(world.n), np.zeros(world.n)
        for i, robot in enumerate(robots):
            if world.status[i] == DRIVING:
                t0 = time.perf_counter()
                vr[i], vl[i], _ = robot.step(world.poses[i].copy(), scans[i])
                out.append(time.perf_counter() - t0)
        world.step(vr, vl)
    return out


def cmd_pulse(args: argparse.Namespace) -> int:
    names = [n for n in args.planners.split(",") if n]
    rows: list[dict[str, object]] = []
    first: dict[str, float] = {}
    for name in names:
        for family in args.families:
            samples = np.array(time_pulses(name, family, args.seed, args.ticks)) * 1e3
            p50, p90, p99 = (float(np.percentile(samples, q)) for q in (50, 90, 99))
            base = first.setdefault(family, p50)
            rows.append(
                {
                    "planner": name,
                    "family": family,
                    "pulses": int(samples.size),
                    "p50_ms": p50,
                    "p90_ms": p90,
                    "p99_ms": p99,
                    "ratio": p50 / base,
                }
            )
    table = markdown(rows, COLUMNS)
    print(table, end="")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "pulse.md").write_text(table)
    return 0
