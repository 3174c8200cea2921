"""``vtpc-bench table3 --out DIR``: Figs. 9-12 beside the paper's Table III: vtpc re-planned
every pulse and on Algorithm 1's schedule, and vtpc-nav, each under the ray and the cone
sonar.

Every run goes through ``tools.launch.run.run_scenario``: one ``vtpc-world`` and one
``vtpc-agent`` process per robot over Zenoh, lockstep clock.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vtpc.protocol.cli import CommaList, exit_code
from vtpc.tools.bench.report import Column, Row, fmt, markdown, to_csv
from vtpc.tools.launch.procs import signals_stop
from vtpc.world.scenario import ScenarioError, load, with_robot_fields
from vtpc.world.scenario_types import Scenario

HELP = "Figs. 9-12 through the distributed runtime vs the paper's Table III"
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


# --- table3 --------------------------------------------------------------------------------


@dataclass(frozen=True)
class PaperRow:
    figure: int
    path_length_m: float
    computational_time_s: float
    pulse_time_ms: float

    @property
    def plans(self) -> int:
        """VTPC iterations the paper's CT / PT imply (CT is the sum, PT the mean per
        iteration): 0.317 s / 8.241 ms = 38.5 -> 38 for Fig. 9."""
        return round(1e3 * self.computational_time_s / self.pulse_time_ms)


# The paper's Table III (MATLAB/Simulink): path length, computational time, pulse time.
PAPER_TABLE3: dict[str, PaperRow] = {
    "fig09_narrow": PaperRow(9, 21.971, 0.317, 8.241),
    "fig10_cluttered": PaperRow(10, 32.435, 0.4354, 12.293),
    "fig11_dynamic2": PaperRow(11, 16.1, 0.317, 10.571),
    "fig12_dynamic3": PaperRow(12, 11.2, 0.215, 8.716),
}

PLANNERS3 = ("vtpc", "vtpc-nav")  # the paper's method, the default stack
REPLANS = ("pulse", "waypoint")  # PlannerParams.replan
SONARS = ("ray", "cone")  # the scenario's sonar_model
# the planners that read `replan` (agents/planners/__init__.py VtpcPlanner and its ablation);
# the others plan every pulse whatever it says, so they run once per sonar model
REPLAN_PLANNERS = frozenset({"vtpc", "apf"})


@dataclass(frozen=True)
class Variant:
    """What one table3 run overrides in the figure file: the planner, VTPC's re-planning
    schedule (None: a planner that does not read it) and the sonar model."""

    planner: str
    replan: str | None
    sonar: str

    @property
    def tag(self) -> str:
        """Run folder and scenario suffix: ``vtpc-waypoint-ray``, ``vtpc-nav-cone``."""
        return "-".join(p for p in (self.planner, self.replan, self.sonar) if p)

    @property
    def label(self) -> str:
        """Legend entry of the figure drawn per sonar model: ``vtpc waypoint``."""
        return " ".join(p for p in (self.planner, self.replan) if p)


# The figure files' own setting (vtpc, re-planned every pulse, exact rays): the reproduction,
# whose failure is a regression; any other variant failing is a result of the table.
REFERENCE = Variant("vtpc", "pulse", "ray")


def variants(names: list[str], replans: list[str], sonars: list[str]) -> list[Variant]:
    """Every combination, planner-major, then the schedule, then the sonar model (so the two
    sonar models of one method sit on adjacent rows)."""
    return [
        Variant(p, r, s)
        for p in names
        for r in (replans if p in REPLAN_PLANNERS else [None])
        for s in sonars
    ]


TABLE3_COLUMNS = (
    Column("figure", "Fig."),
    Column("scenario", "scenario", left=True),
    Column("planner", "planner", left=True),
    Column("replan", "replan", left=True),
    Column("sonar", "sonar", left=True),
    Column("robot", "robot"),
    Column("path_m", "path [m]", 3),
    Column("ct_s", "CT [s]", 4),
    Column("pt_ms", "PT [ms]", 3),
    Column("plans", "VTPC plans"),
    Column("pulses", "pulses"),
    Column("reached", "reached", left=True),
    Column("collisions", "collisions"),
    Column("min_clearance_m", "min clearance [m]", 3),
    Column("time_to_goal_s", "time to goal [s]", 2),
)
TABLE3_CSV_COLUMNS = (
    *TABLE3_COLUMNS,
    Column("replay_exact", "replay exact"),
    Column("finish_reason", "finish", left=True),
)

TABLE3_NOTES = """\
Paper rows: Table III of Osmic, Velagic & Tahirovic (MATLAB/Simulink); its "VTPC plans" is
what its CT/PT imply (CT is the sum, PT the mean per iteration: 0.317 s / 8.241 ms = 38 for
Fig. 9), the way-points of Algorithm 1's schedule. Ours: `vtpc-bench table3`, one
`vtpc-world` and one `vtpc-agent` process per robot over Zenoh, lockstep clock, dt = 0.05 s,
the figure files' pure kinematics (`dynamics = "kinematic"`) with, per run, the planner, the
schedule (`replan`: "pulse" plans a way-point every pulse, "waypoint" only once the last one
is reached within 0.05 m or after 3 s) and the sonar model (`ray`: one exact ray per sonar;
`cone`: the nearest echo inside a 30° beam) set in a copy of the figure file
(OUT/scenarios/). `vtpc-nav` plans every pulse whatever `replan` says. CT (computational
time) is the sum, PT (pulse time) the mean, of the agent's per-pulse wall time for planner +
controller (`compute_s`); "pulses" is how many there were; "VTPC plans" how many of them ran
VTPC (agents/vtpc.py `plan`), counted by replaying the run in-process from its recorded
poses (a count marked ~ comes from a replay whose commands were not all bit-identical to the
recorded ones). The paper gives no coordinates: the scenarios (world/scenarios/fig09..fig12)
are built to what it describes, with the same order of path length.
"""


def paper_row(name: str) -> dict[str, Any]:
    """The paper's row of Table III for scenario `name` (its numbers in our columns)."""
    paper = PAPER_TABLE3[name]
    return {
        "figure": paper.figure,
        "scenario": name,
        "planner": "paper",
        "replan": "waypoint",
        "path_m": paper.path_length_m,
        "ct_s": paper.computational_time_s,
        "pt_ms": paper.pulse_time_ms,
        "plans": paper.plans,
    }


def table3_rows(
    name: str,
    variant: Variant,
    metrics: dict[str, Any] | None,
    plans: dict[int, int] | None = None,
    replay_exact: bool | None = None,
) -> list[dict[str, Any]]:
    """One row per robot of a run's metrics.json; ``plans``: robot id -> VTPC iterations
    (from the replay, ``replay_exact`` whether it reproduced every command). A run that
    produced no metrics gives one row with our columns empty."""
    paper = PAPER_TABLE3.get(name)
    base: dict[str, Any] = {
        "figure": paper.figure if paper else None,
        "scenario": name,
        "planner": variant.planner,
        "replan": variant.replan,
        "sonar": variant.sonar,
    }
    if metrics is None:
        return [{**base, "reached": False}]
    return [
        {
            **base,
            "robot": r["id"],
            "path_m": r["path_length_m"],
            "ct_s": r["computational_time_s"],
            "pt_ms": r["pulse_time_ms"],
            "plans": (plans or {}).get(r["id"]),
            "pulses": r.get("planner_calls"),
            "reached": bool(r["reached"]),
            "collisions": r["collisions"],
            "min_clearance_m": r["min_clearance_m"],
            "time_to_goal_s": r["time_to_goal_s"],
            "replay_exact": replay_exact,
            "finish_reason": metrics.get("finish_reason"),
        }
        for r in metrics["robots"]
    ]


def _cell(row: Row, c: Column) -> str:
    v = row.get(c.key)
    if c.key == "plans" and v is not None and row.get("replay_exact") is False:
        return f"~{v}"
    if c.key == "reached" and row.get("planner") == "paper":
        return "-"  # the paper reports no per-robot outcome beyond its figures
    return fmt(v, c.digits)


def table3_markdown(rows: list[dict[str, Any]]) -> str:
    return markdown(rows, TABLE3_COLUMNS, _cell)


def table3_csv(rows: list[dict[str, Any]]) -> str:
    return to_csv(rows, TABLE3_CSV_COLUMNS)


def _names(text: str, known: tuple[str, ...] | None, what: str) -> list[str]:
    """A comma list (``"ray,cone"``), each name checked against ``known``."""
    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [n for n in names if known is not None and n not in known]
    if not names or bad:
        raise argparse.ArgumentTypeError(
            f"{what}: need a comma list of {', '.join(known or ())}; got {text!r}"
        )
    return names


def configure(p: argparse.ArgumentParser) -> None:
    """The arguments of ``vtpc-bench table3``."""
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="writes table3.md, table3.csv, scenarios/ (the files that ran), one run folder "
        "per scenario and variant, and one figure per scenario and sonar model",
    )
    p.add_argument(
        "--figures",
        type=Path,
        metavar="DIR",
        help="write the figures here instead of --out, e.g. docs/ (default: --out)",
    )
    p.add_argument(
        "--scenarios",
        action=CommaList,
        default=list(PAPER_TABLE3),
        metavar="NAME,...",
        help="scenarios, comma-separated (default: the four of Table III)",
    )
    p.add_argument(
        "--planners",
        default=",".join(PLANNERS3),
        metavar="NAME,...",
        help=f"planners for every robot, a comma list (default {','.join(PLANNERS3)})",
    )
    p.add_argument(
        "--replan",
        type=lambda s: _names(s, REPLANS, "--replan"),
        default=list(REPLANS),
        metavar="WHEN,...",
        help="VTPC's schedules, for the planners that read it (vtpc, apf): pulse (every "
        "pulse), waypoint (Algorithm 1: once the way-point is reached); default pulse,waypoint",
    )
    p.add_argument(
        "--sonar",
        type=lambda s: _names(s, SONARS, "--sonar"),
        default=list(SONARS),
        metavar="MODEL,...",
        help="sonar models: ray (one exact ray per sonar), cone (30° beam); default ray,cone",
    )
    p.add_argument(
        "--timeout",
        type=float,
        metavar="S",
        help="wall-clock limit per run [s] (default: 20 x max_time + 60 s)",
    )


def cmd_table3(args: argparse.Namespace) -> int:
    from vtpc.agents import planners

    names = [s.strip() for s in str(args.planners).split(",") if s.strip()]
    unknown = [n for n in names if n not in planners.REGISTRY]
    if not names or unknown:
        print(
            f"vtpc-bench table3: --planners: unknown {unknown or names}; known: "
            f"{', '.join(sorted(planners.REGISTRY))}",
            file=sys.stderr,
        )
        return EXIT_USAGE
    with signals_stop() as stop:
        return _table3(args, variants(names, args.replan, args.sonar), stop)


def _table3(args: argparse.Namespace, todo: list[Variant], stop: threading.Event) -> int:
    out: Path = args.out
    figures: Path = args.figures or out
    (out / "scenarios").mkdir(parents=True, exist_ok=True)
    figures.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    ok = True
    for name in args.scenarios:
        try:
            base = load(name)
        except ScenarioError as e:
            print(f"vtpc-bench table3: {e}", file=sys.stderr)
            return EXIT_USAGE
        if base.name in PAPER_TABLE3:
            rows.append(paper_row(base.name))
        drawn: dict[str, dict[str, dict[int, Any]]] = {}  # sonar -> label -> paths
        crashes: dict[str, list[tuple[float, float]]] = {}
        for v in todo:
            if stop.is_set():
                print("vtpc-bench table3: interrupted", file=sys.stderr)
                return exit_code(stop)
            got, paths, hits = _table3_run(base, v, out, args.timeout, stop)
            rows += got
            if v == REFERENCE:
                ok &= all(r["reached"] and r.get("collisions") == 0 for r in got)
            if paths is not None:
                drawn.setdefault(v.sonar, {})[v.label] = paths
                crashes.setdefault(v.sonar, []).extend(hits)
        for sonar, runs in drawn.items():
            _table3_figure(base, sonar, runs, crashes[sonar], figures)
    md = table3_markdown(rows)
    (out / "table3.md").write_text("# Table III, paper vs vtpc\n\n" + md + "\n" + TABLE3_NOTES)
    (out / "table3.csv").write_text(table3_csv(rows))
    print(md, end="")
    print(f"wrote {out / 'table3.md'}, {out / 'table3.csv'}, figures in {figures}", file=sys.stderr)
    return EXIT_OK if ok else EXIT_FAILED


def _table3_run(
    base: Scenario, v: Variant, out: Path, timeout: float | None, stop: threading.Event
) -> tuple[list[dict[str, Any]], dict[int, Any] | None, list[tuple[float, float]]]:
    """One run of `base` under variant `v` through the distributed runtime: its rows, its
    robot paths (None if it produced none) and where it collided. The variant is a copy of
    the figure file with every robot's planner, replan and sonar_model set
    (OUT/scenarios/NAME-TAG.toml, also the run's own record); VTPC's iterations are counted
    by replaying the run in-process (``replay.replay_agents``)."""
    from vtpc.tools.bench.replay import replay_agents
    from vtpc.tools.launch.run import run_scenario
    from vtpc.tools.viz.plot import collision_points, draw_run, read_paths
    from vtpc.world import generate

    fields: dict[str, object] = {"planner": v.planner, "sonar_model": v.sonar}
    # the figure files run the paper's method alone (governor = false); the default stack is
    # run whole, its safety governor included
    fields["governor"] = v.planner != "vtpc"
    if v.replan is not None:
        fields["replan"] = v.replan
    sc = with_robot_fields(base, f"{base.name}-{v.tag}", **fields)
    path = out / "scenarios" / f"{sc.name}.toml"
    path.write_text(generate.dumps(generate.to_file(sc)))
    run_dir = out / sc.name
    t0 = time.monotonic()
    print(f"table3: running {sc.name} ...", file=sys.stderr, flush=True)
    try:
        metrics: dict[str, Any] | None = run_scenario(
            str(path.resolve()), run_dir, timeout=timeout, stop=stop
        )
    except RuntimeError as e:
        print(f"vtpc-bench table3: {sc.name}: {e}", file=sys.stderr)
        metrics = None
    if metrics is None:
        return table3_rows(base.name, v, None), None, []
    rp, agents = replay_agents(sc, run_dir, None)
    plans = {
        r.id: int(getattr(getattr(a, "planner", a), "plans", 0))  # unwrap the governor
        for r, a in zip(sc.robots, agents, strict=True)
    }
    got = table3_rows(base.name, v, metrics, plans, rp.identical == rp.compared)
    parts = ", ".join(f"R{r['robot']} {r['path_m']:.2f} m" for r in got)
    state = "all reached" if metrics["all_reached"] else metrics["finish_reason"]
    draw_run(sc, run_dir, run_dir / "paths.png", title=f"{sc.name}: {parts} ({state})")
    print(
        f"table3: {sc.name}: {parts} ({state}), VTPC plans {list(plans.values())}, "
        f"replayed {rp.identical}/{rp.compared} commands exactly, "
        f"{time.monotonic() - t0:.1f} s",
        file=sys.stderr,
        flush=True,
    )
    return got, read_paths(run_dir)[0], collision_points(run_dir, sc.dt)


def _table3_figure(
    base: Scenario,
    sonar: str,
    runs: dict[str, dict[int, Any]],
    collisions: list[tuple[float, float]],
    figures: Path,
) -> Path:
    """FIGURES/NAME-SONAR.png: every variant's paths under one sonar model on the map."""
    from vtpc.tools.viz.plot import overlay

    png = overlay(
        base,
        runs,
        figures / f"{base.name}-{sonar}.png",
        title=f"{base.name}, {sonar} sonar, pure kinematics: every variant",
        collisions=collisions,
    )
    print(f"table3: {png}", file=sys.stderr, flush=True)
    return png
