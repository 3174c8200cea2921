"""``vtpc-bench``: reproduce the paper's tables through the distributed runtime.

    vtpc-bench table3 --out DIR     Figs. 9-12 beside the paper's Table III

Every run goes through ``tools.run.run_scenario``: one ``vtpc-world`` and one ``vtpc-agent``
process per robot over Zenoh, lockstep clock. Subcommands live in ``SUBCOMMANDS`` (name ->
``Subcommand``), filled by ``@subcommand(...)``, which refuses duplicate names; to add one
(``table4``), write its ``configure(parser)`` and ``cmd_NAME(args) -> int`` and decorate the
latter. Larger ones live in their own module with a ``register(subparsers)`` function,
listed in ``MODULES`` (``scale``, ``soak``).
"""

from __future__ import annotations

import argparse
import csv
import importlib
import importlib.util
import io
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tools.procs import signals_stop
from world.scenario import ScenarioError, load

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


@dataclass(frozen=True)
class Subcommand:
    name: str
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


SUBCOMMANDS: dict[str, Subcommand] = {}

# Subcommands kept in their own modules, each with a ``register(subparsers)`` function
# (``vtpc-bench scale``, ``soak``, ``table4``, ``suite``); a module that is not in this
# checkout is skipped.
MODULES = ("tools.bench_scale", "tools.bench_soak", "tools.bench_table4", "tools.bench_suite")


def subcommand(
    name: str, help: str, configure: Callable[[argparse.ArgumentParser], None]
) -> Callable[[Callable[[argparse.Namespace], int]], Callable[[argparse.Namespace], int]]:
    """Register ``cmd(args) -> exit code`` as ``vtpc-bench NAME``; ``configure`` adds its
    arguments to its subparser."""

    def deco(run: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
        if name in SUBCOMMANDS:
            raise ValueError(f"vtpc-bench subcommand {name!r} is already registered")
        SUBCOMMANDS[name] = Subcommand(name, help, configure, run)
        return run

    return deco


# --- table3 --------------------------------------------------------------------------------


@dataclass(frozen=True)
class PaperRow:
    figure: int
    path_length_m: float
    computational_time_s: float
    pulse_time_ms: float


# The paper's Table III (MATLAB/Simulink): path length, computational time, pulse time.
PAPER_TABLE3: dict[str, PaperRow] = {
    "fig09_narrow": PaperRow(9, 21.971, 0.317, 8.241),
    "fig10_cluttered": PaperRow(10, 32.435, 0.4354, 12.293),
    "fig11_dynamic2": PaperRow(11, 16.1, 0.317, 10.571),
    "fig12_dynamic3": PaperRow(12, 11.2, 0.215, 8.716),
}

TABLE3_COLUMNS = (
    ("figure", "Fig."),
    ("scenario", "scenario"),
    ("robot", "robot"),
    ("paper_path_m", "path [m] paper"),
    ("path_m", "path [m] ours"),
    ("paper_ct_s", "CT [s] paper"),
    ("ct_s", "CT [s] ours"),
    ("paper_pt_ms", "PT [ms] paper"),
    ("pt_ms", "PT [ms] ours"),
    ("pulses", "pulses"),
    ("reached", "reached"),
    ("collisions", "collisions"),
    ("min_clearance_m", "min clearance [m]"),
    ("time_to_goal_s", "time to goal [s]"),
)

TABLE3_NOTES = """\
Paper: Table III of Osmic, Velagic & Tahirovic (MATLAB/Simulink). Ours: `vtpc-bench table3`,
one `vtpc-world` and one `vtpc-agent` process per robot over Zenoh, lockstep clock,
dt = 0.05 s. CT (computational time) is the sum, PT (pulse time) the mean, of the agent's
per-pulse wall time for planner + fuzzy controller (`compute_s`); "pulses" is how many there
were. The paper's CT/PT imply about 40 planning pulses per run; ours re-plans every 50 ms
tick, hence many more pulses, each far cheaper. The paper gives no coordinates: the
scenarios (world/scenarios/fig09..fig12) are built to what it describes, with the same order
of path length.
"""


def _fmt(v: Any, nd: int) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


_DIGITS = {
    "paper_path_m": 3,
    "path_m": 3,
    "paper_ct_s": 4,
    "ct_s": 4,
    "paper_pt_ms": 3,
    "pt_ms": 3,
    "min_clearance_m": 3,
    "time_to_goal_s": 2,
}


def table3_rows(name: str, metrics: dict[str, Any] | None) -> list[dict[str, Any]]:
    """One row per robot of a run's metrics.json beside the paper's values (a run that
    produced no metrics gives one row with our columns empty)."""
    paper = PAPER_TABLE3.get(name)
    base: dict[str, Any] = {
        "figure": paper.figure if paper else None,
        "scenario": name,
        "paper_path_m": paper.path_length_m if paper else None,
        "paper_ct_s": paper.computational_time_s if paper else None,
        "paper_pt_ms": paper.pulse_time_ms if paper else None,
    }
    if metrics is None:
        return [{**base, "robot": None, "reached": False}]
    rows = []
    for r in metrics["robots"]:
        rows.append(
            {
                **base,
                "robot": r["id"],
                "path_m": r["path_length_m"],
                "ct_s": r["computational_time_s"],
                "pt_ms": r["pulse_time_ms"],
                "pulses": r.get("planner_calls"),
                "reached": bool(r["reached"]),
                "collisions": r["collisions"],
                "min_clearance_m": r["min_clearance_m"],
                "time_to_goal_s": r["time_to_goal_s"],
            }
        )
    return rows


def table3_markdown(rows: list[dict[str, Any]]) -> str:
    head = "| " + " | ".join(title for _, title in TABLE3_COLUMNS) + " |"
    rule = (
        "|"
        + "|".join("---:" if k not in ("scenario", "reached") else "---" for k, _ in TABLE3_COLUMNS)
        + "|"
    )
    body = [
        "| " + " | ".join(_fmt(row.get(k), _DIGITS.get(k, 3)) for k, _ in TABLE3_COLUMNS) + " |"
        for row in rows
    ]
    return "\n".join([head, rule, *body]) + "\n"


def table3_csv(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=[k for k, _ in TABLE3_COLUMNS], lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: ("" if row.get(k) is None else row.get(k)) for k, _ in TABLE3_COLUMNS})
    return buf.getvalue()


def _table3_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="writes table3.md, table3.csv, one figure and one run folder per scenario",
    )
    p.add_argument(
        "--figures",
        type=Path,
        metavar="DIR",
        help="write the figures here instead of --out (e.g. docs/)",
    )
    p.add_argument(
        "--scenarios",
        nargs="+",
        default=list(PAPER_TABLE3),
        metavar="NAME",
        help="default: the four of Table III",
    )
    p.add_argument("--planner", help="planner for every robot (default: the scenario's)")
    p.add_argument("--timeout", type=float, metavar="S", help="wall-clock limit per run [s]")


@subcommand(
    "table3", "Figs. 9-12 through the distributed runtime vs the paper's Table III", _table3_args
)
def cmd_table3(args: argparse.Namespace) -> int:
    with signals_stop() as stop:
        return _table3(args, stop)


def _table3(args: argparse.Namespace, stop: threading.Event) -> int:
    from tools.plot import draw_run
    from tools.run import run_scenario

    out: Path = args.out
    figures: Path = args.figures or out
    out.mkdir(parents=True, exist_ok=True)
    figures.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    ok = True
    for name in args.scenarios:
        if stop.is_set():
            print("vtpc-bench table3: interrupted", file=sys.stderr)
            return 130
        try:
            sc = load(name)
        except ScenarioError as e:
            print(f"vtpc-bench table3: {e}", file=sys.stderr)
            return EXIT_USAGE
        run_dir = out / sc.name
        t0 = time.monotonic()
        print(f"table3: running {sc.name} ...", file=sys.stderr, flush=True)
        try:
            metrics: dict[str, Any] | None = run_scenario(
                name, run_dir, planner=args.planner, timeout=args.timeout, stop=stop
            )
        except RuntimeError as e:
            print(f"vtpc-bench table3: {sc.name}: {e}", file=sys.stderr)
            metrics = None
        got = table3_rows(sc.name, metrics)
        rows += got
        ok &= all(r["reached"] and r.get("collisions") == 0 for r in got)
        if metrics is not None:
            parts = ", ".join(f"R{r['robot']} {r['path_m']:.2f} m" for r in got)
            state = "all reached" if metrics["all_reached"] else metrics["finish_reason"]
            png = draw_run(
                sc, run_dir, figures / f"{sc.name}.png", title=f"{sc.name}: {parts} ({state})"
            )
            print(
                f"table3: {sc.name} done in {time.monotonic() - t0:.1f} s -> {png}",
                file=sys.stderr,
                flush=True,
            )
    md = table3_markdown(rows)
    (out / "table3.md").write_text("# Table III, paper vs vtpc\n\n" + md + "\n" + TABLE3_NOTES)
    (out / "table3.csv").write_text(table3_csv(rows))
    print(md, end="")
    print(f"wrote {out / 'table3.md'}, {out / 'table3.csv'}, figures in {figures}", file=sys.stderr)
    return EXIT_OK if ok else EXIT_FAILED


# --- main ----------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="vtpc-bench", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for sc in SUBCOMMANDS.values():
        sp = sub.add_parser(sc.name, help=sc.help, description=sc.help)
        sc.configure(sp)
        sp.set_defaults(func=sc.run)
    for name in MODULES:
        if importlib.util.find_spec(name) is not None:
            importlib.import_module(name).register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    code: int = args.func(args)
    return code


if __name__ == "__main__":
    sys.exit(main())
