"""The Rerun bridge (tools/viz/bridge.py, loop.py): exact numbers for its pure helpers, then
real processes — a Fig. 13 recording read back with Rerun's own API, 64 hosted robots with no
tick lost, and a bridge killed mid-run that changes nothing in the run."""

from __future__ import annotations

import json
import math
import re
import signal
import subprocess
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from tests.conftest import Launcher, wait_for
from vtpc.protocol import keys
from vtpc.protocol import messages as msg
from vtpc.protocol.types import RobotStatus
from vtpc.tools.launch.procs import Proc, script, wait_all
from vtpc.tools.viz import bridge as viz
from vtpc.tools.viz import loop as viz_loop
from vtpc.tools.viz import paint as viz_paint
from vtpc.world.scenario import load
from vtpc.world.sonar import P3DX_SONAR

LOGGED = re.compile(r"vtpc-viz: logged (\d+) ticks \(last tick (\w+)\)")


# --- pure helpers ------------------------------------------------------------------------


def test_force_arrows_keep_direction_and_saturate() -> None:
    out = viz_paint.arrow_vectors(np.array([[3.0, 4.0], [0.0, 0.0], [0.0, -1e9]]))
    # |F| = 5 -> 1.5 * 5 / 6 = 1.25 m along (0.6, 0.8)
    np.testing.assert_allclose(out[0], [0.75, 1.0], atol=1e-12)
    np.testing.assert_array_equal(out[1], [0.0, 0.0])
    np.testing.assert_allclose(out[2], [0.0, -1.5], atol=1e-8)  # never longer than 1.5 m


def test_each_echo_shortens_its_own_beam() -> None:
    # robot at the origin facing +x; sonar 3 sits at (0.166, 0.027) heading 10 deg
    s = P3DX_SONAR[3]
    ox, oy = s[0], s[1]
    echo = np.array([[ox + 1.5 * math.cos(s[2]), oy + 1.5 * math.sin(s[2])]])
    segs, hit = viz_paint.beam_segments(np.zeros((1, 3)), [echo], P3DX_SONAR, np.array([4.0]))
    assert segs.shape == (1, 16, 2, 2) and hit.tolist() == [[k == 3 for k in range(16)]]
    np.testing.assert_allclose(segs[0, 3], [[ox, oy], echo[0]], atol=1e-12)
    lengths = np.hypot(*(segs[0, :, 1] - segs[0, :, 0]).T)
    np.testing.assert_allclose(np.delete(lengths, 3), 4.0)  # no echo: the full 4 m


def _ws(tick: int, status: dict[int, RobotStatus]) -> msg.WorldState:
    return msg.WorldState(
        tick,
        0.05 * tick,
        [msg.RobotState(i, (float(i), 0.0, 0.0), 0.0, 0.0, s) for i, s in status.items()],
    )


def _tr(tick: int) -> msg.PlanTrace:
    return msg.PlanTrace(
        tick,
        0.05 * tick,
        (0.0, 0.0, 0.0),
        (1.0, 1.0),
        (0.1, 0.1),
        [],
        [],
        (1.0, 1.0),
        (0.0, 0.0),
        (1.0, 1.0),
        4.0,
    )


def test_grouper_pairs_a_state_with_its_own_tick_traces() -> None:
    g = viz_loop.TickGrouper()
    assert g.add_state(_ws(5, {0: "driving", 1: "driving", 2: "reached"})) == []
    assert g.add_trace(0, _tr(5)) == []  # robot 1 still missing; robot 2 is not driving
    [(ws, traces)] = g.add_trace(1, _tr(5))
    assert ws.tick == 5 and sorted(traces) == [0, 1]
    assert all(t.tick == 5 for t in traces.values())
    # robot 1's trace for 6 never comes: the next state releases 6 with its latest (5)
    assert g.add_state(_ws(6, {0: "driving", 1: "driving", 2: "reached"})) == []
    g.add_trace(0, _tr(6))
    [(ws, traces)] = g.add_state(_ws(7, {0: "driving", 1: "driving", 2: "reached"}))
    assert ws.tick == 6 and traces[0].tick == 6 and traces[1].tick == 5
    assert g.add_state(_ws(7, {0: "driving"})) == []  # a duplicate is dropped
    [(ws, _)] = g.flush()
    assert ws.tick == 7 and g.flush() == []


class _Painter:
    """Records what the bridge would draw: (tick, {robot: trace tick})."""

    def __init__(self) -> None:
        self.ticks: list[tuple[int, dict[int, int]]] = []
        self.last_tick: int | None = None

    def tick(self, ws: msg.WorldState, traces: dict[int, msg.PlanTrace]) -> None:
        self.ticks.append((ws.tick, {r: t.tick for r, t in traces.items()}))
        self.last_tick = ws.tick

    def event(self, ev: msg.Event) -> None:
        pass


def test_bridge_drains_its_backlog_after_an_early_finished() -> None:
    # Finished travels at a higher priority and may overtake the last states; the bridge
    # still logs every tick with its own traces, then state 3 (max_time: no scan 3, no trace)
    painter = _Painter()
    args = SimpleNamespace(serve=None, world="default", world_timeout=10.0)
    scene = SimpleNamespace(index={0: 0})  # the bridge only maps ids to indices here
    bridge = viz_loop.Bridge(painter, scene, args)  # type: ignore[arg-type]  # stand-ins
    finished = msg.Finished(3, 0.15, False, "max_time")
    items: list[viz_loop.VizInbox] = [viz_loop.EventIn(msg.encode(finished))]
    for k in (1, 2, 3):
        items.append(viz_loop.StateIn(msg.encode(_ws(k, {0: "driving"}))))
        if k < 3:
            items.append(viz_loop.TraceIn(keys.trace("default", 0), msg.encode(_tr(k))))
    codes = []
    for item in items:
        bridge.handle(item, now=100.0)  # long after Finished came: a backlog being drained
        codes.append(bridge.check(now=100.0))
    assert painter.ticks == [(1, {0: 1}), (2, {0: 2}), (3, {0: 2})]
    assert codes[-1] == 0 and set(codes[:-1]) == {None}


def test_viz_token_and_flags() -> None:
    assert keys.viz_token("w-1", "4242") == "@vtpc/w-1/viz/4242"
    with pytest.raises(keys.InvalidName, match=r"invalid viz name '\*\*'"):
        keys.viz_token("w", "**")
    assert viz.parse_args([]).spawn  # no sink: a local viewer
    a = viz.parse_args(["--save", "x.rrd", "--serve", "--connect", "tcp/127.0.0.1:1"])
    assert not a.spawn and a.serve == 9876 and a.connect == ["tcp/127.0.0.1:1"]
    with pytest.raises(SystemExit, match=r"^2$"):  # the Zenoh flag is not the viewer URL
        viz.parse_args(["--connect", "rerun+http://127.0.0.1:9876/proxy"])


# --- real processes ----------------------------------------------------------------------


def _logged(text: str) -> tuple[int, int]:
    found = LOGGED.search(text)
    assert found, text
    return int(found[1]), int(found[2])


def _rows(path: Path, entity: str, column: str) -> dict[int, list[Any]]:
    """tick -> the value of ``column`` on ``entity``, read back with Rerun's own API."""
    from rerun.chunk import RrdReader

    out: dict[int, list[Any]] = {}
    for chunk in RrdReader(path).stream():
        if chunk.entity_path != entity:
            continue
        rb = chunk.to_record_batch()
        if column not in rb.schema.names:
            continue
        for tick, value in zip(
            rb.column("tick").to_pylist(), rb.column(column).to_pylist(), strict=True
        ):
            if value is not None:
                out[tick] = value
    return out


def test_fig13_recording_holds_the_run(tmp_path: Path) -> None:
    from rerun.chunk import RrdReader

    from vtpc.tools.launch.run import run_scenario

    out, rrd = tmp_path / "run", tmp_path / "run" / "fig13.rrd"
    metrics = run_scenario("fig13_crossing", out, rrd=rrd)
    assert metrics["_world_exit"] == 0 and metrics["_viz_exit"] == 0
    # the bridge sends the world nothing it refuses (it never asks srv/task: that binds a
    # robot); a loaded machine may still make the world re-send a scan and get a command twice
    assert set(metrics["rejected"]) <= {"duplicate", "stale_tick"}, metrics["rejected"]
    ticks = metrics["ticks"]
    assert _logged((out / "logs" / "viz.log").read_text()) == (ticks, ticks)
    subprocess.run(
        [script("rerun"), "rrd", "verify", str(rrd)], check=True, timeout=60, capture_output=True
    )
    reader = RrdReader(rrd)
    assert reader.blueprints(), "the default blueprint is in the file"
    paths = set(reader.store().schema().entity_paths())
    expected = {
        "/world",
        "/world/map/bounds",
        "/world/map/obstacles",
        "/world/map/circles",
        "/world/robots/body",
        "/world/robots/heading",
        "/world/robots/trail",
        "/world/robots/beams",
        "/world/robots/echoes",
        "/world/robots/relevant",
        "/world/robots/perception_circle",
        "/world/robots/target_circle",
        "/world/robots/forces/attractive",
        "/world/robots/forces/repulsive",
        "/world/robots/forces/total",
        "/world/robots/waypoint",
        "/world/robots/goal",
        "/events",
        "/plots/wheel_speed",
        "/plots/dist_to_goal",
        "/plots/clearance",
        "/plots/pulse_ms",
    }
    assert expected <= paths, expected - paths
    # every tick 1..N logged once; the last one holds the final poses (world frame: the y
    # flip is a static transform on /world, the data keep the world's coordinates)
    body = _rows(rrd, "/world/robots/body", "Points2D:positions")
    assert sorted(body) == list(range(1, ticks + 1))
    last = json.loads((out / "trajectory.jsonl").read_text().splitlines()[-1])
    assert last["tick"] == ticks
    final = np.array([r["pose"][:2] for r in last["robots"]])
    logged = np.array(body[ticks])
    np.testing.assert_allclose(logged, final, atol=1e-6)  # stored as float32
    np.testing.assert_array_equal(logged, final.astype(np.float32))
    # the clearance series is the world's own: its minimum is metrics.json's, robot by robot
    gaps = np.array(list(_rows(rrd, "/plots/clearance", "Scalars:scalars").values()))
    assert gaps.shape == (ticks, 2)
    np.testing.assert_allclose(
        gaps.min(axis=0), [r["min_clearance_m"] for r in metrics["robots"]], atol=1e-6
    )


def _ring(tmp: Path, n: int, max_time: float) -> Path:
    """n robots on a circle of radius 12 m in a 30 x 30 m room, each bound for the antipode."""
    lines = [
        f'name = "ring{n}"',
        "dt = 0.05",
        f"max_time = {max_time}",
        "seed = 1",
        "bounds = [0.0, 0.0, 30.0, 30.0]",
        "[robot]",
        "max_wheel_speed = 0.5",
    ]
    for i in range(n):
        a = 2 * math.pi * i / n
        c, s = math.cos(a), math.sin(a)
        lines += [
            "[[robots]]",
            f"id = {i}",
            f"start = [{15 + 12 * c:.6f}, {15 + 12 * s:.6f}, {a + math.pi:.6f}]",
            f"goal = [{15 - 12 * c:.6f}, {15 - 12 * s:.6f}]",
        ]
    path = tmp / f"ring{n}.toml"
    path.write_text("\n".join(lines) + "\n")
    load(str(path))  # valid, or fail here with the reason
    return path


def _start_viz(la: Launcher, rrd: Path) -> Proc:
    pr = la.start("viz", "vtpc-viz", "--connect", la.endpoint, "--save", str(rrd))

    def ready() -> bool:
        assert pr.poll() is None, la.log("viz")
        return viz.READY in la.log("viz")

    wait_for(ready, 30, lambda: "the bridge's ready line:\n" + la.log("viz"), poll=0.05)
    return pr


def test_64_hosted_robots_every_tick_logged(launcher: Launcher, tmp_path: Path) -> None:
    # 30 ticks: the load on the bridge is each tick's 64 states, traces and beam sets; the
    # run's length adds none (and one tick of 64 planners takes ~0.3 s on 2 loaded cores)
    scen = _ring(tmp_path, 64, max_time=1.5)
    world = launcher.world(str(scen), record=tmp_path / "run")
    bridge = _start_viz(launcher, tmp_path / "ring.rrd")
    agents = launcher.agent("0-63")
    assert world.wait(120) == 0, launcher.log("world")
    assert wait_all([agents, bridge], 30), launcher.log("viz")
    ticks = json.loads((tmp_path / "run" / "metrics.json").read_text())["ticks"]
    assert ticks == 30  # 1.5 s at 0.05 s
    assert _logged(launcher.log("viz")) == (ticks, ticks)  # ticks logged == ticks simulated
    body = _rows(tmp_path / "ring.rrd", "/world/robots/body", "Points2D:positions")
    assert sorted(body) == list(range(1, ticks + 1)) and len(body[ticks]) == 64
    beams = _rows(tmp_path / "ring.rrd", "/world/robots/beams", "LineStrips2D:strips")
    assert len(beams[1]) == 64 * 16  # one batch for every robot's 16 beams


def _short_fig13(tmp: Path) -> Path:
    path = tmp / "fig13_short.toml"
    path.write_text(load("fig13_crossing").source.replace("max_time = 120.0", "max_time = 20.0"))
    return path


def _steps(run: Path) -> list[dict[str, Any]]:
    return [
        {k: v for k, v in json.loads(line).items() if k != "wall"}
        for line in (run / "trajectory.jsonl").read_text().splitlines()
    ]


def _wait_ticks(la: Launcher, world: Proc, traj: Path, n: int) -> None:
    """Wait until ``traj`` holds ``n`` ticks, the world running all along."""

    def recorded() -> bool:
        assert world.poll() is None, la.log("world")
        return traj.exists() and traj.read_text().count("\n") >= n

    wait_for(recorded, 60, f"{n} ticks recorded")


def test_killing_the_bridge_changes_nothing(tmp_path: Path) -> None:
    scen = _short_fig13(tmp_path)
    (tmp_path / "l0").mkdir()
    la = Launcher(tmp_path / "l0")
    (tmp_path / "l1").mkdir()
    plain = Launcher(tmp_path / "l1")  # the run without a bridge, at the same time
    try:
        # each world listens on the port its launcher found free, at once
        worlds = [la.world(str(scen), record=tmp_path / "run0")]
        worlds.append(plain.world(str(scen), record=tmp_path / "run1"))
        bridge = _start_viz(la, tmp_path / "r0.rrd")
        for launcher in (la, plain):
            launcher.agent("0")
            launcher.agent("1")
        _wait_ticks(la, worlds[0], tmp_path / "run0" / "trajectory.jsonl", 40)
        assert worlds[0].poll() is None and bridge.poll() is None  # mid-run, both up
        bridge.signal(signal.SIGKILL)  # no goodbye
        assert bridge.wait(5) == -signal.SIGKILL
        for world, launcher in zip(worlds, (la, plain), strict=True):
            assert world.wait(120) == 0, launcher.log("world")
    finally:
        la.stop_all()
        plain.stop_all()
    runs = []
    for k in range(2):
        metrics = json.loads((tmp_path / f"run{k}" / "metrics.json").read_text())
        assert metrics["ticks"] == 400 and metrics["finish_reason"] == "max_time"
        runs.append(_steps(tmp_path / f"run{k}"))
    assert runs[0] == runs[1]  # tick by tick: poses, commands, way-points
