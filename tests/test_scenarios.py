"""The paper's scenarios (Figs. 9-13): they validate, round-trip through the file format,
match their generated counterparts, and reach every goal through the real processes."""

from __future__ import annotations

import csv
import itertools
import json
import math
import re
from pathlib import Path

import msgspec
import pytest

from vtpc.tools.bench import cli
from vtpc.tools.bench import table3 as bench
from vtpc.tools.launch.run import run_scenario
from vtpc.world import generate, movers, shapes
from vtpc.world.scenario import builtin_names, load, loads
from vtpc.world.scenario_types import Scenario

PAPER = ["fig09_narrow", "fig10_cluttered", "fig11_dynamic2", "fig12_dynamic3", "fig13_crossing"]


def _without_source(sc: Scenario) -> Scenario:
    return msgspec.structs.replace(sc, source="")


def test_every_paper_figure_is_a_builtin() -> None:
    assert set(PAPER) <= set(builtin_names())


@pytest.mark.parametrize("name", builtin_names())
def test_builtin_validates_and_says_what_it_models(name: str) -> None:
    sc = load(name)
    assert sc.name == name
    assert not movers.check(sc.movers, shapes.StaticMap.from_scenario(sc))
    fig = re.match(r"fig(\d+)_", name)
    if fig:
        assert f"Fig. {int(fig.group(1))}" in sc.description
    assert len(sc.description) > 80


@pytest.mark.parametrize("name", builtin_names())
def test_builtin_round_trips_through_the_file_format(name: str) -> None:
    sc = load(name)
    text = generate.dumps(generate.to_file(sc))
    again = loads(text, f"{name}-roundtrip.toml")
    assert _without_source(again) == _without_source(sc)


def test_fig10_is_its_generated_counterpart() -> None:
    # fig10's rectangles are `vtpc-scenario clutter --seed 16 --obstacles 34 --size 27,19`,
    # rounded to two decimals; the generator must keep producing them.
    gen = generate.clutter(16, 34, (27.0, 19.0))
    fig = load("fig10_cluttered")
    assert len(fig.rects) == len(gen.rects) == 34
    for a, b in zip(fig.rects, gen.rects, strict=True):
        assert a.center == pytest.approx(b.center, abs=0.005 + 1e-9)
        assert a.size == pytest.approx(b.size, abs=0.005 + 1e-9)
        assert a.angle == pytest.approx(b.angle, abs=0.005 + 1e-9)
    assert fig.robots[0].start[:2] == gen.robots[0].start[:2]
    assert fig.robots[0].goal == gen.robots[0].goal


def test_fig11_reaches_its_goal_through_the_distributed_runtime(tmp_path: Path) -> None:
    # real processes: one vtpc-world and one vtpc-agent, lockstep
    m = run_scenario("fig11_dynamic2", tmp_path / "run")
    assert m["_world_exit"] == 0 and m["finish_reason"] == "all_done"
    assert m["all_reached"] and m["collisions"] == 0
    (r,) = m["robots"]
    assert r["min_clearance_m"] > 0.0
    assert r["missed_ticks"] == 0
    assert r["path_length_m"] == pytest.approx(16.1, rel=0.15)  # the paper's Table III
    # the movers moved and were recorded (the figure's red tracks)
    lines = (tmp_path / "run" / "trajectory.jsonl").read_text().splitlines()
    movers = [json.loads(line)["movers"] for line in lines]
    assert len(movers) > 100 and all(len(ms) == 2 for ms in movers)  # fig11 has two movers
    for k in range(2):  # each travelled (at up to 0.4 m/s for the whole run)
        assert sum(math.dist(a[k], b[k]) for a, b in itertools.pairwise(movers)) > 1.0


@pytest.mark.slow
@pytest.mark.parametrize("name", PAPER)
def test_paper_scenarios_reach_with_no_collision(name: str, tmp_path: Path) -> None:
    m = run_scenario(name, tmp_path / "run")
    assert m["all_reached"] and m["collisions"] == 0, bench.table3_markdown(
        bench.table3_rows(name, bench.REFERENCE, m)
    )
    for r in m["robots"]:
        assert r["min_clearance_m"] > 0.0
        paper = bench.PAPER_TABLE3.get(name)
        if paper is not None:
            assert r["path_length_m"] == pytest.approx(paper.path_length_m, rel=0.15)


# --- vtpc-bench table3 ---------------------------------------------------------------------


def _fake_metrics(path: float, reached: bool = True) -> dict[str, object]:
    return {
        "all_reached": reached,
        "finish_reason": "all_done",
        "robots": [
            {
                "id": 0,
                "path_length_m": path,
                "computational_time_s": 0.25,
                "pulse_time_ms": 0.2,
                "planner_calls": 1250,
                "reached": reached,
                "collisions": 0,
                "min_clearance_m": 0.086,
                "time_to_goal_s": 62.6 if reached else None,
            }
        ],
    }


def _cells(md: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip("|").split("|")] for line in md.splitlines()[2:]]


def test_table3_rows_sit_beside_the_paper() -> None:
    v = bench.Variant("vtpc", "waypoint", "cone")
    rows = [
        bench.paper_row("fig09_narrow"),
        *bench.table3_rows("fig09_narrow", v, _fake_metrics(22.76), {0: 31}, True),
    ]
    paper, ours = _cells(bench.table3_markdown(rows))
    # the paper's Table III, Fig. 9; its VTPC plans are CT/PT = 0.317 s / 8.241 ms = 38.47 -> 38
    assert paper == ["9", "fig09_narrow", "paper", "waypoint", "-", "-", "21.971", "0.3170",
                     "8.241", "38", "-", "-", "-", "-", "-"]  # fmt: skip
    assert ours == ["9", "fig09_narrow", "vtpc", "waypoint", "cone", "0", "22.760", "0.2500",
                    "0.200", "31", "1250", "yes", "0", "0.086", "62.60"]  # fmt: skip
    # the implied counts of Figs. 9-12: 38.47, 35.42, 29.99, 24.67 iterations
    assert [p.plans for p in bench.PAPER_TABLE3.values()] == [38, 35, 30, 25]
    inexact = bench.table3_rows("fig09_narrow", v, _fake_metrics(22.76), {0: 31}, False)
    assert _cells(bench.table3_markdown(inexact))[0][9] == "~31"
    failed = bench.table3_markdown(bench.table3_rows("fig10_cluttered", v, None))
    assert "| NO |" in failed and "| 10 | fig10_cluttered | vtpc | waypoint | cone |" in failed
    rows_csv = list(csv.DictReader(bench.table3_csv(rows).splitlines()))
    assert rows_csv[0]["path_m"] == "21.971" and rows_csv[0]["plans"] == "38"
    assert rows_csv[1]["path_m"] == "22.76" and rows_csv[1]["sonar"] == "cone"
    assert rows_csv[1]["replay_exact"] == "True"


def test_table3_variants_run_every_schedule_only_where_a_planner_reads_it() -> None:
    got = bench.variants(["vtpc", "vtpc-nav"], ["pulse", "waypoint"], ["ray", "cone"])
    assert [v.tag for v in got] == [
        "vtpc-pulse-ray", "vtpc-pulse-cone", "vtpc-waypoint-ray", "vtpc-waypoint-cone",
        "vtpc-nav-ray", "vtpc-nav-cone",
    ]  # fmt: skip
    args = cli.build_parser().parse_args(["table3", "--out", "x", "--sonar", "cone"])
    assert (args.planners, args.replan, args.sonar) == ("vtpc,vtpc-nav", ["pulse", "waypoint"],
                                                        ["cone"])  # fmt: skip
    with pytest.raises(SystemExit, match=r"^2$"):  # argparse's exit status for a bad value
        cli.build_parser().parse_args(["table3", "--out", "x", "--sonar", "laser"])


def test_bench_registry_refuses_duplicates_and_builds_subparsers() -> None:
    assert [c.name for c in cli.COMMANDS] == [
        "table3",
        "scale",
        "soak",
        "table4",
        "suite",
        "sweep",
        "pulse",
    ]
    with pytest.raises(ValueError, match="subcommand table3 is listed twice"):
        cli.build_parser([*cli.COMMANDS, cli.COMMANDS[0]])
    args = cli.build_parser().parse_args(["table3", "--out", "x"])
    assert args.func is bench.cmd_table3 and args.scenarios == list(bench.PAPER_TABLE3)
    help_text = cli.build_parser().format_help()
    assert all(c.name in help_text and c.help[:20] in help_text for c in cli.COMMANDS)


def test_table3_runs_both_schedules_and_writes_table_csv_and_figures(tmp_path: Path) -> None:
    # Fig. 12 (one robot, three movers), vtpc under exact rays, both schedules: two runs of
    # real processes, about 5 s
    code = cli.main(
        ["table3", "--out", str(tmp_path), "--scenarios", "fig12_dynamic3", "--planners",
         "vtpc", "--sonar", "ray", "--replan", "pulse,waypoint"]
    )  # fmt: skip
    assert code == 0
    paper, pulse, waypoint = _cells((tmp_path / "table3.md").read_text().split("\n\n")[1])
    # the paper's Fig. 12: 11.2 m, CT 0.215 s, PT 8.716 ms, so 0.215 / 0.008716 = 24.67 -> 25
    assert paper == ["12", "fig12_dynamic3", "paper", "waypoint", "-", "-", "11.200", "0.2150",
                     "8.716", "25", "-", "-", "-", "-", "-"]  # fmt: skip
    assert pulse[:6] == ["12", "fig12_dynamic3", "vtpc", "pulse", "ray", "0"]
    assert waypoint[:6] == ["12", "fig12_dynamic3", "vtpc", "waypoint", "ray", "0"]
    rows = list(csv.DictReader((tmp_path / "table3.csv").read_text().splitlines()))
    assert [r["planner"] for r in rows] == ["paper", "vtpc", "vtpc"]
    for r in rows[1:]:
        assert r["reached"] == "True" and r["collisions"] == "0" and r["replay_exact"] == "True"
        assert math.isclose(float(r["path_m"]), 11.2, rel_tol=0.2)
    # per pulse, every pulse runs VTPC; on Algorithm 1's schedule only one in many does
    # (0.6 m way-points on an ~12 m path: a few tens, as the paper's 25)
    assert int(rows[1]["plans"]) == int(rows[1]["pulses"]) > 400
    assert int(rows[2]["plans"]) < 100 < int(rows[2]["pulses"])
    text = (tmp_path / "scenarios" / "fig12_dynamic3-vtpc-waypoint-ray.toml").read_text()
    assert 'replan = "waypoint"' in text and 'sonar_model = "ray"' in text
    png = tmp_path / "fig12_dynamic3-ray.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "fig12_dynamic3-vtpc-waypoint-ray" / "metrics.json").exists()
    assert (tmp_path / "fig12_dynamic3-vtpc-waypoint-ray" / "paths.png").exists()


def test_the_sonar_override_changes_what_the_robot_sees_and_where_it_drives() -> None:
    # in process (tools/launch/inproc.py, the same lockstep arithmetic), about 3 s: Fig. 10 under
    # the figure's exact rays and under 30° cones
    from vtpc.tools.launch import inproc
    from vtpc.world.scenario import with_robot_fields
    from vtpc.world.sim import World

    ray = load("fig10_cluttered")
    cone = with_robot_fields(ray, sonar_model="cone")
    a, b = World(ray).scans()[0], World(cone).scans()[0]
    assert (b <= a).all() and (b < a).any()  # a cone holds its ray: never a farther echo
    runs = [inproc.run(sc) for sc in (ray, cone)]
    assert all(r["reached"] == 1 and r["collisions"] == 0 for r in runs)
    la, lb = (r["robots"][0]["path_length_m"] for r in runs)
    assert la != lb
