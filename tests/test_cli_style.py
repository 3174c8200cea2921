"""One CLI style for every vtpc-* command (issue 15, item 7): --help without markup, every
option with help and its default, --planner listing the planners, comma lists, --out for
outputs, vtpc-run passing the world's clock and limits through."""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import tomllib
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from vtpc.agents import cli as agent_cli
from vtpc.agents import planners
from vtpc.protocol.cli import CommaList, HelpFormatter, Stop, plain
from vtpc.tools import scenario_cli
from vtpc.tools.bench import cli as bench_cli
from vtpc.tools.launch import router
from vtpc.tools.launch import run_flags as run_cli
from vtpc.tools.launch.procs import script
from vtpc.tools.viz import bridge
from vtpc.world import cli as world_cli

PARSERS: dict[str, Callable[[], argparse.ArgumentParser]] = {
    "vtpc-world": world_cli.build_parser,
    "vtpc-agent": agent_cli.build_parser,
    "vtpc-run": run_cli.build_parser,
    "vtpc-viz": bridge.build_parser,
    "vtpc-scenario": scenario_cli.build_parser,
    "vtpc-bench": bench_cli.build_parser,
    "vtpc-router": router.build_parser,
}
MARKUP = re.compile(r"``|:(?:class|func|meth|mod|attr|data):`|`[^`\s][^`]*`")


def _all(name: str, p: argparse.ArgumentParser) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    """The parser and every subcommand's, with their names (vtpc-bench table3, ...)."""
    yield name, p
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sub, sp in a.choices.items():
                yield from _all(f"{name} {sub}", sp)


ALL = [(n, sp) for name, build in PARSERS.items() for n, sp in _all(name, build())]


def test_every_command_and_subcommand_is_covered() -> None:
    names = [n for n, _ in ALL]
    assert len(names) == 7 + 8 + 7  # the commands, vtpc-scenario's and vtpc-bench's
    assert "vtpc-bench soak" in names and "vtpc-scenario family" in names


@pytest.mark.parametrize(("name", "p"), ALL, ids=[n for n, _ in ALL])
def test_help_has_no_markup_and_every_option_its_help_and_default(
    name: str, p: argparse.ArgumentParser
) -> None:
    text = p.format_help()
    assert not MARKUP.search(text), MARKUP.search(text)
    assert isinstance(p.formatter_class, type) and issubclass(p.formatter_class, HelpFormatter)
    fmt = HelpFormatter(name)
    hidden = {a.dest for a in p._actions if a.help == argparse.SUPPRESS}
    for a in p._actions:
        if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if a.help == argparse.SUPPRESS:  # an old spelling: a visible option has its dest
            assert any(b.dest == a.dest and b.help != argparse.SUPPRESS for b in p._actions)
            continue
        assert a.help, f"{name} {a.option_strings or a.dest}: no help"
        if a.option_strings and a.nargs != 0 and not a.required:  # a value with a default
            shown = fmt._get_help_string(a) or ""
            assert "default" in shown, f"{name} {a.option_strings}: default not shown"
            if a.default not in (None, argparse.SUPPRESS):
                assert "default" in text
    assert hidden <= {a.dest for a in p._actions if a.help != argparse.SUPPRESS}


@pytest.mark.parametrize("name", list(PARSERS))
def test_help_of_every_console_script(name: str) -> None:
    r = subprocess.run([script(name), "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"usage: {name}") and "``" not in r.stdout
    assert "(default: " in r.stdout or name in ("vtpc-scenario", "vtpc-bench")


def _planner_help(name: str) -> str:
    (planner,) = [a for a in PARSERS[name]()._actions if "--planner" in a.option_strings]
    assert planner.help is not None
    return planner.help


@pytest.mark.parametrize("name", ["vtpc-agent", "vtpc-run"])
def test_planner_lists_the_registered_planners(name: str) -> None:
    text = _planner_help(name)
    for known in planners.names():
        assert re.search(rf"(?<![\w-]){re.escape(known)}(?![\w-])", text), known
    assert "package.module:Class" in text
    # the world only passes the name on (its agents may run elsewhere, with other plug-ins;
    # world/ never imports agents/): it says where the list is
    assert "vtpc-agent --help lists them" in _planner_help("vtpc-world")


def test_plain_strips_rest_markup() -> None:
    assert plain("``vtpc-run`` and :class:`Fleet`, `x`, *is*") == "vtpc-run and Fleet, x, is"
    assert plain("3 * 4 * 5, a*b, N x 16") == "3 * 4 * 5, a*b, N x 16"  # not emphasis


def test_lists_are_comma_separated_and_the_old_space_form_still_parses() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--x", action=CommaList, default=["d"], type=int)
    assert p.parse_args([]).x == ["d"]
    assert p.parse_args(["--x", "1,2"]).x == [1, 2]
    assert p.parse_args(["--x", "1,2", "3"]).x == [1, 2, 3]  # the old space-separated form
    assert p.parse_args(["--x", "1", "--x", "2,3"]).x == [1, 2, 3]
    with pytest.raises(SystemExit, match="2"):  # argparse's usage error
        p.parse_args(["--x", "1,b"])
    bench = bench_cli.build_parser()
    a = bench.parse_args(["table3", "--out", "o", "--scenarios", "fig09_narrow,fig10_cluttered"])
    b = bench.parse_args(["table3", "--out", "o", "--scenarios", "fig09_narrow", "fig10_cluttered"])
    assert a.scenarios == b.scenarios == ["fig09_narrow", "fig10_cluttered"]
    w = world_cli.build_parser().parse_args(
        ["--connect", "tcp/a:1,tcp/b:2", "--connect", "tcp/c:3"]
    )
    assert w.connect == ["tcp/a:1", "tcp/b:2", "tcp/c:3"]


def test_the_output_is_out_everywhere_and_the_old_spellings_still_work() -> None:
    w = world_cli.build_parser()
    assert (
        w.parse_args(["--out", "d"]).record == w.parse_args(["--record", "d"]).record == Path("d")
    )
    v = bridge.build_parser()
    assert v.parse_args(["--out", "r.rrd"]).save == v.parse_args(["--save", "r.rrd"]).save
    s = scenario_cli.build_parser()
    got = {
        s.parse_args(["plot", "fig13_crossing", flag, "m.png"]).output
        for flag in ("--out", "-o", "--output")
    }
    assert got == {Path("m.png")}
    assert s.parse_args(["circle", "--robots", "2", "--radius", "2", "--out", "c.toml"]).output
    assert "--output" not in s.format_help() and "--save" not in v.format_help()


def test_a_stop_exits_128_plus_its_signal() -> None:
    stop = Stop()
    assert stop.exit_code() == 130  # set in code, or not at all: the run's own 130
    stop.by(15)
    stop.by(2)  # the first signal is the one remembered
    assert stop.is_set() and stop.exit_code() == 143 and stop.exit_code(0) == 0


def test_vtpc_run_passes_the_worlds_clock_seed_and_limits(tmp_path: Path) -> None:
    args = run_cli.build_parser().parse_args(
        ["fig13_crossing", "--clock", "lockstep", "--seed", "5", "--max-time", "1.5"]
    )
    assert run_cli.world_flags(args) == ["--clock", "lockstep", "--seed", "5", "--max-time", "1.5"]
    out = tmp_path / "run"
    flags = ["--seed", "5", "--max-time", "1.5", "--step-timeout", "1.5", "--clock", "lockstep"]
    r = subprocess.run(
        [script("vtpc-run"), "fig13_crossing", "--out", str(out), *flags],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 1, r.stderr  # nobody reaches a goal 21 m away in 1.5 s
    m = json.loads((out / "metrics.json").read_text())
    assert (m["seed"], m["finish_reason"], m["clock"]) == (5, "max_time", "lockstep")
    assert m["ticks"] == 30 and m["sim_time_s"] == 1.5  # 1.5 s / 0.05 s
    ran = tomllib.loads((out / "scenario.toml").read_text())
    assert (ran["seed"], ran["max_time"]) == (5, 1.5)  # the record says what ran
    # the table has a legend that names every column, and a clean run logs no warning
    head, legend = r.stdout.splitlines()[0], " ".join(r.stdout.split("legend:")[1].split())
    for column in re.findall(r"[A-Za-z]+\d*", head):  # robot, planner, ..., p50, collided
        assert f"{column}" in legend, column
    for log in (out / "logs").glob("*.log"):
        assert "WARNING" not in log.read_text(), log
