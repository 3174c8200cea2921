"""Faults with the real processes: an agent killed mid-run, restarted, duplicated, unknown."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import Launcher, wait_for


def _wait_lines(path: Path, n: int, timeout: float = 30.0) -> None:
    wait_for(
        lambda: path.exists() and path.read_text().count("\n") >= n,
        timeout,
        f"{path} holding {n} lines",
    )


def _wait_log(la: Launcher, name: str, needle: str, timeout: float = 15.0) -> None:
    wait_for(
        lambda: needle in la.log(name),
        timeout,
        lambda: f"{needle!r} in {name}.log:\n{la.log(name)}",
        poll=0.02,
    )


def test_killed_agent_stops_its_robot_and_a_restart_rejoins(
    launcher: Launcher, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    world = launcher.world("fig13_crossing", record=out)
    a0 = launcher.agent("0")
    launcher.agent("1")
    _wait_lines(out / "trajectory.jsonl", 100)
    a0.signal(signal.SIGKILL)
    a0.wait(5)
    _wait_log(launcher, "world", "agent 0 lost")
    # robot 0 holds still while its agent is away; robot 1 keeps driving
    n0 = (out / "trajectory.jsonl").read_text().count("\n")
    _wait_lines(out / "trajectory.jsonl", n0 + 60)
    # the world is still writing: only the lines it has finished (up to the last newline)
    done = (out / "trajectory.jsonl").read_text().split("\n")[:-1]
    recs = [json.loads(x) for x in done[n0:]]
    poses0 = {tuple(r["robots"][0]["pose"]) for r in recs}
    assert len(poses0) == 1, "robot 0 moved without its agent"
    assert len({tuple(r["robots"][1]["pose"]) for r in recs}) > 1
    assert {r["robots"][0]["status"] for r in recs} == {"lost"}
    launcher.start("agent-0b", "vtpc-agent", "--id", "0", "--connect", launcher.endpoint)
    assert world.wait(60) == 0, launcher.log("world")
    m = json.loads((out / "metrics.json").read_text())
    assert m["all_reached"] and m["collisions"] == 0
    assert "agent 0 is up" in launcher.log("world").split("agent 0 lost")[1]


def test_duplicate_agent_is_refused_and_the_first_is_untouched(
    launcher: Launcher, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    world = launcher.world("fig13_crossing", record=out)
    launcher.agent("0")
    _wait_log(launcher, "agent-0", "up in world")
    dup = launcher.start("dup", "vtpc-agent", "--id", "0", "--connect", launcher.endpoint)
    assert dup.wait(15) == 3
    assert "already running" in launcher.log("dup")
    launcher.agent("1")
    assert world.wait(60) == 0
    assert json.loads((out / "metrics.json").read_text())["all_reached"]


def test_unknown_id_lists_the_ids_the_scenario_has(launcher: Launcher, tmp_path: Path) -> None:
    launcher.world("fig13_crossing", record=tmp_path / "run")
    bad = launcher.start("bad", "vtpc-agent", "--id", "7", "--connect", launcher.endpoint)
    assert bad.wait(15) == 2
    log = launcher.log("bad")
    assert "no robot 7" in log and "ids 0,1" in log and "Traceback" not in log


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["vtpc-world", "--scenario", "nope"], "no such scenario"),
        (["vtpc-world", "--scenario", "fig13_crossing", "--world", "**"], "invalid world name"),
        (["vtpc-world", "--scenario", "fig13_crossing", "--step-timeout", "0"], "positive"),
        (["vtpc-agent", "--id", "x"], "--id"),
        (["vtpc-agent", "--id", "0", "--world", "a/b"], "invalid world name"),
        (["vtpc-run", "nope"], "no such scenario"),
        # a world named like a key segment would read as another key (robot_of broke on it)
        (["vtpc-world", "--scenario", "fig13_crossing", "--world", "robot"], "is a segment"),
        (["vtpc-agent", "--id", "0", "--world", "task"], "is a segment"),
        (["vtpc-run", "fig13_crossing", "--world", "agent"], "is a segment"),
    ],
)
def test_bad_flags_give_one_clear_line(launcher: Launcher, argv: list[str], needle: str) -> None:
    pr = launcher.start("cli", *argv)
    assert pr.wait(20) == 2
    log = launcher.log("cli")
    assert needle in log and "Traceback" not in log


def _ticks(path: Path) -> list[dict[str, Any]]:
    return [json.loads(x) for x in path.read_text().splitlines()]


def test_killed_world_resumes_from_its_checkpoint_without_gap(
    fig13_run: Path, tmp_path: Path
) -> None:
    # reference: an uninterrupted run (conftest's, its robots in two agent processes: the
    # trajectory is the same as with both in one)
    la = Launcher(tmp_path / "crash")
    (tmp_path / "crash").mkdir()
    out = tmp_path / "run"
    try:
        world = la.world("fig13_crossing", record=out)
        agents = la.agent("0,1", "--world-timeout", "20")
        _wait_lines(out / "trajectory.jsonl", 330)
        world.signal(signal.SIGKILL)
        world.wait(5)
        # nothing recorded is lost: every line is whole, and a checkpoint is at most 1 s old
        lines_at_crash = _ticks(out / "trajectory.jsonl")
        ck = json.loads((out / "checkpoint.json").read_text())
        assert lines_at_crash[-1]["tick"] - ck["tick"] <= 20  # 1 s of sim at dt = 0.05
        resumed = la.start("world2", "vtpc-world", "--resume", str(out), "--listen", la.endpoint)
        assert resumed.wait(60) == 0, la.log("world2")
        assert agents.wait(10) == 0  # the same agent process, never restarted
    finally:
        la.stop_all()
    got, want = _ticks(out / "trajectory.jsonl"), _ticks(fig13_run / "trajectory.jsonl")
    assert [r["tick"] for r in got] == list(range(len(got)))  # no gap, no duplicate tick
    assert got == want  # lockstep: the resumed run is the uninterrupted one, tick by tick
    m = json.loads((out / "metrics.json").read_text())
    assert m["all_reached"] and m["ticks"] == len(got) - 1
    assert "resumed at tick" in la.log("world2")


def test_interrupted_vtpc_run_stops_everything_it_started(
    launcher: Launcher, tmp_path: Path
) -> None:
    import psutil  # type: ignore[import-untyped]  # psutil ships no type stubs

    out = tmp_path / "run"
    run = launcher.start("run", "vtpc-run", "fig13_crossing", "--out", str(out))
    _wait_lines(out / "trajectory.jsonl", 20)
    children = psutil.Process(run.pid).children(recursive=True)
    assert len(children) >= 3  # a world and two agents
    t0 = time.monotonic()
    run.signal(signal.SIGINT)
    assert run.wait(5) == 130
    took = time.monotonic() - t0
    # vtpc-run stops its world and agents together (Fleet.stop: 0.2-0.3 s), then draws
    # paths.png (0.5-1.2 s on a loaded machine): 0.9-1.8 s measured, so 3 s, as README's
    # promise table says
    assert took < 3.0, took
    _gone, alive = psutil.wait_procs(children, timeout=1.0)
    assert not alive, f"left behind: {alive}"
    m = json.loads((out / "metrics.json").read_text())
    assert m["finish_reason"] == "interrupted"  # the world wrote its metrics on the way out


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        ("name = [", "not valid TOML"),
        ('name = "x"\nbounds = [0.0, 0.0, 1.0, 1.0]\nrobots = []\n', "at least one robot"),
        (b"\xff\xfe\x00", "cannot read"),
    ],
)
def test_malformed_or_unreadable_scenarios_are_one_line(
    launcher: Launcher, tmp_path: Path, content: str | bytes, needle: str
) -> None:
    f = tmp_path / "bad.toml"
    f.write_bytes(content if isinstance(content, bytes) else content.encode())
    for cmd in ("vtpc-world", "vtpc-run"):
        args = ["--scenario", str(f)] if cmd == "vtpc-world" else [str(f)]
        pr = launcher.start(cmd, cmd, *args)
        assert pr.wait(20) == 2
        log = launcher.log(cmd)
        assert needle in log and str(f) in log and "Traceback" not in log


def test_a_fleet_key_file_readable_by_others_is_one_line(
    launcher: Launcher, tmp_path: Path
) -> None:
    key = tmp_path / "fleet.key"
    key.write_text("ab" * 32 + "\n")
    key.chmod(0o644)
    for cmd, args in (
        ("vtpc-world", ["--scenario", "fig13_crossing"]),
        ("vtpc-agent", ["--id", "0"]),
        ("vtpc-run", ["fig13_crossing"]),
    ):
        pr = launcher.start(cmd, cmd, *args, "--fleet-key-file", str(key))
        assert pr.wait(20) == 2
        log = launcher.log(cmd)
        assert "readable by others" in log and f"chmod 600 {key}" in log, log
        assert "Traceback" not in log
