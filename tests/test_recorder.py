"""The run record (world/recorder.py): trajectory lines, checkpoint, resume, metrics.json."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vtpc.protocol import auth
from vtpc.world.metrics import RunMetrics
from vtpc.world.recorder import Recorder
from vtpc.world.scenario import load
from vtpc.world.sim import World
from vtpc.world.views import WorldViews

SC = load("fig13_crossing")  # robots 0 and 1, dt 0.05 s
MAC = auth.BindingMac(bytes(32), "default", 0)


def _record(out: Path, ticks: int, checkpoint_at: int) -> tuple[World, RunMetrics]:
    """``ticks`` steps at 0.2 m/s on both wheels, recorded, with one checkpoint."""
    w, rec = World(SC), Recorder(out, SC)
    rm = RunMetrics.of(SC, "lockstep")
    views = WorldViews(w, {0, 1})
    rec.open()
    rec.tick(w, views.robot_states())
    for _ in range(ticks):
        before = w.poses[:, :2].copy()
        rm.account(w, before, w.step(np.full(2, 0.2), np.full(2, 0.2)))
        cmds = {0: MAC.sign_command(w.tick - 1, 0.2, 0.2, (1.0, 1.0), 0.001)}
        rec.tick(w, views.robot_states(), cmds)
        if w.tick == checkpoint_at:
            rec.checkpoint(w, rm)
    rec.close()
    return w, rm


def _lines(out: Path) -> list[dict[str, Any]]:
    return [json.loads(s) for s in (out / "trajectory.jsonl").read_text().splitlines()]


def test_a_record_holds_the_scenario_every_tick_and_a_checkpoint(tmp_path: Path) -> None:
    w, _ = _record(tmp_path, ticks=5, checkpoint_at=3)
    assert (tmp_path / "scenario.toml").read_text() == SC.source
    lines = _lines(tmp_path)
    assert [ln["tick"] for ln in lines] == [0, 1, 2, 3, 4, 5]
    assert lines[0]["t"] == 0.0 and lines[5]["t"] == 0.25  # 5 x 0.05 s
    first, last = lines[0]["robots"], lines[5]["robots"]
    assert first[0]["cmd"] is None and first[0]["status"] == "driving"
    assert last[0]["cmd"] == [0.2, 0.2] and last[0]["waypoint"] == [1.0, 1.0]
    assert last[1]["cmd"] is None  # robot 1 had no command: the world stepped it with 0 m/s
    assert last[0]["pose"] == w.poses[0].tolist()
    ck = json.loads((tmp_path / "checkpoint.json").read_text())
    assert (ck["version"], ck["scenario"], ck["tick"]) == (1, "fig13_crossing", 3)


def test_resume_restores_world_and_metrics_and_cuts_the_trajectory(tmp_path: Path) -> None:
    _record(tmp_path, ticks=5, checkpoint_at=3)
    with (tmp_path / "trajectory.jsonl").open("a") as f:
        f.write('{"tick": 6, "t"')  # the crash tore the last line
    _, at_3 = _record(tmp_path / "ref", ticks=3, checkpoint_at=3)
    w, rec = World(SC), Recorder(tmp_path, SC)
    rm = rec.resume(w)
    assert w.tick == 3 and rec.resumed
    assert rm.as_dict(0.0, "max_time") == at_3.as_dict(
        0.0, "max_time"
    )  # the metrics as they were at tick 3
    assert [ln["tick"] for ln in _lines(tmp_path)] == [0, 1, 2, 3]
    rec.open()  # resumed: appends, and keeps scenario.toml as it is
    rec.tick(w, WorldViews(w, {0, 1}).robot_states())
    rec.close()
    assert [ln["tick"] for ln in _lines(tmp_path)] == [0, 1, 2, 3, 3]


def test_resume_refuses_another_scenarios_checkpoint(tmp_path: Path) -> None:
    _record(tmp_path, ticks=2, checkpoint_at=1)
    other = load("fig09_narrow")
    with pytest.raises(ValueError, match="checkpoint is of 'fig13_crossing', not 'fig09_narrow'"):
        Recorder(tmp_path, other).resume(World(other))


def test_finish_writes_metrics_json(tmp_path: Path) -> None:
    _, rm = _record(tmp_path, ticks=2, checkpoint_at=1)
    Recorder(tmp_path, SC).finish(rm.as_dict(1.5, "max_time"))
    md = json.loads((tmp_path / "metrics.json").read_text())
    assert (md["ticks"], md["sim_time_s"], md["finish_reason"]) == (2, 0.1, "max_time")


def test_without_a_folder_nothing_is_written(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # a relative path written by mistake would land here
    w, rec = World(SC), Recorder(None, SC)
    rec.open()
    rec.tick(w, WorldViews(w, set()).robot_states())
    rec.checkpoint(w, RunMetrics.of(SC, "lockstep"))
    rec.finish({})
    rec.close()
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="nothing to resume: no record folder"):
        rec.resume(w)
