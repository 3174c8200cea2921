"""World step at scale (issue 8): the culled sonar cast and clearance check equal the
brute-force ones bit for bit, and ``vtpc-bench scale`` produces every figure."""

from __future__ import annotations

import csv
import math
import subprocess
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vtpc.tools.bench.scale_tables import DIST_COLUMNS
from vtpc.tools.bench.standin import standin_commands
from vtpc.tools.launch.procs import script
from vtpc.world import shapes, sonar, swaps
from vtpc.world.broadphase import BoxGrid
from vtpc.world.scenario import loads
from vtpc.world.shapes import StaticMap, build_static_map, clearance, point_in_polygons
from vtpc.world.sim import World
from vtpc.world.sonar import P3DX_SONAR, cast, scan

# --- the broad phase ------------------------------------------------------------------------


def test_box_grid_pairs_each_overlap_once() -> None:
    # boxes on a 1 m grid: the wall spans three cells, so a naive grid would report it thrice
    lo = np.array([[0.0, 0.0], [5.0, 5.0], [0.5, 2.1]])
    hi = np.array([[2.5, 0.2], [5.5, 5.5], [0.6, 2.2]])
    grid = BoxGrid(lo, hi, 1.0)
    layer = grid.layer(lo, hi)
    q_lo = np.array([[1.0, -1.0], [4.0, 4.0], [9.0, 9.0]])
    q_hi = np.array([[3.0, 3.0], [6.0, 6.0], [10.0, 10.0]])
    got = sorted(
        (int(q), int(s))
        for qi, si in layer.pairs(grid.query(q_lo, q_hi))
        for q, s in zip(qi, si, strict=True)
    )
    # query 0 overlaps the wall (box 0) but not the small box at x 0.5..0.6 (box 2);
    # query 1 holds box 1; query 2 lies outside the grid (clamped) and overlaps nothing
    assert got == [(0, 0), (1, 1)]


# --- culled == brute force, on random maps and poses ----------------------------------------

coord = st.floats(-20.0, 20.0, allow_nan=False)
xy = st.tuples(coord, coord)


@st.composite
def maps(draw: st.DrawFn) -> StaticMap:
    rects = draw(
        st.lists(
            st.tuples(xy, st.tuples(st.floats(0, 4), st.floats(0, 4)), st.floats(-4, 4)),
            max_size=30,
        )
    )
    walls = draw(
        st.lists(st.tuples(st.lists(xy, min_size=2, max_size=5), st.floats(0, 0.4)), max_size=6)
    )
    circles = draw(st.lists(st.tuples(xy, st.floats(0, 2)), max_size=10))
    return build_static_map((-22, -22, 22, 22), rects, walls, circles)


def robots(data: st.DataObject, n_max: int) -> np.ndarray:
    n = data.draw(st.integers(1, n_max))
    seed = data.draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    poses = np.column_stack([rng.uniform(-24, 24, (n, 2)), rng.uniform(-4, 4, n)])
    # some robots in contact or on exactly the same line as a neighbour (ties, grazing rays)
    k = data.draw(st.integers(0, n // 2))
    poses[1 : 1 + k, :2] = poses[:k, :2] + rng.choice([0.0, 0.3, 0.5], (k, 2))
    poses[1 : 1 + k, 2] = rng.choice([0.0, math.pi / 2, poses[0, 2]], k)
    return poses


CONE = 0.5236  # [rad] the P3-DX's 30 deg beam


@settings(database=None, max_examples=60, deadline=None)
@given(
    world=maps(),
    data=st.data(),
    max_range=st.sampled_from([0.0, 0.7, 4.0, 9.0]),
    model=st.sampled_from(["ray", "cone", "mixed", "wide"]),
)
def test_culled_scan_equals_brute_force(
    world: StaticMap, data: st.DataObject, max_range: float, model: str
) -> None:
    poses = robots(data, 80)
    n = poses.shape[0]
    radii = np.full(n, 0.25)
    movers = np.column_stack([poses[:3, :2] + 1.0, np.full(min(3, n), 0.3)])
    # per robot: rays, 30 deg cones, both (every third a ray), or 2 rad cones (too wide for
    # a block: the brute-force fallback)
    widths: dict[str, float | np.ndarray] = {
        "ray": 0.0,
        "cone": CONE,
        "mixed": np.where(np.arange(n) % 3 == 0, 0.0, CONE),
        "wide": 2.0,
    }
    width = widths[model]
    brute = scan(
        poses, radii, P3DX_SONAR, world, movers, max_range, beam_width=width, culling=False
    )
    culled = scan(
        poses, radii, P3DX_SONAR, world, movers, max_range, beam_width=width, culling=True
    )
    np.testing.assert_array_equal(culled, brute)  # bit for bit, not approximately


@settings(database=None, max_examples=60, deadline=None)
@given(world=maps(), data=st.data())
def test_culled_clearance_equals_brute_force(world: StaticMap, data: st.DataObject) -> None:
    poses = robots(data, 120)
    n = poses.shape[0]
    radii = np.random.default_rng(n).uniform(0.0, 1.0, n)
    discs = np.column_stack([poses[:, :2], radii])  # the robots, then two movers
    discs = np.vstack([discs, [[0.0, 0.0, 0.5], [poses[0, 0], poses[0, 1], 0.2]]])
    owner = np.concatenate([np.arange(n), [-1, -1]])
    brute = clearance(poses[:, :2], radii, world, discs, owner, culling=False)
    culled = clearance(poses[:, :2], radii, world, discs, owner, culling=True)
    np.testing.assert_array_equal(culled, brute)
    assert np.array_equal(
        point_in_polygons(poses[:, :2], world.polygons, culling=True),
        point_in_polygons(poses[:, :2], world.polygons, culling=False),
    )


@settings(database=None, max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_rays=st.integers(5, 400),
    max_range=st.floats(0.0, 10.0),
)
def test_culled_cast_equals_brute_force_on_raw_shapes(
    seed: int, n_rays: int, max_range: float
) -> None:
    rng = np.random.default_rng(seed)
    origins = rng.uniform(-10, 10, (n_rays, 2))
    angles = rng.choice([0.0, math.pi / 4, math.pi / 2, rng.uniform(-4, 4)], n_rays)
    dirs = np.column_stack([np.cos(angles), np.sin(angles)])
    starts = rng.uniform(-12, 12, (60, 2))
    segs = np.column_stack([starts, starts + rng.uniform(-3, 3, (60, 2))])
    segs[:5, 3] = segs[:5, 1]  # horizontal segments: rays along them are collinear
    segs[5:8, 2:] = segs[5:8, :2]  # points
    origins[:5] = segs[:5, :2] - [1.0, 0.0]  # rays along the horizontal segments
    angles[:5] = 0.0
    dirs[:5] = [1.0, 0.0]
    circles = np.column_stack([rng.uniform(-12, 12, (40, 2)), rng.uniform(0, 1.5, 40)])
    own_r = rng.integers(-1, 4, n_rays)
    own_c = rng.integers(-1, 4, 40)
    brute = cast(origins, dirs, segs, circles, max_range, own_r, own_c, culling=False)
    culled = cast(origins, dirs, segs, circles, max_range, own_r, own_c, culling=True)
    np.testing.assert_array_equal(culled, brute)
    # the same beams as cones, 30 deg, wide or rays, mixed
    width = rng.choice([0.0, CONE, 1.2, 3.0], n_rays)
    brute = cast(
        origins, dirs, segs, circles, max_range, own_r, own_c, beam_width=width, culling=False
    )
    culled = cast(
        origins, dirs, segs, circles, max_range, own_r, own_c, beam_width=width, culling=True
    )
    np.testing.assert_array_equal(culled, brute)


def _stepped_world_agrees_with_brute_force(n: int, steps: int) -> None:
    """The n-robot cluttered circle ``steps`` ticks into the swap: the World's scans (30 deg
    cones, the default) and clearances equal the brute-force ones bit for bit."""
    w = World(loads(swaps.text(n, cluttered=True, max_time=5.0)))
    for _ in range(steps):
        ranges = w.scans()
        w.step(*standin_commands(w, ranges))
    brute = scan(
        w.poses,
        w.radii,
        w.sonar_poses,
        w.map,
        w.movers.positions,
        4.0,
        beam_width=w.beam_width,
        culling=False,
    )
    np.testing.assert_array_equal(w.scans(), np.minimum(brute, w.sonar_range[:, None]))
    owner = np.concatenate([np.arange(w.n), np.full(len(w.movers), -1)])
    np.testing.assert_array_equal(
        w.clearance(),
        clearance(w.poses[:, :2], w.radii, w.map, w.discs(), owner, culling=False),
    )


def test_world_uses_the_culled_path_and_agrees(monkeypatch: pytest.MonkeyPatch) -> None:
    # 100 robots in the cluttered circle: large enough for the default (None) to cull
    calls = {"scan": 0, "clearance": 0}

    def counted(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            calls[name] += 1
            return fn(*args, **kwargs)

        return wrapper

    # the culled kernels themselves: were the World to brute-force, neither would run
    monkeypatch.setattr(sonar, "_scan_blocks", counted("scan", sonar._scan_blocks))
    monkeypatch.setattr(shapes, "_gaps_blocks", counted("clearance", shapes._gaps_blocks))
    _stepped_world_agrees_with_brute_force(100, 20)
    assert calls["scan"] >= 21 and calls["clearance"] >= 21, calls


# --- the radius rule and the scenarios ------------------------------------------------------


def test_radius_rule() -> None:
    assert swaps.circle_radius(2) == 4.0  # the 4 m floor
    assert swaps.circle_radius(256) == pytest.approx(256 * 1.5 / (2 * math.pi), abs=1e-3)
    for n in (2, 8, 32, 256):
        sc = loads(swaps.text(n, cluttered=True, max_time=10.0))
        c = sc.bounds[2] / 2
        radius = math.dist(sc.robots[0].start[:2], (c, c))
        assert radius == pytest.approx(swaps.circle_radius(n), abs=1e-5)
        assert 2 * math.pi * radius / n >= 1.5 - 1e-3  # centres >= 1.5 m apart along the arc
        # every goal lies on the circle, 0.05 rad past the antipode
        for r in sc.robots:
            a_start = math.atan2(r.start[1] - c, r.start[0] - c)
            a_goal = math.atan2(r.goal[1] - c, r.goal[0] - c)
            turn = math.remainder(a_goal - a_start - math.pi, math.tau)
            assert turn == pytest.approx(swaps.GOAL_TURN, abs=1e-5)


def test_scale_scenarios_take_the_default_models_or_the_sonar_asked_for() -> None:
    (default,) = {
        r.sonar_model for r in loads(swaps.text(8, cluttered=False, max_time=10.0)).robots
    }
    assert default == "cone"
    text = swaps.text(8, cluttered=True, max_time=10.0, sonar_model="ray")
    robots = loads(text).robots
    assert {(r.sonar_model, r.dynamics) for r in robots} == {("ray", "p3dx")}


# --- vtpc-bench scale -----------------------------------------------------------------------


def _bench(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [script("vtpc-bench"), "scale", *argv],
        capture_output=True,
        text=True,
        timeout=300,
    )


def _benches(*argvs: list[str]) -> list[subprocess.CompletedProcess[str]]:
    """``_bench`` of each argv, all started at once (each its own folder and ports)."""
    procs = [
        subprocess.Popen(
            [script("vtpc-bench"), "scale", *argv],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for argv in argvs
    ]
    done = []
    try:
        for p, argv in zip(procs, argvs, strict=True):
            out, err = p.communicate(timeout=300)
            done.append(subprocess.CompletedProcess(argv, p.returncode, out, err))
    finally:
        for p in procs:
            p.kill()  # (a no-op for those that exited)
            p.wait()
    return done


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_bench_scale_distributed_n2_and_n4_succeed(tmp_path: Path) -> None:
    # real world + one agent process per robot over Zenoh; the default time limit,
    # 4 * 2R / v + 60 s = 4 * 8 / 0.5 + 60 = 124 s of sim time for the 4 m circle
    # and at the same time, a limit too short to cross the circle (8 m at 0.5 m/s needs
    # >= 16 s)
    done, short = _benches(
        ["--out", str(tmp_path / "a"), "--n", "2,4"],
        ["--out", str(tmp_path / "b"), "--n", "2", "--max-time", "3"],
    )
    assert done.returncode == 0, done.stderr
    assert short.returncode == 1, short.stderr  # not every robot reached: exit 1
    a, b = _rows(tmp_path / "a" / "scale.csv"), _rows(tmp_path / "b" / "scale.csv")
    assert [r["n"] for r in a + b] == ["2", "4", "2"]
    columns = [c.key for c in DIST_COLUMNS]
    for r in a + b:
        assert list(r) == columns and all(r[k] != "" for k in columns)
        for k in columns[:-1]:  # every figure is a finite number (finish is a word)
            assert math.isfinite(float(r[k])), k
        assert float(r["ticks_per_s"]) > 0 and float(r["rss_world_mb"]) > 0
        assert float(r["rss_agent_mb"]) > 0 and float(r["latency_ms_p50"]) > 0
        assert float(r["pulse_ms_p50"]) > 0 and r["collisions"] == "0"
    for r in a:  # every robot reached its goal, none collided (the traffic rule's job at 4)
        assert r["success"] == "1.0" and r["finish"] == "all_done", r
    assert a[1]["processes"] == "4"  # one agent process per robot up to 64
    assert b[0]["success"] == "0.0" and b[0]["finish"] == "max_time"
    assert b[0]["ticks"] == "60"  # 3 s / 0.05 s
    for d, runs in ((tmp_path / "a", 2), (tmp_path / "b", 1)):
        assert (d / "scale.md").read_text().count("\n|") >= 2 + runs  # header, rule, rows
        assert (d / "scale.png").stat().st_size > 0
        assert len(list((d / "scenarios").glob("*.toml"))) == runs
        assert len(list((d / "runs").glob("*/metrics.json"))) == runs


def test_bench_scale_world_only(tmp_path: Path) -> None:
    done = _bench(
        "--out", str(tmp_path), "--world-only", "--cluttered", "--n", "2,8,32", "--max-time", "2"
    )
    assert done.returncode == 0, done.stderr
    rows = _rows(tmp_path / "scale_world.csv")
    assert [r["n"] for r in rows] == ["2", "8", "32"]
    for r in rows:
        assert r["ticks"] == "40"  # 2 s / 0.05 s
        assert 0 < float(r["scans_ms_p50"]) <= float(r["scans_ms_p99"])
        assert float(r["world_ms_p50"]) > 0 and float(r["ticks_per_s"]) > 0
    assert (tmp_path / "scale_world.png").stat().st_size > 0
    assert not (tmp_path / "scale.csv").exists()  # the distributed table is not overwritten


@pytest.mark.slow
def test_culled_equals_brute_force_at_1000_robots() -> None:
    """The 1000-robot cluttered circle (35k wall segments) part-way into the swap."""
    _stepped_world_agrees_with_brute_force(1000, 40)


def test_bench_scale_in_process(tmp_path: Path) -> None:
    # the planner question without processes: N = 2 and 8 swaps on the 4 m circle all reach
    # (and at the same time: --world-only with it, refused)
    done, both = _benches(
        ["--out", str(tmp_path), "--in-process", "--n", "2,8"],
        ["--out", str(tmp_path / "refused"), "--in-process", "--world-only", "--n", "2"],
    )
    assert done.returncode == 0, done.stderr
    rows = _rows(tmp_path / "scale_inproc.csv")
    assert [r["n"] for r in rows] == ["2", "8"]
    for r in rows:
        assert r["success"] == "1.0" and r["collisions"] == "0" and r["finish"] == "all_done"
        # the 8 m swap at 0.5 m/s takes >= 16 s; both end well inside the 124 s limit
        assert 16.0 <= float(r["sim_time_s"]) < 124.0
        assert float(r["path_m_mean"]) >= 8.0 - 0.02  # at least the diameter (less tolerance)
    assert (tmp_path / "scale_inproc.png").stat().st_size > 0
    assert "in process" in (tmp_path / "scale_inproc.md").read_text()
    assert both.returncode == 2 and "exclude each other" in both.stderr
