"""The Python API (vtpc/): ``vtpc.run`` in-process and across real processes, overrides by
dotted path, scenarios changed in code, and the ``vtpc`` package over the installed folders."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

import vtpc
from vtpc.testing import Fleet, assert_all_reached, assert_no_collision_at_fault
from vtpc.tools.launch import inproc
from vtpc.world.scenario import ScenarioError, load

ROOT = Path(__file__).resolve().parents[1]


def test_run_in_process_is_the_lockstep_runner_as_rows_and_events() -> None:
    res = vtpc.run("fig13_crossing")
    raw = inproc.run(load("fig13_crossing"))
    assert (res.scenario, res.seed, res.distributed) == ("fig13_crossing", 13, False)
    assert (res.finish_reason, res.ticks, res.sim_time_s) == ("all_done", 1015, 50.75)
    assert res.ticks == raw["ticks"] and res.run_dir is None
    for row, r in zip(res.robots, raw["robots"], strict=True):
        assert row.planner == "vtpc"  # the scenario's
        assert (row.reached, row.time_to_goal_s, row.path_length_m, row.min_clearance_m) == (
            r["reached"],
            r["time_to_goal_s"],
            r["path_length_m"],
            r["min_clearance_m"],
        )
        assert row.pulse_time_ms is None  # only an agent process times its pulses
    assert res.events == (vtpc.Reached(48.7, 1), vtpc.Reached(50.75, 0))
    assert res.all_reached and res.success == 1.0 and res.collisions == ()


def test_run_distributed_gives_the_in_process_rows_from_real_processes(tmp_path: Path) -> None:
    here = vtpc.run("fig13_crossing")
    there = vtpc.run("fig13_crossing", distributed=True, out=tmp_path / "run")
    assert there.distributed and there.run_dir == tmp_path / "run"
    assert (there.run_dir / "metrics.json").exists() and (there.run_dir / "logs").is_dir()
    timed = ("computational_time_s", "pulse_time_ms")
    for a, b in zip(here.rows(), there.rows(), strict=True):
        assert {k: v for k, v in a.items() if k not in timed} == {
            k: v for k, v in b.items() if k not in timed
        }  # lockstep: the same arithmetic, to the last digit
        assert b["pulse_time_ms"] > 0
    assert here.events == there.events and here.ticks == there.ticks


def test_overrides_reach_the_processes_of_a_distributed_run(tmp_path: Path) -> None:
    res = vtpc.run("fig13_crossing", seed=4, distributed=True, out=tmp_path, max_time=2.0)
    assert (res.finish_reason, res.ticks, res.seed) == ("max_time", 40, 4)  # 2.0 s / 0.05 s
    recorded = load(str(tmp_path / "scenario.toml"))
    assert (recorded.max_time, recorded.seed) == (2.0, 4)


def test_an_override_has_one_dotted_form_spelt_two_ways() -> None:
    sc = load("fig13_crossing")
    dotted = vtpc.apply_overrides(sc, {"robot.max_wheel_speed": "0.3", "max_time": 30})
    assert [r.max_wheel_speed for r in dotted.robots] == [0.3, 0.3]  # text, as from --set
    assert dotted.max_time == 30.0
    dotted_kw: dict[str, Any] = {"robot.max_wheel_speed": 0.3, "max_time": 30.0}
    a = vtpc.run(sc, **dotted_kw)
    b = vtpc.run(sc, robot__max_wheel_speed=0.3, max_time=30.0)
    assert a.robots == b.robots
    # 0.3 m/s cannot drive ~22 m in 30 s
    assert a.finish_reason == "max_time" and not any(r.reached for r in a.robots)


def test_overrides_fail_with_the_scenario_and_the_path() -> None:
    sc = load("fig13_crossing")
    with pytest.raises(ScenarioError, match=r"^fig13_crossing: override 'robot\.speed': no such"):
        vtpc.apply_overrides(sc, {"robot.speed": 0.3})
    with pytest.raises(ScenarioError, match=r"override robot\.max_wheel_speed: Expected `float`"):
        vtpc.apply_overrides(sc, {"robot.max_wheel_speed": "fast"})
    with pytest.raises(ScenarioError, match=r"\$\.robots\[0\]\.max_wheel_speed: must be positive"):
        vtpc.run(sc, robot__max_wheel_speed=-1.0)
    with pytest.raises(ScenarioError, match=r"override \$\.robots\[0\]\.goal: \(17\.5, 17\.5\) is"):
        vtpc.apply_overrides(sc, {"bounds": [0.0, 0.0, 10.0, 10.0]})


def test_an_unknown_planner_fails_before_any_process_starts(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"unknown planner 'nope'; known planners: .*vtpc-nav"):
        vtpc.run("fig13_crossing", planner="nope", distributed=True, out=tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_scenarios_change_in_code_and_write_back() -> None:
    sc = vtpc.scenario.load("fig13_crossing")
    box = vtpc.scenario.Rect(center=(10.0, 10.0), size=(1.0, 1.0))
    boxed = vtpc.scenario.replace(sc, rects=[*sc.rects, box])
    assert boxed.rects[-1] == box and len(boxed.rects) == len(sc.rects) + 1
    again = vtpc.scenario.loads(vtpc.scenario.dumps(boxed))
    assert vtpc.scenario.replace(again) == boxed  # source emptied: the rest is equal
    with pytest.raises(ScenarioError, match=r"replace: \$\.robots\[0\]\.start: the robot starts"):
        vtpc.scenario.replace(sc, circles=[vtpc.scenario.Circle(center=(2.5, 2.5), radius=1.0)])
    assert "fig13_crossing" in vtpc.scenario.names()


def test_rows_and_table_and_pandas() -> None:
    res = vtpc.run("fig13_crossing")
    assert [r["id"] for r in res.rows()] == [0, 1]
    assert res.table()["time_to_goal_s"] == [50.75, 48.7]
    pd = pytest.importorskip("pandas")
    df = res.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df["path_length_m"]) == [r.path_length_m for r in res.robots]


def test_the_fleet_fixture_runs_a_scenario(fleet: Fleet) -> None:
    res = fleet("fig13_crossing", planner="vtpc")
    assert_all_reached(res)
    assert_no_collision_at_fault(res)
    assert fleet.results == [res]


_IMPORTS = "import sys, vtpc, vtpc.world.sim; print(vtpc.__file__, vtpc.world.sim.__file__)"


@pytest.mark.parametrize("cwd", [ROOT, Path("/")], ids=["repo root on sys.path", "elsewhere"])
def test_the_package_and_the_mapped_folders_resolve(cwd: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-c", _IMPORTS], cwd=cwd, capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == [str(ROOT / "vtpc" / "__init__.py"), str(ROOT / "world" / "sim.py")]


def test_importing_vtpc_imports_nothing_else() -> None:
    # every world and agent process imports vtpc/__init__.py first
    code = "import sys, vtpc; print(sorted(m for m in sys.modules if m.startswith('vtpc')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "['vtpc']"
