"""The scenario families (world/families.py) and ``vtpc-bench suite`` (tools/bench/suite.py)."""

from __future__ import annotations

import csv
import functools
import math
import subprocess
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import pytest
from PIL import Image

from tests.conftest import inproc_runs
from vtpc.tools.bench import suite as bench_suite
from vtpc.tools.bench import suite_tables
from vtpc.tools.launch.procs import script
from vtpc.tools.scenario_cli import main as scenario_main
from vtpc.world import families, generate, shapes
from vtpc.world.placement import BODY
from vtpc.world.scenario import loads
from vtpc.world.scenario_types import RobotDefaults, Scenario

FAMILIES = list(families.FAMILIES)
DEFAULT = RobotDefaults().planner
scenario = functools.cache(families.scenario)  # the tests share each generated scenario


def _text(family: str, seed: int) -> str:
    """``families.text`` of the cached scenario."""
    return generate.dumps(scenario(family, seed), omit_defaults=True)


def _gap(sc: Scenario, pts: np.ndarray) -> np.ndarray:
    """Each robot's disc at ``pts`` (N, 2) against the static map [m]."""
    return shapes.clearance(
        pts, np.array([r.radius for r in sc.robots]), shapes.StaticMap.from_scenario(sc)
    )


# --- the families ----------------------------------------------------------------------------


def test_the_issue_families_are_all_there() -> None:
    assert FAMILIES == [
        "clutter", "door", "door_swap", "trap_u", "trap_l", "trap_c",
        "slalom", "corridor", "circle", "movers", "mixed",
    ]  # fmt: skip
    # the default seeds 1-6 give 11 x 6 = 66 >= 60 scenarios
    assert len(FAMILIES) * len(bench_suite.seed_list(bench_suite.DEFAULT_SEEDS)) == 66


@pytest.mark.parametrize("family", FAMILIES)
def test_every_scenario_of_seeds_1_to_20_is_valid(family: str) -> None:
    for seed in range(1, 21):
        text = _text(family, seed)
        sc = loads(text, f"{family} {seed}")  # the loader's own checks, movers included
        assert "planner" not in text and "[robot]" not in text  # the defaults apply
        assert all(r.planner == DEFAULT for r in sc.robots)
        starts = np.array([r.start[:2] for r in sc.robots])
        goals = np.array([r.goal for r in sc.robots])
        for pts in (starts, goals):
            assert _gap(sc, pts).min() >= families.MARGIN, (sc.name, _gap(sc, pts))
            d = np.hypot(*(pts[:, None] - pts[None]).T) + np.eye(len(pts)) * 1e9
            assert d.min() >= 2 * BODY + families.MARGIN, sc.name
            for m in sc.movers:
                near = np.hypot(*(pts - m.start).T) - BODY - m.radius
                assert near.min() >= families.MARGIN, sc.name
        assert all(families.reachable(sc)), sc.name
        longest = max(math.dist(r.start[:2], r.goal) for r in sc.robots)
        assert sc.max_time == round(3 * longest / 0.5 + 60.0, 1)


def test_family_ranges() -> None:
    """The counts the issue asks for, over seeds 1-20."""

    def counts(family: str, what: str) -> set[int]:
        return {len(getattr(scenario(family, s), what)) for s in range(1, 21)}

    assert counts("clutter", "robots") == {1, 2, 3}
    assert counts("door", "robots") == {1, 2} and counts("door_swap", "robots") == {2}
    assert counts("circle", "robots") <= set(range(4, 13)) and len(counts("circle", "robots")) > 4
    assert counts("movers", "movers") <= set(range(3, 9)) and len(counts("movers", "movers")) > 3
    assert counts("door", "walls") == {2}  # the wall either side of the one door
    for s in range(1, 21):
        sf = scenario("mixed", s)
        assert sf.robots and sf.movers and (sf.rects or sf.circles)


@pytest.mark.parametrize("family", FAMILIES)
def test_generation_is_a_function_of_the_seed(family: str) -> None:
    assert families.scenario(family, 3) == families.scenario(family, 3)  # not the cache

    def geometry(seed: int) -> bytes:  # everything but the name, description and seed
        sf = scenario(family, seed)
        return msgspec.json.encode(msgspec.structs.replace(sf, name="", description="", seed=0))

    assert len({geometry(s) for s in range(1, 6)}) == 5


def test_the_door_is_off_every_straight_line() -> None:
    for seed in range(1, 21):
        sc = loads(_text("door", seed))
        smap = shapes.StaticMap.from_scenario(sc)
        for r in sc.robots:  # a point every 5 cm along the line hits the wall somewhere
            s = np.linspace(0, 1, 400)[:, None]
            line = np.array(r.start[:2]) * (1 - s) + np.array(r.goal) * s
            assert shapes.clearance(line, r.radius, smap).min() < 0, sc.name


def test_reachable_sees_a_closed_wall_and_a_door() -> None:
    def room(gap: float) -> Scenario:
        # a 0.1 m wall across a 10 x 6 m room at x = 5 with a door of `gap` m from y = 2
        return loads(
            f"""name = "d"
bounds = [0.0, 0.0, 10.0, 6.0]
[[robots]]
id = 0
start = [2.0, 3.0, 0.0]
goal = [8.0, 3.0]
[[walls]]
points = [[5.0, 0.0], [5.0, 2.0]]
[[walls]]
points = [[5.0, {2.0 + gap}], [5.0, 6.0]]
"""
        )

    # the disc grown to 0.25 + 0.05 = 0.3 m needs a door wider than 0.6 m
    assert families.reachable(room(0.5)) == [False]
    assert families.check(room(0.5)) == ["robot 0: goal not reachable from the start"]
    assert families.reachable(room(0.8)) == [True]  # 0.2 m of free centres: two 0.1 m cells
    assert families.check(room(0.8)) == []


def test_check_reports_a_start_too_close_to_a_wall() -> None:
    sc = loads(
        """name = "c"
bounds = [0.0, 0.0, 10.0, 6.0]
[[robots]]
id = 0
start = [0.55, 3.0, 0.0]
goal = [8.0, 3.0]
"""
    )
    # 0.55 m from the boundary wall: the disc (0.25 m) keeps 0.30 m < 0.4 m
    assert families.check(sc) == ["robot 0: start 0.30 m from the static map"]


def test_family_command_writes_a_file_vtpc_run_can_load(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "door3.toml"
    assert scenario_main(["family", "door", "--seed", "3", "-o", str(out)]) == 0
    assert out.read_text() == families.text("door", 3)
    assert loads(out.read_text()).name == "door_s3"
    with pytest.raises(SystemExit, match=r"^2$"):  # argparse: not a family
        scenario_main(["family", "nope", "--seed", "1"])
    assert "invalid choice" in capsys.readouterr().err


# --- the suite's pure parts ------------------------------------------------------------------


def test_seed_lists() -> None:
    assert bench_suite.seed_list("1-6") == [1, 2, 3, 4, 5, 6]
    assert bench_suite.seed_list("3,1,2-3") == [1, 2, 3]
    for bad in ("", "6-1", "a", "1-"):
        with pytest.raises(Exception, match="--seeds"):
            bench_suite.seed_list(bad)


def test_default_planners_start_with_the_scenario_default() -> None:
    got = bench_suite.default_planners()
    assert got[0] == DEFAULT and {"vtpc", "dstar"} <= set(got) and len(got) == len(set(got))


def _row(
    scenario: str, reached: bool, ratio: float, ttg: float, hit: int, fault: int
) -> dict[str, object]:
    return {
        "family": "f",
        "planner": "p",
        "scenario": scenario,
        "reached": reached,
        "path_ratio": ratio,
        "time_to_goal_s": ttg if reached else None,
        "collisions": hit,
        "collisions_at_fault": fault,
        "wall_s": 1.5,
    }


def test_summarise_exact_numbers() -> None:
    rows = [
        _row("a", True, 1.2, 10.0, 0, 0),
        _row("a", True, 1.4, 20.0, 0, 0),  # scenario a: both reached
        _row("b", True, 1.0, 30.0, 0, 0),
        _row("b", False, 3.0, 0.0, 1, 1),  # scenario b: one collided at fault
        _row("c", False, 2.0, 0.0, 1, 0),  # scenario c: hit while standing
    ]
    s = suite_tables.summarise("f", "p", rows)
    assert s["scenarios"] == 3 and s["success"] == round(1 / 3, 4)  # only a
    assert (s["reached"], s["robots"]) == (3, 5)
    assert (s["collisions_at_fault"], s["collisions_other"]) == (1, 1)
    assert s["path_ratio"] == pytest.approx((1.2 + 1.4 + 1.0) / 3)  # reached robots only
    assert s["time_to_goal_s"] == pytest.approx(20.0)  # (10 + 20 + 30) / 3
    assert s["wall_s"] == 4.5  # one 1.5 s run per scenario, 3 scenarios


def test_compare_names_every_difference() -> None:
    mine = [
        {"id": 0, "reached": True, "collisions": 0, "time_to_goal_s": 9.0, "path_length_m": 5.0}
    ]
    same = {"robots": [{**mine[0]}]}
    assert bench_suite.compare(mine, same) == []
    other = {"robots": [{**mine[0], "reached": False, "path_length_m": 5.1}]}
    got = bench_suite.compare(mine, other)
    assert len(got) == 2 and "reached True in process, False distributed" in got[0]
    assert "path 5.000000 m in process, 5.100000 m distributed" in got[1]
    assert bench_suite.sample(10, 1) == [5] and bench_suite.sample(4, 9) == [0, 1, 2, 3]


# --- the command -----------------------------------------------------------------------------


def _csv(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_bench_suite_writes_the_tables_and_the_distributed_sample_matches(
    tmp_path: Path,
) -> None:
    done = subprocess.run(
        [
            *(script("vtpc-bench"), "suite", "--families", "clutter,door", "--seeds", "1"),
            *("--planners", "dstar", "--out", str(tmp_path), "--jobs", "2", "--distributed", "1"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr  # every run finished and the sample matched
    table = _csv(tmp_path / "suite.csv")
    # 2 families x 1 planner + 1 total row for the planner = 3 rows
    assert [(r["family"], r["planner"]) for r in table] == [
        ("clutter", "dstar"),
        ("door", "dstar"),
        ("all", "dstar"),
    ]
    assert list(table[0]) == [c.key for c in suite_tables.FAMILY_COLUMNS]
    runs = _csv(tmp_path / "suite_runs.csv")
    robots = {f: len(families.scenario(f, 1).robots) for f in ("clutter", "door")}
    # one row per robot: clutter_s1 has 3 robots, door_s1 2, with 1 planner: 3 + 2 = 5 rows
    assert robots == {"clutter": 3, "door": 2} and len(runs) == 5
    assert [r["scenario"] for r in runs] == ["clutter_s1"] * 3 + ["door_s1"] * 2
    total = table[2]
    assert int(total["robots"]) == 5 and int(total["scenarios"]) == 2
    assert int(total["reached"]) == sum(r["reached"] == "True" for r in runs)
    md = (tmp_path / "suite.md").read_text()
    assert md.count("\n| ") == 4  # header + 3 rows (the rule line starts "|-")
    # sample(2 runs, 1) = the middle one, door_s1, run as one world + 2 agent processes
    assert "`door_s1` with `dstar` (2 robots" in md and "): same" in md
    assert (tmp_path / "distributed" / "door_s1-dstar" / "metrics.json").exists()
    assert sorted(p.name for p in (tmp_path / "scenarios").iterdir()) == [
        "clutter_s1.toml",
        "door_s1.toml",
    ]
    with Image.open(tmp_path / "suite.png") as im:
        assert im.width > 300 and im.height > 200
    assert "suite: 2/2 " in done.stderr  # progress: done/total


def test_bench_suite_refuses_an_unknown_planner_or_family(tmp_path: Path) -> None:
    cmd = [script("vtpc-bench"), "suite", "--seeds", "1", "--out", str(tmp_path)]
    bad = subprocess.run([*cmd, "--planners", "nope"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "unknown planner 'nope'" in bad.stderr
    bad = subprocess.run([*cmd, "--families", "nope"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "unknown nope" in bad.stderr


# --- one seed per family with the default planner (make test) --------------------------------


@pytest.fixture(scope="module")
def seed_1_runs(request: pytest.FixtureRequest) -> dict[str, dict[str, Any]]:
    """``inproc.run`` of seed 1 of every family the session runs the test below for, all
    started together (conftest's ``inproc_runs``); no planner named: each robot's, the
    loader's default."""
    wanted = [
        str(item.callspec.params["family"])
        for item in request.session.items
        if isinstance(item, pytest.Function)
        and item.originalname == "test_default_planner_succeeds_on_seed_1"
    ]
    runs = inproc_runs([loads(families.text(f, 1)) for f in wanted])
    return dict(zip(wanted, runs, strict=True))


@pytest.mark.suite
@pytest.mark.parametrize("family", FAMILIES)
def test_default_planner_succeeds_on_seed_1(
    family: str, seed_1_runs: dict[str, dict[str, Any]]
) -> None:
    res = seed_1_runs[family]
    assert all(r["reached"] for r in res["robots"]), res["robots"]
    assert sum(r["collisions_at_fault"] for r in res["robots"]) == 0, res["robots"]
