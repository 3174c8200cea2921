"""vtpc-scenario: list, check, describe, draw and generate scenario files.

    vtpc-scenario list                         built-ins with their descriptions
    vtpc-scenario validate FILE...             exit 0, or print every error and exit 1
    vtpc-scenario schema                       JSON Schema of the file format
    vtpc-scenario plot FILE --out PNG          the map (paper figure style)
    vtpc-scenario plot --run DIR --out PNG     a run's map and paths (DIR from vtpc-run --out)
    vtpc-scenario circle --robots N --radius R [--out FILE]
    vtpc-scenario clutter --seed S --obstacles M --size W,H [--out FILE]
    vtpc-scenario corridor [--length L] [--width W] [--robots 1|2] [--out FILE]
    vtpc-scenario family NAME --seed S [--out FILE]  one scenario of a vtpc-bench suite family

Generators write TOML to --out FILE (-o FILE) or stdout; the logic lives in world/generate.py
and world/families.py (whose files name no planner and no robot settings: the defaults
apply). Errors are one line each, file: $.field.path: reason; never a traceback. The file
format, field by field: docs/scenarios.md.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import msgspec

from vtpc.protocol.cli import HelpFormatter, parser, plain
from vtpc.tools.launch.preflight import planner_problems
from vtpc.world import families, generate
from vtpc.world.scenario import ScenarioError, builtin_names, load, resolve
from vtpc.world.scenario_types import Scenario, ScenarioFile

EXIT_OK, EXIT_INVALID, EXIT_USAGE = 0, 1, 2


_SENTENCE_END = re.compile(r"(?<!Fig)(?<!Figs)(?<!e\.g)(?<!i\.e)\.\s")  # not "Fig. 9"


def _first_sentence(text: str) -> str:
    one = " ".join(text.split())
    parts = _SENTENCE_END.split(one, maxsplit=1)
    return parts[0] + ("." if len(parts) > 1 else "")


def check_file(name_or_file: str) -> list[str]:
    """Every problem with a scenario, each ``file: $.path: reason``; empty if it is valid.
    The loader's checks (types, unknown fields, every value's range, starts and goals, the
    movers': ``movers.check``), then whether each planner it names can be built here
    (``preflight.planner_problems``)."""
    try:
        sc = load(name_or_file)
    except ScenarioError as e:
        return str(e).splitlines()
    return [f"{resolve(name_or_file)}: {p}" for p in planner_problems(sc)]


# --- subcommands ---------------------------------------------------------------------------


def cmd_list(args: argparse.Namespace) -> int:
    for name in builtin_names():
        try:
            desc = load(name).description
        except ScenarioError as e:
            desc = f"INVALID: {str(e).splitlines()[0]}"
        if args.long:
            print(f"{name}\n  {' '.join(desc.split())}\n")
        else:
            print(f"{name:<18} {_first_sentence(desc)}")
    return EXIT_OK


def cmd_validate(args: argparse.Namespace) -> int:
    bad = 0
    for f in args.files:
        problems = check_file(f)
        if problems:
            bad += 1
            for p in problems:
                print(p)  # diagnostics are this command's output, as a linter's
        elif not args.quiet:
            print(f"{f}: ok")
    return EXIT_INVALID if bad else EXIT_OK


def cmd_schema(args: argparse.Namespace) -> int:
    schema = msgspec.json.schema(ScenarioFile)
    print(json.dumps(schema, indent=args.indent, sort_keys=True))
    return EXIT_OK


def cmd_plot(args: argparse.Namespace) -> int:
    from vtpc.tools.viz.plot import draw, draw_run

    if (args.file is None) == (args.run is None):
        print(
            "vtpc-scenario plot: give a scenario FILE or --run DIR (one of them)", file=sys.stderr
        )
        return EXIT_USAGE
    if args.output is None:
        print("vtpc-scenario plot: --out PNG is required", file=sys.stderr)
        return EXIT_USAGE
    try:
        if args.run is not None:
            run = Path(args.run)
            if not (run / "trajectory.jsonl").exists():
                print(
                    f"vtpc-scenario plot: {run}: not a run folder (no trajectory.jsonl)",
                    file=sys.stderr,
                )
                return EXIT_USAGE
            sc = load(str(run / "scenario.toml"))
            title = args.title or _run_title(sc, run)
            out = draw_run(sc, run, args.output, title=title)
        else:
            sc = load(args.file)
            out = draw(sc, args.output, title=args.title or sc.name)
    except ScenarioError as e:
        print(e, file=sys.stderr)
        return EXIT_INVALID
    except OSError as e:
        print(f"vtpc-scenario plot: {e}", file=sys.stderr)
        return EXIT_INVALID
    print(out)
    return EXIT_OK


def _run_title(sc: Scenario, run: Path) -> str:
    mpath = run / "metrics.json"
    if not mpath.exists():
        return sc.name
    try:
        m = json.loads(mpath.read_text())
        parts = [f"R{r['id']} {r['path_length_m']:.2f} m" for r in m["robots"]]
        state = "all reached" if m.get("all_reached") else m.get("finish_reason", "")
        return f"{sc.name}: {', '.join(parts)} ({state})"
    except (ValueError, KeyError, TypeError):
        return sc.name


def _emit(sf: ScenarioFile, output: Path | None, omit_defaults: bool = False) -> int:
    text = generate.dumps(sf, omit_defaults=omit_defaults)
    if output is None:
        sys.stdout.write(text)
        return EXIT_OK
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        output.write_text(text)
    except OSError as e:
        print(f"vtpc-scenario: {output}: {e.strerror or e}", file=sys.stderr)
        return EXIT_INVALID
    print(
        f"wrote {output} ({sf.name}: {len(sf.robots)} robots, {len(sf.rects)} rects, "
        f"{len(sf.walls)} walls)",
        file=sys.stderr,
    )
    return EXIT_OK


def cmd_circle(args: argparse.Namespace) -> int:
    sf = generate.circle(
        args.robots,
        args.radius,
        name=args.name,
        seed=args.seed,
        max_wheel_speed=args.max_wheel_speed,
        traffic=not args.no_traffic,
    )
    return _emit(sf, args.output)


def cmd_clutter(args: argparse.Namespace) -> int:
    sf = generate.clutter(
        args.seed,
        args.obstacles,
        args.size,
        name=args.name,
        keep_clear=args.keep_clear,
        max_wheel_speed=args.max_wheel_speed,
    )
    return _emit(sf, args.output)


def cmd_corridor(args: argparse.Namespace) -> int:
    sf = generate.corridor(
        length=args.length,
        width=args.width,
        robots=args.robots,
        name=args.name,
        max_wheel_speed=args.max_wheel_speed,
    )
    return _emit(sf, args.output)


def cmd_family(args: argparse.Namespace) -> int:
    return _emit(families.scenario(args.family, args.seed), args.output, omit_defaults=True)


# --- parser --------------------------------------------------------------------------------


def _size(text: str) -> tuple[float, float]:
    try:
        w, h = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected W,H in metres, e.g. 20,15; got {text!r}"
        ) from None
    return w, h


def _out(p: argparse.ArgumentParser, what: str, default: str = "stdout") -> None:
    """The output file option: --out (-o), and --output, its old name, hidden."""
    p.add_argument(
        "-o", "--out", dest="output", type=Path, metavar=what,
        help=f"write to this file (default: {default})",
    )  # fmt: skip
    p.add_argument("--output", dest="output", type=Path, help=argparse.SUPPRESS)


def build_parser() -> argparse.ArgumentParser:
    p = parser("vtpc-scenario", __doc__, paragraphs=3)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", help="one of:")

    def command(name: str, help_: str) -> argparse.ArgumentParser:
        return sub.add_parser(
            name, help=help_, description=plain(help_), formatter_class=HelpFormatter
        )

    s = command("list", "built-in scenarios and what they model")
    s.add_argument("-l", "--long", action="store_true", help="full descriptions")
    s.set_defaults(func=cmd_list)

    s = command(
        "validate",
        "check scenario files (types, ranges, geometry, planner names); exit 1 if any is invalid",
    )
    s.add_argument("files", nargs="+", metavar="FILE", help="TOML file or built-in name")
    s.add_argument("-q", "--quiet", action="store_true", help="print errors only")
    s.set_defaults(func=cmd_validate)

    s = command("schema", "JSON Schema of the scenario format, every field described")
    s.add_argument("--indent", type=int, default=2, help="JSON indent [spaces]")
    s.set_defaults(func=cmd_schema)

    s = command("plot", "draw a scenario, or a run's paths, to a PNG")
    s.add_argument(
        "file", nargs="?", metavar="FILE", help="TOML file or built-in name (or give --run)"
    )
    s.add_argument(
        "--run", type=Path, metavar="DIR", help="a run folder (vtpc-run --out; default: none)"
    )
    _out(s, "PNG", default="none: required")
    s.add_argument("--title", help="figure title (default: the name and path lengths)")
    s.set_defaults(func=cmd_plot)

    def gen(name: str, help_: str) -> argparse.ArgumentParser:
        g = command(name, help_)
        _out(g, "FILE")
        g.add_argument("--name", help="scenario name (default: from the parameters)")
        g.add_argument(
            "--max-wheel-speed",
            type=float,
            default=0.5,
            metavar="V",
            help="[m/s] every robot's, as the paper's figures",
        )
        return g

    g = gen("circle", "N robots on a circle swap to the antipodal points")
    g.add_argument("--robots", type=int, required=True, metavar="N", help="robots (required)")
    g.add_argument(
        "--radius", type=float, required=True, metavar="R", help="the circle's [m] (required)"
    )
    g.add_argument("--seed", type=int, default=0, help="the scenario's seed")
    g.add_argument(
        "--no-traffic",
        action="store_true",
        help="the paper's planner alone, without the fleet traffic rule (agents/traffic.py)",
    )
    g.set_defaults(func=cmd_circle)

    g = gen("clutter", "random rectangles with a free start and goal")
    g.add_argument(
        "--seed", type=int, required=True, metavar="S", help="the draw's seed (required)"
    )
    g.add_argument(
        "--obstacles", type=int, required=True, metavar="M", help="rectangles (required)"
    )
    g.add_argument(
        "--size", type=_size, required=True, metavar="W,H", help="the room [m] (required)"
    )
    g.add_argument(
        "--keep-clear",
        type=float,
        default=1.0,
        metavar="D",
        help="[m] free gap around the start and goal discs",
    )
    g.set_defaults(func=cmd_clutter)

    g = gen("corridor", "two rooms joined by a straight corridor")
    g.add_argument("--length", type=float, default=12.0, metavar="L", help="[m]")
    g.add_argument("--width", type=float, default=1.2, metavar="W", help="[m] clear width")
    g.add_argument(
        "--robots", type=int, default=1, choices=(1, 2), help="one goes through, two swap ends"
    )
    g.set_defaults(func=cmd_corridor)

    g = command("family", "one seeded scenario of a vtpc-bench suite family")
    g.add_argument(
        "family", choices=list(families.FAMILIES), metavar="NAME", help=", ".join(families.FAMILIES)
    )
    g.add_argument(
        "--seed", type=int, required=True, metavar="S", help="the draw's seed (required)"
    )
    _out(g, "FILE")
    g.set_defaults(func=cmd_family)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code: int = args.func(args)
    except ValueError as e:  # a generator's parameters that cannot work
        print(f"vtpc-scenario {args.command}: {e}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # `vtpc-scenario schema | head`
        return EXIT_OK
    return code


if __name__ == "__main__":
    sys.exit(main())
