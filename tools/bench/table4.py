"""``vtpc-bench table4``: Fig. 13 with every planner, beside the paper's Table IV.

Each planner drives both robots of ``fig13_crossing`` through the distributed runtime
(``tools.launch.run.run_scenario``: one ``vtpc-world`` and one ``vtpc-agent`` process per robot over
Zenoh, lockstep clock), once per seed and sonar model (``--sonar ray,cone``: the figure
file's exact rays, and the 30° cones, set in a copy of the file; the figure's pure
kinematics stay). The map is static, so in lockstep a seed alone would
change nothing: each seed's copy of the scenario (written to ``OUT/scenarios/``) also moves
both start poses by a seeded draw, x and y uniform in ±0.2 m and θ in ±0.1 rad
(``numpy.random.default_rng(seed)``), so the seeds sample the neighbourhood of Fig. 13.

Obstacle points per pulse (the paper's central claim) are counted offline, for ``vtpc`` and
``apf``: the recorded poses of each run are replayed in-process (``replay.py``) and each
replanned pulse's ``PlanResult.relevant`` counted (VTPC: the echoes inside both circles;
APF: every echo in range). Each replayed command is compared with the recorded one: the
count is exact when they all agree bit for bit, and the output says how many did.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

from vtpc.agents import planners
from vtpc.protocol.cli import exit_code
from vtpc.tools.bench.replay import Replay, obstacle_lines, replay
from vtpc.tools.bench.report import Column, Row, fmt, markdown, to_csv
from vtpc.tools.launch.procs import signals_stop
from vtpc.world import generate
from vtpc.world.scenario import ScenarioError, load, loads, with_robot_fields
from vtpc.world.scenario_types import Scenario

HELP = "Fig. 13 with every planner through the distributed runtime vs the paper's Table IV"
SCENARIO = "fig13_crossing"
# the paper's method and the default stack, the paper's baselines in its order, the ablation
PLANNERS = ("vtpc", "vtpc-nav", "pso", "dstar", "dwa", "apf")
SONARS = ("ray", "cone")  # the scenario's sonar_model
PERTURB_XY = 0.2  # [m] start x, y moved by up to this per seed
PERTURB_THETA = 0.1  # [rad] start heading moved by up to this per seed
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


@dataclass(frozen=True)
class PaperRow:
    path_length_m: float
    computational_time_s: float
    pulse_time_ms: float


# The paper's Table IV (MATLAB/Simulink, Fig. 13): path length, CT, PT.
PAPER_TABLE4: dict[str, PaperRow] = {
    "vtpc": PaperRow(22.1782, 0.4832, 14.3792),
    "pso": PaperRow(22.4176, 0.4719, 14.4960),
    "dstar": PaperRow(23.3864, 0.4680, 15.1724),
    "dwa": PaperRow(23.2650, 0.4498, 14.2307),
}
PAPER_NAMES = {"vtpc": "VTPC", "pso": "PSO based", "dstar": "D*", "dwa": "DWA"}

# planner -> colour of its paths in the figure
COLOURS = {
    "vtpc": (0, 150, 0),
    "vtpc-nav": (0, 170, 190),
    "pso": (230, 120, 0),
    "dstar": (30, 80, 230),
    "dwa": (200, 0, 200),
    "apf": (120, 120, 120),
}


def seeded_scenario(base: Scenario, seed: int) -> str:
    """TOML of `base` with ``seed = seed`` and every start pose moved by the seed's draw
    (x, y in ±PERTURB_XY [m], θ in ±PERTURB_THETA [rad], robots in file order)."""
    rng = np.random.default_rng(seed)
    sf = generate.to_file(base)
    robots = []
    for r in sf.robots:
        dx, dy = rng.uniform(-PERTURB_XY, PERTURB_XY, 2).tolist()
        dth = float(rng.uniform(-PERTURB_THETA, PERTURB_THETA))
        x, y, th = r.start
        start = (round(x + dx, 6), round(y + dy, 6), round(th + dth, 6))
        robots.append(msgspec.structs.replace(r, start=start))
    sf = msgspec.structs.replace(
        sf,
        name=f"{base.name}_s{seed}",
        seed=seed,
        robots=robots,
        description=f"{base.name} with seed {seed}: start poses moved by a seeded draw "
        f"(x, y within ±{PERTURB_XY} m, θ within ±{PERTURB_THETA} rad); see tools/bench/table4.py",
    )
    return generate.dumps(sf)


# --- table ------------------------------------------------------------------------------------

# the summary's cells are formatted by ``summary`` (means ± SD), so no digits here
COLUMNS = (
    Column("planner", "planner", left=True),
    Column("sonar", "sonar", left=True),
    Column("paper", "paper", left=True),
    Column("paper_path_m", "path [m] paper"),
    Column("path_m", "path [m] ours"),
    Column("paper_ct_s", "CT [s] paper"),
    Column("ct_s", "CT [s] ours"),
    Column("paper_pt_ms", "PT [ms] paper"),
    Column("pt_ms", "PT [ms] ours"),
    Column("success", "success"),
    Column("collisions", "collisions"),
    Column("min_clearance_m", "min clearance [m]"),
    Column("time_to_goal_s", "time to goal [s]"),
    Column("pulses", "planner calls"),
)
# one row per robot and run: the CSV, and the markdown's "Every run" table (titles = keys)
RUN_COLUMNS = (
    Column("planner", "planner", left=True),
    Column("sonar", "sonar", left=True),
    Column("seed", "seed"),
    Column("robot", "robot"),
    Column("reached", "reached"),
    Column("collisions", "collisions"),
    Column("path_m", "path_m", 3),
    Column("ct_s", "ct_s", 4),
    Column("pt_ms", "pt_ms", 4),
    Column("pt_p99_ms", "pt_p99_ms", 4),
    Column("min_clearance_m", "min_clearance_m", 3),
    Column("time_to_goal_s", "time_to_goal_s", 2),
    Column("pulses", "pulses", 0),
    Column("finish_reason", "finish_reason"),
)


def run_rows(
    planner: str, seed: int, metrics: dict[str, Any] | None, sonar: str = "ray"
) -> list[dict[str, Any]]:
    if metrics is None:
        return [{"planner": planner, "sonar": sonar, "seed": seed, "robot": None, "reached": False}]
    return [
        {
            "planner": planner,
            "sonar": sonar,
            "seed": seed,
            "robot": r["id"],
            "reached": bool(r["reached"]),
            "collisions": r["collisions"],
            "path_m": r["path_length_m"],
            "ct_s": r["computational_time_s"],
            "pt_ms": r["pulse_time_ms"],
            "pt_p99_ms": r["pulse_time_p99_ms"],
            "min_clearance_m": r["min_clearance_m"],
            "time_to_goal_s": r["time_to_goal_s"],
            "pulses": r.get("planner_calls"),
            "finish_reason": metrics.get("finish_reason"),
        }
        for r in metrics["robots"]
    ]


def _mean_sd(xs: list[float], nd: int) -> str:
    if not xs:
        return "-"
    if len(xs) == 1:
        return f"{xs[0]:.{nd}f}"
    return f"{statistics.fmean(xs):.{nd}f} ± {statistics.stdev(xs):.{nd}f}"


def summary(planner: str, runs: list[dict[str, Any]], sonar: str = "ray") -> dict[str, Any]:
    """One Table IV row (`planner` under the `sonar` model). Path, CT, PT, time to goal and
    planner calls: means (± sample SD) over the robots that reached their goal without a
    collision (a stalled or crashed robot's path is not comparable); success, collisions and
    min clearance: over every robot of every seed."""
    got = [r for r in runs if r.get("robot") is not None]
    paper = PAPER_TABLE4.get(planner)
    ok = [r for r in got if r["reached"] and r["collisions"] == 0]
    clear = [r["min_clearance_m"] for r in got if r["min_clearance_m"] is not None]
    return {
        "planner": planner,
        "sonar": sonar,
        "paper": PAPER_NAMES.get(planner, "-"),
        "paper_path_m": f"{paper.path_length_m:.4f}" if paper else "-",
        "path_m": _mean_sd([r["path_m"] for r in ok], 3),
        "paper_ct_s": f"{paper.computational_time_s:.4f}" if paper else "-",
        "ct_s": _mean_sd([r["ct_s"] for r in ok], 4),
        "paper_pt_ms": f"{paper.pulse_time_ms:.4f}" if paper else "-",
        "pt_ms": _mean_sd([r["pt_ms"] for r in ok], 4),
        "success": f"{len(ok)}/{len(runs)}",
        "collisions": str(sum(r["collisions"] for r in got)),
        "min_clearance_m": f"{min(clear):.3f}" if clear else "-",
        "time_to_goal_s": _mean_sd([r["time_to_goal_s"] for r in ok], 2),
        "pulses": _mean_sd([float(r["pulses"]) for r in ok if r["pulses"] is not None], 0),
    }


def _run_cell(row: Row, c: Column) -> str:
    """A per-run cell: empty where nothing was measured, "yes" / "no" for reached."""
    return fmt(row.get(c.key), c.digits, none="", no="no")


def runs_markdown(rows: list[dict[str, Any]]) -> str:
    return markdown(rows, RUN_COLUMNS, _run_cell)


def runs_csv(rows: list[dict[str, Any]]) -> str:
    return to_csv(rows, RUN_COLUMNS, _run_cell)


NOTES = """\
Paper: Table IV of Osmic, Velagic & Tahirovic (MATLAB/Simulink; it does not say whether its
numbers are one robot's or both robots', nor how many runs). Ours: `vtpc-bench table4`, each
planner on both robots of fig13_crossing through one `vtpc-world` and one `vtpc-agent` process
per robot over Zenoh, lockstep clock, dt = 0.05 s, the figure file's pure kinematics, under
each sonar model (`ray`: one exact ray per sonar, the figure file's; `cone`: the nearest echo
inside a 30° beam). Each seed's scenario moves both starts by a seeded draw (x, y in ±0.2 m,
θ in ±0.1 rad): the map is static and lockstep runs are deterministic, so the seed alone
would change nothing. Path, CT, PT, time to goal and planner calls are means ± sample SD
over the robots that reached their goal (0.01 m) without a collision ("success");
collisions and min clearance (the smallest gap between a robot's disc and anything,
negative = overlap) cover every robot of every seed. CT is the sum, PT the mean, of the
agent's per-pulse wall time (planner + controller); "planner calls" is the number of
pulses. The paper's CT/PT imply 31-34 planner iterations per run (VTPC: 0.4832 s /
14.3792 ms = 34); ours re-plan every 50 ms tick (`vtpc` also offers Algorithm 1's schedule,
`replan = "waypoint"`: see `vtpc-bench table3`). `vtpc-nav` is the default stack (a route
on the robot's own sonar grid feeding VTPC's variable target, tracked echoes, the safety
governor, the traffic rule); `apf` is our ablation (VTPC's forces over every echo, no target
circle); the paper has neither row. The baselines' own choices are listed at the top of
agents/planners/{pso,dstar,dwa,apf,nav}.py.
"""


# --- the command ------------------------------------------------------------------------------


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="writes table4.md, table4.csv, table4-SONAR.png and .pdf (every planner's paths, one "
        "figure per sonar model) and one run folder per run",
    )
    p.add_argument(
        "--figures",
        type=Path,
        metavar="DIR",
        help="write the figures here instead of --out, e.g. docs/ (default: --out)",
    )
    p.add_argument(
        "--seeds",
        default="13,14,15",
        metavar="S,S,...",
        help="seeds (each perturbs the start poses); default 13,14,15",
    )
    p.add_argument(
        "--planners",
        default=",".join(PLANNERS),
        metavar="NAME,...",
        help=f"default {','.join(PLANNERS)}",
    )
    p.add_argument(
        "--sonar",
        default=",".join(SONARS),
        metavar="MODEL,...",
        help="sonar models, each run with every planner: ray (one exact ray per sonar), cone "
        "(30° beam); default ray,cone",
    )
    p.add_argument("--scenario", default=SCENARIO, help=f"default {SCENARIO}")
    p.add_argument(
        "--timeout",
        type=float,
        metavar="S",
        help="wall-clock limit per run [s] (default: 20 x max_time + 60 s)",
    )


def cmd_table4(args: argparse.Namespace) -> int:
    try:
        seeds = [int(s) for s in str(args.seeds).split(",") if s.strip()]
        names = [s.strip() for s in str(args.planners).split(",") if s.strip()]
    except ValueError:
        print(f"vtpc-bench table4: --seeds must be integers, got {args.seeds!r}", file=sys.stderr)
        return EXIT_USAGE
    sonars = [s.strip() for s in str(args.sonar).split(",") if s.strip()]
    unknown = [n for n in names if n not in planners.REGISTRY]
    bad_sonar = [s for s in sonars if s not in SONARS]
    if not seeds or not names or unknown or not sonars or bad_sonar:
        print(
            f"vtpc-bench table4: need seeds, known planners (unknown: {unknown}; known: "
            f"{', '.join(sorted(planners.REGISTRY))}) and sonar models "
            f"({', '.join(SONARS)}; got {args.sonar!r})",
            file=sys.stderr,
        )
        return EXIT_USAGE
    try:
        base = load(args.scenario)
    except ScenarioError as e:
        print(f"vtpc-bench table4: {e}", file=sys.stderr)
        return EXIT_USAGE
    with signals_stop() as stop:
        return _table4(
            args.out, args.figures or args.out, base, seeds, names, sonars, args.timeout, stop
        )


def _table4(
    out: Path,
    figures: Path,
    base: Scenario,
    seeds: list[int],
    names: list[str],
    sonars: list[str],
    timeout: float | None,
    stop: threading.Event,
) -> int:
    from vtpc.tools.launch.run import run_scenario
    from vtpc.tools.viz.plot import overlay, read_paths

    (out / "scenarios").mkdir(parents=True, exist_ok=True)
    figures.mkdir(parents=True, exist_ok=True)
    scen: dict[tuple[str, int], tuple[Path, Scenario]] = {}
    for sonar in sonars:
        # the figure file with every robot's sonar_model set, then each seed's starts moved
        model = with_robot_fields(base, f"{base.name}-{sonar}", sonar_model=sonar)
        for seed in seeds:
            text = seeded_scenario(model, seed)
            path = out / "scenarios" / f"{model.name}_s{seed}.toml"
            path.write_text(text)
            scen[(sonar, seed)] = (path, loads(text, str(path)))
    keys = [(n, sonar) for n in names for sonar in sonars]  # ray and cone on adjacent rows
    runs: dict[tuple[str, str], list[dict[str, Any]]] = {k: [] for k in keys}
    counts: dict[str, Replay] = {}
    fig_paths: dict[str, dict[str, dict[int, np.ndarray]]] = {s: {} for s in sonars}
    for name, sonar in keys:
        for seed in seeds:
            if stop.is_set():
                print("vtpc-bench table4: interrupted", file=sys.stderr)
                return exit_code(stop)
            path, sc = scen[(sonar, seed)]
            run_dir = out / f"{name}-{sonar}-s{seed}"
            t0 = time.monotonic()
            print(f"table4: {name} {sonar} seed {seed} ...", file=sys.stderr, flush=True)
            try:
                metrics: dict[str, Any] | None = run_scenario(
                    str(path.resolve()), run_dir, planner=name, timeout=timeout, stop=stop
                )
            except RuntimeError as e:
                print(f"vtpc-bench table4: {name} {sonar} seed {seed}: {e}", file=sys.stderr)
                metrics = None
            runs[(name, sonar)] += run_rows(name, seed, metrics, sonar)
            if metrics is None:
                continue
            if seed == seeds[0]:
                fig_paths[sonar][name] = read_paths(run_dir)[0]
            msg = ", ".join(f"R{r['id']} {r['path_length_m']:.2f} m" for r in metrics["robots"])
            print(
                f"table4: {name} {sonar} seed {seed}: {msg} ({metrics['finish_reason']}) in "
                f"{time.monotonic() - t0:.1f} s",
                file=sys.stderr,
                flush=True,
            )
            if name in ("vtpc", "apf"):
                key = f"{name} ({sonar})"
                counts[key] = counts.get(key, Replay())
                counts[key] += replay(sc, run_dir, name)

    table = [summary(n, runs[(n, sonar)], sonar) for n, sonar in keys]
    md = markdown(table, COLUMNS)
    obstacle = obstacle_lines(counts)
    all_rows = [r for k in keys for r in runs[k]]
    pngs = [
        overlay(
            scen[(sonar, seeds[0])][1], fig_paths[sonar], figures / f"table4-{sonar}.png",
            title=f"{base.name}, seed {seeds[0]}, {sonar} sonar: every planner (both robots)",
            colours=COLOURS,
        )
        for sonar in sonars
    ]  # fmt: skip
    (out / "table4.md").write_text(
        "# Table IV, paper vs vtpc\n\n" + md + "\n" + obstacle + "\n" + NOTES
        + "\n## Every run\n\n" + runs_markdown(all_rows)
    )  # fmt: skip
    (out / "table4.csv").write_text(runs_csv(all_rows))
    print(md, end="")
    print(obstacle, end="")
    print(
        f"wrote {out / 'table4.md'}, {out / 'table4.csv'}, {', '.join(map(str, pngs))}",
        file=sys.stderr,
    )
    # A baseline that fails a seed is a result (it is in the table), not a benchmark error,
    # and so is any planner under the cones; the paper's own method failing in the paper's
    # setting (exact rays) is a regression.
    ok = all(
        r.get("reached") and r.get("collisions") == 0
        for r in all_rows
        if r.get("planner") == "vtpc" and r.get("sonar") == "ray"
    )
    return EXIT_OK if ok else EXIT_FAILED
