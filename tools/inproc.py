"""The lockstep loop with no transport: ``world.sim.World`` and every robot's planner in one
process. The same arithmetic as a distributed lockstep run (scan k for every driving robot,
command k from each planner, one ``dt``), so the same trajectories; for planner questions at
large N — does a 128-robot swap get through? — without 128 processes on 2 cores.

Not a claim about the distributed system: `vtpc-bench scale` without ``--in-process`` and
tests/test_e2e.py are that. ``vtpc-bench scale --in-process`` uses this.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np

from vtpc.agents import planners
from vtpc.world.scenario import task_for
from vtpc.world.scenario_types import Scenario
from vtpc.world.sim import COLLIDED, DRIVING, REACHED, Collision, World


def run(
    sc: Scenario, planner: str | None = None, stop: threading.Event | None = None
) -> dict[str, Any]:
    """Run ``sc`` to its end (every robot reached or collided, or ``max_time``); returns
    reached / collided counts (``collisions_at_fault``: those whose robot was driving into
    the contact), ticks, sim and wall time, and per-robot path lengths [m]; ``robots``: one
    row per robot (``robot_rows``)."""
    t0 = time.perf_counter()
    w = World(sc)
    robots = [
        planners.make(planner or r.planner, task_for(sc, i, planner))
        for i, r in enumerate(sc.robots)
    ]
    max_ticks = round(sc.max_time / sc.dt)
    length = np.zeros(w.n)
    min_clearance = np.array(w.last_clearance, dtype=float)
    reached_t: dict[int, float] = {}  # robot index -> [s] sim time it reached its goal
    hits: list[Collision] = []
    while not w.done() and w.tick < max_ticks and not (stop is not None and stop.is_set()):
        scans = w.scans()
        vr, vl = np.zeros(w.n), np.zeros(w.n)
        for i in np.flatnonzero(w.status == DRIVING).tolist():
            vr[i], vl[i], _ = robots[i].step(w.poses[i].copy(), scans[i])
        before = w.poses[:, :2].copy()
        ev = w.step(vr, vl)
        reached_t.update((i, round(w.t, 6)) for i in ev.reached)
        hits += ev.collided
        length += np.hypot(*(w.poses[:, :2] - before).T)
        np.minimum(min_clearance, w.last_clearance, out=min_clearance)
    reached = int(np.sum(w.status == REACHED))
    return {
        "n": w.n,
        "ticks": w.tick,
        "sim_time_s": round(w.t, 3),
        "wall_s": round(time.perf_counter() - t0, 2),
        "reached": reached,
        "collisions": int(np.sum(w.status == COLLIDED)),
        "collisions_at_fault": sum(c.at_fault for c in hits),
        "success": round(reached / w.n, 3) if w.n else 0.0,
        "finish": "all_done"
        if w.done()
        else ("max_time" if w.tick >= max_ticks else "interrupted"),
        "path_m_mean": round(float(length.mean()), 3) if w.n else 0.0,
        "min_clearance_m": round(float(min_clearance.min()), 3) if w.n else 0.0,
        "robots": robot_rows(sc, reached_t, hits, length, min_clearance),
    }


def robot_rows(
    sc: Scenario,
    reached_t: dict[int, float],
    hits: list[Collision],
    length: np.ndarray,
    min_clearance: np.ndarray,
) -> list[dict[str, Any]]:
    """Per robot (metrics.json's names): id, reached, time_to_goal_s, path_length_m,
    straight_line_m, collisions, collisions_at_fault, collided_with (the other parties),
    min_clearance_m (from tick 0). ``length``, ``min_clearance``: (N,) [m]."""
    return [
        {
            "id": r.id,
            "reached": i in reached_t,
            "time_to_goal_s": reached_t.get(i),
            "path_length_m": round(float(length[i]), 6),
            "straight_line_m": round(math.dist(r.start[:2], r.goal), 6),
            "collisions": sum(c.index == i for c in hits),
            "collisions_at_fault": sum(c.index == i and c.at_fault for c in hits),
            "collided_with": [c.other for c in hits if c.index == i],
            "min_clearance_m": round(float(min_clearance[i]), 6),
        }
        for i, r in enumerate(sc.robots)
    ]
