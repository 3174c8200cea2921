"""The distributed system itself: real vtpc-world and vtpc-agent processes over Zenoh on a
loopback port (no mocks). Fig. 13, the paper's two-robot crossing."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest

from tests.conftest import Launcher, run_fig13, wait_for


def _trajectory(out: Path) -> list[str]:
    return (out / "trajectory.jsonl").read_text().splitlines()


def test_fig13_two_agent_processes_reach_without_collision(fig13_run: Path) -> None:
    m = json.loads((fig13_run / "metrics.json").read_text())
    assert m["all_reached"] and m["collisions"] == 0
    assert m["finish_reason"] == "all_done"
    for r in m["robots"]:
        assert r["reached"] and r["collisions"] == 0
        assert r["min_clearance_m"] > 0
        assert r["missed_ticks"] == 0
        # path no shorter than the straight line, and not absurdly longer
        assert r["straight_line_m"] <= r["path_length_m"] < 1.5 * r["straight_line_m"]
        assert r["planner_calls"] > 0 and r["computational_time_s"] > 0
    # the final pose is within the paper's 0.01 m of each goal
    last = json.loads(_trajectory(fig13_run)[-1])
    goals = {0: (17.5, 17.5), 1: (17.0, 3.0)}
    for rob in last["robots"]:
        gx, gy = goals[rob["id"]]
        x, y, _ = rob["pose"]
        assert ((x - gx) ** 2 + (y - gy) ** 2) ** 0.5 <= 0.01
        assert rob["status"] == "reached"
    lines = _trajectory(fig13_run)
    assert len(lines) == m["ticks"] + 1  # tick 0 (the start) .. the last tick
    assert (fig13_run / "scenario.toml").read_text().startswith('name = "fig13_crossing"')


def test_lockstep_is_deterministic(fig13_run: Path, tmp_path: Path) -> None:
    la = Launcher(tmp_path)  # a second run of the same processes, compared with the first
    try:
        run_fig13(la, tmp_path / "run")
    finally:
        la.stop_all()
    runs = [
        [
            {key: v for key, v in json.loads(line).items() if key != "wall"}
            for line in _trajectory(out)
        ]
        for out in (fig13_run, tmp_path / "run")
    ]
    assert len(runs[0]) == len(runs[1])
    assert runs[0] == runs[1]  # bit-identical poses, commands and way-points, tick by tick


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signals_end_every_process_within_2s(launcher: Launcher, tmp_path: Path, sig: int) -> None:
    out = tmp_path / "run"
    world = launcher.world("fig13_crossing", record=out)
    a0 = launcher.agent("0")
    a1 = launcher.agent("1")
    # wait until the run is under way (a tick recorded), not for a fixed time
    traj = out / "trajectory.jsonl"
    wait_for(
        lambda: traj.exists() and traj.read_text().count("\n") >= 5,
        30,
        lambda: "the run under way:\n" + launcher.log("world"),
        poll=0.02,
    )
    for pr in (a1, world, a0):
        t0 = time.monotonic()
        pr.signal(sig)
        pr.wait(2.0)
        assert time.monotonic() - t0 < 2.0
    # the world wrote its metrics on the way out
    m = json.loads((out / "metrics.json").read_text())
    assert m["finish_reason"] == "interrupted"


def test_agents_wait_for_a_late_world_and_a_missing_agent_is_named(
    launcher: Launcher, tmp_path: Path
) -> None:
    # the agent starts first and waits for the world's token
    a1 = launcher.agent("1")
    world = launcher.world("fig13_crossing", "--agent-timeout", "1.5", record=tmp_path / "r")
    assert world.wait(15) == 1
    log = launcher.log("world")
    # agent 1, started first, waited for the world and joined; only agent 0 is named missing
    assert "agent 1 is up" in log
    assert "agents missing" in log and "ids 0\n" in log
    assert a1.wait(15) == 0  # the world's Finished (agents_missing) ends it cleanly
