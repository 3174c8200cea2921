"""The paper's scenarios (Figs. 9-13): they validate, round-trip through the file format,
match their generated counterparts, and reach every goal through the real processes."""

from __future__ import annotations

import csv
import importlib.util
import itertools
import json
import math
import re
from pathlib import Path

import msgspec
import pytest

from tools import bench
from tools.run import run_scenario
from world import generate, movers, shapes
from world.scenario import Scenario, builtin_names, load, loads

PAPER = ["fig09_narrow", "fig10_cluttered", "fig11_dynamic2", "fig12_dynamic3", "fig13_crossing"]


def _static(sc: Scenario) -> shapes.StaticMap:
    return shapes.build_static_map(
        sc.bounds,
        [(r.center, r.size, r.angle) for r in sc.rects],
        [(w.points, w.thickness) for w in sc.walls],
        [(c.center, c.radius) for c in sc.circles],
    )


def _without_source(sc: Scenario) -> Scenario:
    return msgspec.structs.replace(sc, source="")


def test_every_paper_figure_is_a_builtin() -> None:
    assert set(PAPER) <= set(builtin_names())


@pytest.mark.parametrize("name", builtin_names())
def test_builtin_validates_and_says_what_it_models(name: str) -> None:
    sc = load(name)
    assert sc.name == name
    assert not movers.check(sc.movers, _static(sc))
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
        bench.table3_rows(name, m)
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


def test_table3_rows_sit_beside_the_paper() -> None:
    rows = bench.table3_rows("fig09_narrow", _fake_metrics(22.76))
    md = bench.table3_markdown(rows)
    line = md.splitlines()[2]
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[:5] == ["9", "fig09_narrow", "0", "21.971", "22.760"]
    assert cells[5:9] == ["0.3170", "0.2500", "8.241", "0.200"]
    assert cells[10:] == ["yes", "0", "0.086", "62.60"]
    failed = bench.table3_markdown(bench.table3_rows("fig10_cluttered", None))
    assert "| NO |" in failed and "32.435" in failed
    rows_csv = list(csv.DictReader(bench.table3_csv(rows).splitlines()))
    assert rows_csv[0]["path_m"] == "22.76" and rows_csv[0]["paper_path_m"] == "21.971"


def test_bench_registry_refuses_duplicates_and_builds_subparsers() -> None:
    assert "table3" in bench.SUBCOMMANDS
    assert bench.SUBCOMMANDS["table3"].run is bench.cmd_table3
    with pytest.raises(ValueError, match="already registered"):
        bench.subcommand("table3", "again", lambda p: None)(lambda a: 0)
    args = bench.build_parser().parse_args(["table3", "--out", "x"])
    assert args.func is bench.cmd_table3 and args.scenarios == list(bench.PAPER_TABLE3)
    # subcommands kept in their own modules join the same parser
    help_text = bench.build_parser().format_help()
    for mod in bench.MODULES:
        if importlib.util.find_spec(mod) is not None:
            assert mod.rsplit("_", 1)[1] in help_text


def test_table3_runs_and_writes_table_csv_and_figures(tmp_path: Path) -> None:
    code = bench.main(["table3", "--out", str(tmp_path), "--scenarios", "fig12_dynamic3"])
    assert code == 0
    md = (tmp_path / "table3.md").read_text()
    assert "| 12 | fig12_dynamic3 | 0 | 11.200 |" in md
    (row,) = csv.DictReader((tmp_path / "table3.csv").read_text().splitlines())
    assert row["reached"] == "True" and row["collisions"] == "0"
    assert math.isclose(float(row["path_m"]), 11.2, rel_tol=0.15)
    png = tmp_path / "fig12_dynamic3.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "fig12_dynamic3" / "metrics.json").exists()
