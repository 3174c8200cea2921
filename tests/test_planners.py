"""Baseline planners (agents/planners/): closed loops in-process, D* Lite's incremental repair,
and one distributed run.

The closed loops use world.sim.World for sonar and kinematics with no Zenoh. To keep them
fast, the eight start headings run at once in one world: eight copies of the same 15 m x 10 m
room stacked along y, separated by walls, so no robot ever sees (or meets) another, and each
robot runs its own planner instance on its own Task — exactly what eight separate runs would
do, at the cost of one world. The rooms keep every wall out of sonar range (4 m) of the goal:
with a wall within range behind its goal, `apf` (no target circle) settles short of it, where
that wall's repulsion balances the attraction (`test_apf_stalls_short_of_a_goal_near_a_wall`).
"""

from __future__ import annotations

import heapq
import math
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from vtpc.agents import planners
from vtpc.agents.nav.dstar_lite import DStarLite
from vtpc.tools.bench.replay import replay
from vtpc.tools.bench.table4 import seeded_scenario
from vtpc.world.scenario import load, loads, task_for
from vtpc.world.scenario_types import Scenario
from vtpc.world.sim import COLLIDED, DRIVING, REACHED, World

PLANNERS = ("vtpc", "apf", "dwa", "dstar", "pso")
HEADINGS = [k * math.pi / 4 - math.pi for k in range(8)]  # -180° ... 135° [rad]
ROOM = 10.0  # [m] height of one room
# [m] the wall's middle sits this far to the left of the start-goal line: dead centre, the
# purely reactive vtpc and apf can loop forever in front of it from the headings that arrive
# there exactly on the line (the symmetric trap fig13's layout also avoids)
WALL_SHIFT = 0.3


def lanes(wall: bool) -> Scenario:
    """Eight 15 x 10 m rooms; robot k starts at (2, 5) of room k facing HEADINGS[k]. Empty,
    its goal is (6, 5); with `wall`, the goal is (10, 5) and a 2 m wall (0.2 m thick) stands
    across the way at x = 5.5, 4.5 m before the goal, its middle WALL_SHIFT off the line."""
    gx = 10.0 if wall else 6.0
    text = [
        'name = "lanes"',
        "dt = 0.05",
        "max_time = 60.0",
        f"bounds = [0.0, 0.0, 15.0, {8 * ROOM}]",
        "[robot]",
        "max_wheel_speed = 0.5",
        # the paper's setting, as in Figs. 9-13: pure kinematics and exact rays. Under the
        # 30 deg cones (the world's default) every beam facing the wall reads its nearest
        # point, so vtpc and apf stall in front of it from one or two headings (their local
        # minimum; the default stack is to escape it)
        'dynamics = "kinematic"',
        'sonar_model = "ray"',
    ]
    for k, th in enumerate(HEADINGS):
        y = k * ROOM + 5.0
        text += ["[[robots]]", f"id = {k}", f"start = [2.0, {y}, {th!r}]", f"goal = [{gx}, {y}]"]
    for k in range(1, 8):
        text += ["[[walls]]", f"points = [[0.0, {k * ROOM}], [15.0, {k * ROOM}]]"]
    if wall:
        for k in range(8):
            y = k * ROOM + 5.0
            text += [
                "[[walls]]",
                f"points = [[5.5, {y - 1.0 + WALL_SHIFT}], [5.5, {y + 1.0 + WALL_SHIFT}]]",
                "thickness = 0.2",
            ]
    return loads("\n".join(text))


def closed_loop(
    sc: Scenario, planner: str, max_ticks: int | None = None
) -> tuple[World, dict[str, np.ndarray]]:
    """Run every robot of `sc` with `planner` until all are done; returns the world and
    per-robot min clearance [m], pulse count and mean pulse time [ms]."""
    w = World(sc)
    agents = [planners.make(planner, task_for(sc, i, planner)) for i in range(w.n)]
    limit = max_ticks if max_ticks is not None else round(sc.max_time / sc.dt)
    clear = w.last_clearance.copy()
    pulses = np.zeros(w.n, dtype=int)
    busy = np.zeros(w.n)
    while not w.done() and w.tick < limit:
        ranges = w.scans()
        vr, vl = np.zeros(w.n), np.zeros(w.n)
        for i in np.flatnonzero(w.status == DRIVING):
            t0 = time.perf_counter()
            vr[i], vl[i], _ = agents[i].step(w.poses[i].copy(), ranges[i].copy())
            busy[i] += time.perf_counter() - t0
            pulses[i] += 1
        w.step(vr, vl)
        clear = np.minimum(clear, w.last_clearance)
    return w, {"clearance": clear, "pulses": pulses, "pt_ms": 1e3 * busy / np.maximum(pulses, 1)}


def test_every_baseline_is_registered() -> None:
    assert set(PLANNERS) <= set(planners.REGISTRY)


@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize("wall", [False, True], ids=["empty", "wall"])
def test_reaches_the_goal_from_every_heading(planner: str, wall: bool) -> None:
    w, info = closed_loop(lanes(wall), planner)
    print(
        f"{planner} wall={wall}: t={w.t:.2f} s, pulses {info['pulses'].tolist()}, "
        f"PT {np.round(info['pt_ms'], 3).tolist()} ms"
    )
    status = dict(zip(HEADINGS, w.status.tolist(), strict=True))
    assert all(s == REACHED for s in status.values()), status
    assert not (w.status == COLLIDED).any()
    assert info["clearance"].min() > 0.0
    goal_gap = np.hypot(*(w.goals - w.poses[:, :2]).T)
    assert goal_gap.max() <= 0.01  # the paper's tolerance


@pytest.mark.parametrize("planner", PLANNERS)
def test_plan_results_are_consistent_and_deterministic(planner: str) -> None:
    sc = lanes(True)
    runs = []
    for _ in range(2):
        w = World(sc)
        agent = planners.make(planner, task_for(sc, 4, planner))  # room 4: facing the wall
        outs = []
        for _tick in range(120):
            ranges = w.scans()
            vr, vl, res = agent.step(w.poses[4].copy(), ranges[4].copy())
            assert res.waypoint.shape == (2,) and np.isfinite(res.waypoint).all()
            assert res.points.ndim == 2 and res.points.shape[1] == 2
            assert res.relevant.shape == (res.points.shape[0],)
            assert res.f_att.shape == res.f_rep.shape == res.f_total.shape == (2,)
            outs.append((vr, vl, *res.waypoint.tolist()))
            cmd = np.zeros(w.n)
            cmd_l = np.zeros(w.n)
            cmd[4], cmd_l[4] = vr, vl
            w.step(cmd, cmd_l)
        runs.append(outs)
    assert runs[0] == runs[1]  # bit for bit


def test_apf_considers_every_echo_vtpc_only_the_intersection() -> None:
    sc = lanes(True)
    w = World(sc)
    ranges = w.scans()[4]
    pose = w.poses[4].copy()
    _, _, v = planners.make("vtpc", task_for(sc, 4, "vtpc")).step(pose, ranges)
    _, _, a = planners.make("apf", task_for(sc, 4, "apf")).step(pose, ranges)
    assert np.array_equal(v.points, a.points)
    assert a.relevant.all() and a.relevant.size > 0
    # echoes behind the robot (the room's back wall at x = 0) are outside the target circle
    assert v.relevant.sum() < a.relevant.sum()
    assert np.array_equal(v.relevant, v.relevant & a.relevant)


def test_apf_stalls_short_of_a_goal_near_a_wall() -> None:
    # Goal 1.5 m in front of a wall (in sonar range, beyond the goal): VTPC ignores echoes
    # outside the target circle and reaches; APF's repulsion from that wall balances the
    # attraction k·Ra (eq. 7) short of the goal, for good.
    sc = loads(
        "\n".join(
            [
                'name = "gnron"', "max_time = 40.0", "bounds = [0.0, 0.0, 10.5, 10.0]",
                "[robot]", "max_wheel_speed = 0.5",
                "[[robots]]", "id = 0", "start = [2.0, 5.0, 0.0]", "goal = [9.0, 5.0]",
            ]
        )
    )  # fmt: skip
    v, _ = closed_loop(sc, "vtpc")
    a, _ = closed_loop(sc, "apf")
    assert v.status.tolist() == [REACHED]
    assert a.status.tolist() == [DRIVING]
    assert 0.01 < float(np.hypot(*(a.goals[0] - a.poses[0, :2]))) < 0.5


# --- D* Lite ---------------------------------------------------------------------------------


def _cell(i: int, j: int, ny: int = 10) -> int:
    return i * ny + j


def _dijkstra(nx: int, ny: int, start: int, goal: int, blocked: set[int]) -> float:
    """From scratch, independent of DStarLite: cost of start -> goal on the 8-connected grid
    of unit cells where a blocked cell (other than the goal) cannot be entered."""
    dist = {start: 0.0}
    heap = [(0.0, start)]
    while heap:
        d, u = heapq.heappop(heap)
        if u == goal:
            return d
        if d > dist[u]:
            continue
        i, j = divmod(u, ny)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                a, b = i + di, j + dj
                if (di or dj) and 0 <= a < nx and 0 <= b < ny:
                    v = a * ny + b
                    if v in blocked and v != goal:
                        continue
                    nd = d + (math.sqrt(2.0) if di and dj else 1.0)
                    if nd < dist.get(v, math.inf):
                        dist[v] = nd
                        heapq.heappush(heap, (nd, v))
    return math.inf


def test_dstar_lite_incremental_equals_from_scratch_exact() -> None:
    # 10 x 10 unit cells, start (0, 0), goal (9, 9).
    start, goal = _cell(0, 0), _cell(9, 9)
    ds = DStarLite(10, 10, 1.0, start, goal)
    ds.compute_shortest_path()
    assert ds.cost() == pytest.approx(9 * math.sqrt(2.0), abs=1e-12)  # 9 diagonal moves

    # A wall in column i = 5, rows j = 0..8: the only way through is (5, 9).
    wall = [_cell(5, j) for j in range(9)]
    assert ds.set_blocked(wall, True) == wall
    ds.compute_shortest_path()
    # (0,0) -> (5,9): 5 diagonals + 4 straight; (5,9) -> (9,9): 4 straight: 8 + 5·√2
    assert ds.cost() == pytest.approx(8 + 5 * math.sqrt(2.0), abs=1e-12)
    fresh = DStarLite(10, 10, 1.0, start, goal, wall)
    fresh.compute_shortest_path()
    assert ds.cost() == pytest.approx(fresh.cost(), abs=1e-12)
    assert ds.cost() == pytest.approx(_dijkstra(10, 10, start, goal, set(wall)), abs=1e-12)
    path = ds.path()
    assert path[0] == start and path[-1] == goal and not set(path) & set(wall)

    # The robot moves to (1, 1) (km grows), then the wall is removed again.
    ds.move_start(_cell(1, 1))
    ds.compute_shortest_path()
    # (1,1) -> (5,9): 4 diagonals + 4 straight; then 4 straight: 8 + 4·√2
    assert ds.cost() == pytest.approx(8 + 4 * math.sqrt(2.0), abs=1e-12)
    ds.set_blocked(wall, False)
    ds.compute_shortest_path()
    assert ds.cost() == pytest.approx(8 * math.sqrt(2.0), abs=1e-12)  # 8 diagonals
    fresh = DStarLite(10, 10, 1.0, _cell(1, 1), goal)
    fresh.compute_shortest_path()
    assert ds.cost() == pytest.approx(fresh.cost(), abs=1e-12)
    assert ds.km == pytest.approx(math.sqrt(2.0))  # h((0,0), (1,1)): one diagonal


def test_dstar_lite_no_path_then_path() -> None:
    start, goal = _cell(0, 0), _cell(9, 9)
    ds = DStarLite(10, 10, 1.0, start, goal)
    ds.compute_shortest_path()
    ring = [_cell(i, j) for i in range(7, 10) for j in range(7, 10) if (i, j) != (9, 9)]
    ds.set_blocked(ring, True)  # the goal is walled in
    ds.compute_shortest_path()
    assert ds.cost() == math.inf and ds.path() == [start]
    ds.set_blocked([_cell(7, 7), _cell(8, 8)], False)  # a diagonal way in
    ds.compute_shortest_path()
    # (0,0) -> (7,7) -> (8,8) -> (9,9): 9 diagonals
    assert ds.cost() == pytest.approx(9 * math.sqrt(2.0), abs=1e-12)


@settings(max_examples=40, deadline=None)
# two cases hypothesis once found: keys equal up to an ulp (now rounded, see _KEY_DIGITS)
@example(changes=[([77], 44)])
@example(changes=[([], 6), ([58, 79], 10), ([], 48)])
@given(
    st.lists(
        st.tuples(
            st.lists(st.integers(0, 99), max_size=12),  # cells to flip
            st.integers(0, 99),  # where the robot is next
        ),
        min_size=1,
        max_size=5,
    )
)
def test_dstar_lite_repair_matches_dijkstra(changes: list[tuple[list[int], int]]) -> None:
    start, goal = _cell(0, 0), _cell(9, 9)
    ds = DStarLite(10, 10, 1.0, start, goal)
    ds.compute_shortest_path()
    blocked: set[int] = set()
    for flips, at in changes:
        for c in flips:
            if c == goal:
                continue
            on = c not in blocked
            ds.set_blocked([c], on)
            (blocked.add if on else blocked.discard)(c)
        ds.move_start(at)
        ds.compute_shortest_path()
        expected = _dijkstra(10, 10, at, goal, blocked)
        assert ds.cost() == pytest.approx(expected, abs=1e-9)


def test_dstar_lite_neighbour_offsets_are_the_grid_neighbours() -> None:
    # the table holds offsets shared by border classes; cell + offset must be exactly the
    # in-grid 8-neighbours in (1,0) (0,1) (-1,0) (0,-1) then diagonal order, lengths 1 and √2
    order = ((1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1))
    for nx, ny in ((1, 1), (1, 3), (4, 1), (2, 2), (5, 6)):
        ds = DStarLite(nx, ny, 0.5, 0, nx * ny - 1)
        for u in range(nx * ny):
            i, j = divmod(u, ny)
            want = [
                ((i + di) * ny + j + dj, 0.5 * math.hypot(di, dj))
                for di, dj in order
                if 0 <= i + di < nx and 0 <= j + dj < ny
            ]
            assert [(u + d, c) for d, c in ds._nbrs[u]] == want


def test_dstar_lite_weights_in_one_call_repair_as_one_call_per_weight() -> None:
    """`set_weights` with several weights at once leaves g, rhs, the open list and the path
    exactly as one `set_weight` call per weight does (each neighbour is repaired once, with
    the final weights), over random rounds of changes and moves."""
    rng = np.random.default_rng(3)
    start, goal = _cell(0, 0), _cell(9, 9)
    one, per = DStarLite(10, 10, 0.2, start, goal), DStarLite(10, 10, 0.2, start, goal)
    for ds in (one, per):
        ds.compute_shortest_path()
    for _ in range(12):
        cells = rng.choice(100, size=15, replace=False).tolist()
        weights = rng.choice([1.0, 2.0, 5.0, 20.0, math.inf], size=15).tolist()
        at = int(rng.integers(0, 100))
        one.set_weights(zip(cells, weights, strict=True))
        for w in sorted(set(weights)):
            per.set_weight([c for c, v in zip(cells, weights, strict=True) if v == w], w)
        for ds in (one, per):
            ds.move_start(at)
            ds.compute_shortest_path()
        assert (one.g, one.rhs, one._open) == (per.g, per.rhs, per._open)
        assert one.path() == per.path()
    assert one.cost() < math.inf and one.expanded == per.expanded


def test_dstar_lite_rhs_stays_the_exact_neighbour_minimum() -> None:
    """After every weight change and search, rhs of each cell but the goal is exactly the
    minimum over its neighbours of length x weight + g: the invariant `_repair` updates
    rhs from (weights that fall or rise off the minimum) instead of scanning."""
    rng = np.random.default_rng(5)
    ds = DStarLite(10, 10, 0.2, _cell(0, 0), _cell(9, 9))
    ds.compute_shortest_path()
    for _ in range(40):
        cells = rng.choice(100, size=int(rng.integers(1, 20)), replace=False).tolist()
        weights = rng.choice([1.0, 2.0, 5.0, 20.0, math.inf], size=len(cells)).tolist()
        ds.set_weights(zip(cells, weights, strict=True))
        _assert_rhs_exact(ds)
        ds.move_start(int(rng.integers(0, 100)))
        ds.compute_shortest_path()
        _assert_rhs_exact(ds)


def _assert_rhs_exact(ds: DStarLite) -> None:
    for u in range(ds.nx * ds.ny):
        if u != ds.goal:
            assert ds.rhs[u] == min(ln * ds.weight[u + d] + ds.g[u + d] for d, ln in ds._nbrs[u])


def test_dstar_lite_kept_path_follows_every_change() -> None:
    """`path` keeps its last answer until the start, an expansion or a weight changes: the
    kept one equals a fresh extraction after each kind of change."""
    start, goal = _cell(0, 0), _cell(9, 9)
    ds = DStarLite(10, 10, 1.0, start, goal)
    ds.compute_shortest_path()
    first = ds.path()
    assert first == ds._extract(None) and len(first) == 10  # 9 diagonal moves
    wall = [_cell(5, j) for j in range(9)]
    ds.set_blocked(wall, True)  # a weight changed: no longer the kept diagonal
    assert ds.path() == ds._extract(None) != first
    ds.compute_shortest_path()  # expansions: the way round the wall through (5, 9)
    around = ds.path()
    assert around == ds._extract(None) and _cell(5, 9) in around
    ds.move_start(_cell(1, 1))
    assert ds.path() == ds._extract(None) and ds.path()[0] == _cell(1, 1)
    assert ds.path(max_len=3) == ds._extract(3) and len(ds.path(max_len=3)) == 4


# --- through the distributed runtime (about 5 s) ----------------------------------------------


def test_fig13_dwa_through_the_runtime_and_its_exact_replay(tmp_path: Path) -> None:
    from vtpc.tools.launch.run import run_scenario

    metrics = run_scenario("fig13_crossing", tmp_path, planner="dwa")
    assert [r["planner"] for r in metrics["robots"]] == ["dwa", "dwa"]
    assert metrics["all_reached"] and metrics["collisions"] == 0
    assert all(r["min_clearance_m"] > 0.0 for r in metrics["robots"])
    # bench_table4's offline replay re-plans every pulse from the recorded poses: even the
    # stateful DWA (echo memory, last command) gives back every recorded command bit for bit
    rp = replay(load("fig13_crossing"), tmp_path, "dwa", ticks=300)
    assert rp.identical == rp.compared == rp.pulses == 2 * 300


def test_table4_seeds_move_only_the_starts() -> None:
    base = load("fig13_crossing")
    a, again, b = (loads(seeded_scenario(base, s)) for s in (13, 13, 14))
    assert a.seed == 13 and b.seed == 14
    assert [r.start for r in a.robots] == [r.start for r in again.robots]  # seeded
    assert [r.start for r in a.robots] != [r.start for r in b.robots]
    for r, r0 in zip(a.robots, base.robots, strict=True):
        assert abs(r.start[0] - r0.start[0]) <= 0.2 and abs(r.start[1] - r0.start[1]) <= 0.2
        assert abs(r.start[2] - r0.start[2]) <= 0.1
        assert (r.goal, r.planner, r.max_wheel_speed) == (r0.goal, r0.planner, r0.max_wheel_speed)
    assert (a.bounds, a.rects, a.walls, a.circles) == (base.bounds, base.rects, base.walls,
                                                        base.circles)  # fmt: skip


def test_table4_runs_every_planner_under_both_sonar_models() -> None:
    from vtpc.tools.bench import cli
    from vtpc.tools.bench import table4 as bench_table4

    assert {"vtpc", "vtpc-nav"} <= set(bench_table4.PLANNERS)
    args = cli.build_parser().parse_args(["table4", "--out", "x"])
    assert (args.sonar, args.planners.split(",")) == ("ray,cone", list(bench_table4.PLANNERS))
    rows = bench_table4.run_rows("vtpc-nav", 13, None, "cone")
    assert rows == [
        {"planner": "vtpc-nav", "sonar": "cone", "seed": 13, "robot": None, "reached": False}
    ]
    row = bench_table4.summary("vtpc-nav", rows, "cone")
    assert (row["planner"], row["sonar"], row["paper"], row["success"]) == (
        "vtpc-nav", "cone", "-", "0/1"
    )  # fmt: skip
