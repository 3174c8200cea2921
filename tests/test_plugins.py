"""Plug-in planners: ``package.module:Class`` and the entry-point group ``vtpc.planners``,
through the registry, the API, and the real ``vtpc-run`` / ``vtpc-world`` + ``vtpc-agent``
processes, with the example package of docs/examples/ pip-installed for the test."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vtpc
from tests.conftest import Launcher
from vtpc.agents import planners
from vtpc.agents.nav.governor import Governed
from vtpc.agents.planners.dwa import DwaPlanner
from vtpc.protocol.messages import Task
from vtpc.tools.launch.procs import script
from vtpc.world.scenario import load, task_for

EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "vtpc-example-planner"
LANES = EXAMPLE / "lanes.toml"  # two robots in open lanes, planner = "beeline"


@pytest.fixture(scope="module")
def plugin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example package installed (with its entry point) into a folder of its own, the
    way ``pip install`` puts it in site-packages: put the folder on PYTHONPATH to use it."""
    tmp = tmp_path_factory.mktemp("plugin")
    src = shutil.copytree(EXAMPLE, tmp / "src")  # pip builds in the tree: not in the repo's
    target = tmp / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target", target, src],
        check=True,
        capture_output=True,
    )
    return target


def _task() -> Task:
    return task_for(load("fig13_crossing"), 0)


class NoStep:
    """A factory whose planner cannot plan."""

    name = "no-step"

    def __init__(self, task: Task) -> None:
        self.task = task


def test_a_registered_name_and_an_import_path_resolve_to_the_class() -> None:
    assert planners.resolve("dwa") is DwaPlanner
    assert planners.resolve("vtpc.agents.planners.dwa:DwaPlanner") is DwaPlanner
    assert planners.known("vtpc.agents.planners.dwa:DwaPlanner") and not planners.known("nope")
    assert {"vtpc", "vtpc-nav", "apf", "dwa", "dstar", "pso"} <= set(planners.names())


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("nope", r"^unknown planner 'nope'; known planners: apf, .*vtpc-nav.* \(or package"),
        (":Cls", r"^unknown planner ':Cls'; known planners"),
        ("no_such_pkg.mod:Cls", r"cannot import no_such_pkg\.mod:Cls: ModuleNotFoundError: No"),
        ("vtpc.agents.planners:Nope", r"AttributeError: module 'vtpc\.agents\.planners' has no"),
        ("vtpc.agents.planners:GROUP", r"vtpc\.agents\.planners:GROUP is not a class or a fac"),
    ],
)
def test_a_planner_that_cannot_be_found_is_one_line(name: str, message: str) -> None:
    with pytest.raises(ValueError, match=message) as err:
        planners.make(name, _task())
    assert "\n" not in str(err.value)


def test_make_refuses_a_planner_without_step() -> None:
    with pytest.raises(ValueError, match=r"planner '.*:NoStep' has no step: see docs/planners"):
        planners.make(f"{__name__}:NoStep", _task())


def test_an_installed_plugin_is_found_by_its_entry_point(
    plugin: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert not planners.known("beeline")
    monkeypatch.syspath_prepend(str(plugin))
    assert planners.known("beeline") and "beeline" in planners.names()
    governed = planners.make("beeline", task_for(load(str(LANES)), 0))
    assert isinstance(governed, Governed) and governed.name == "beeline"  # as a built-in is
    beeline = planners.resolve("beeline")(_task())  # fig13's robot 0: no governor
    # the goal dead ahead of robot 0 (start heading 0.785398 rad, the diagonal), no echo:
    # full speed, 0.5 m/s on both wheels (the heading error is below 1e-6 rad)
    vr, vl, trace = beeline.step(np.array([2.5, 2.5, 0.785398]), np.full(16, 4.0))
    assert vr == pytest.approx(0.5, abs=1e-6) and vl == pytest.approx(0.5, abs=1e-6)
    assert tuple(trace.waypoint) == (17.5, 17.5)  # its way-point is the goal
    ranges = np.full(16, 4.0)
    ranges[3] = 0.3  # the sonar at +10 deg: an echo 0.3 m ahead, inside STOP_M = 0.4 m
    vr, vl, _ = beeline.step(np.array([2.5, 2.5, 0.785398]), ranges)
    assert vr + vl == 0.0  # no forward speed (what is left turns it on the spot)
    res = vtpc.run(str(LANES))  # the scenario names it
    assert res.all_reached and {r.planner for r in res.robots} == {"beeline"}


def test_vtpc_run_drives_a_plugin_to_its_goal_across_processes(
    plugin: Path, tmp_path: Path
) -> None:
    env = {**os.environ, "PYTHONPATH": str(plugin)}
    out = tmp_path / "run"
    done = subprocess.run(
        [script("vtpc-run"), str(LANES), "--planner", "beeline", "--out", str(out)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["all_reached"] and m["collisions"] == 0
    assert [r["planner"] for r in m["robots"]] == ["beeline", "beeline"]
    assert all(r["planner_calls"] > 0 for r in m["robots"])  # the agents ran it
    assert "beeline" in (out / "logs" / "agent-0.log").read_text()


def test_an_agent_runs_a_planner_named_by_import_path(
    plugin: Path, launcher: Launcher, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PYTHONPATH", str(plugin))  # the processes inherit it
    scen = tmp_path / "lanes_nav.toml"
    scen.write_text(LANES.read_text().replace('planner = "beeline"', 'planner = "vtpc-nav"'))
    out = tmp_path / "run"
    world = launcher.world(str(scen), record=out)
    path = "vtpc_example_planner:Beeline"
    agents = [launcher.agent(i, "--planner", path) for i in ("0", "1")]
    assert world.wait(120) == 0, launcher.log("world")
    assert all(a.wait(10) == 0 for a in agents)
    m = json.loads((out / "metrics.json").read_text())
    assert m["all_reached"] and m["collisions"] == 0
    # the world's record names the scenario's planner; the agent says what it runs
    assert "(planner beeline)" in launcher.log("agent-0")
