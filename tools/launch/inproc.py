"""The lockstep loop with no transport: ``world.sim.World`` and every robot's planner in one
process. The same arithmetic as a distributed lockstep run (scan k for every driving robot,
command k from each planner, one ``dt``), so the same trajectories; for planner questions at
large N — does a 128-robot swap get through? — without 128 processes on 2 cores.

Not a claim about the distributed system: `vtpc-bench scale` without ``--in-process`` and
tests/test_e2e.py are that. ``vtpc-bench scale --in-process`` uses this.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from vtpc.agents import planners
from vtpc.world.metrics import RunMetrics
from vtpc.world.scenario import task_for
from vtpc.world.scenario_types import Scenario
from vtpc.world.sim import COLLIDED, DRIVING, REACHED, World


def run(
    sc: Scenario, planner: str | None = None, stop: threading.Event | None = None
) -> dict[str, Any]:
    """Run ``sc`` to its end (every robot reached or collided, or ``max_time``); returns
    reached / collided counts (``collisions_at_fault``: those whose robot was driving into
    the contact), ticks, sim and wall time, and per-robot path lengths [m]; ``robots``: one
    row per robot (``RunMetrics.outcomes``: metrics.json's names, plus ``collided_with``);
    ``collision_events``: metrics.json's, one per collision."""
    t0 = time.perf_counter()
    w = World(sc)
    robots = [
        planners.make(planner or r.planner, task_for(sc, i, planner))
        for i, r in enumerate(sc.robots)
    ]
    max_ticks = round(sc.max_time / sc.dt)
    metrics = RunMetrics.of(sc, "lockstep", planner)
    # unlike the world server's record, the smallest gap here counts tick 0's too
    metrics.clearance(w.last_clearance)
    while not w.done() and w.tick < max_ticks and not (stop is not None and stop.is_set()):
        scans = w.scans()
        vr, vl = np.zeros(w.n), np.zeros(w.n)
        for i in np.flatnonzero(w.status == DRIVING).tolist():
            vr[i], vl[i], _ = robots[i].step(w.poses[i].copy(), scans[i])
        before = w.poses[:, :2].copy()
        metrics.account(w, before, w.step(vr, vl))
    reached = int(np.sum(w.status == REACHED))
    rows = metrics.outcomes()
    return {
        "n": w.n,
        "ticks": w.tick,
        "sim_time_s": round(w.t, 3),
        "wall_s": round(time.perf_counter() - t0, 2),
        "reached": reached,
        "collisions": int(np.sum(w.status == COLLIDED)),
        "collisions_at_fault": sum(rm.collisions_at_fault for rm in metrics.robots),
        "success": round(reached / w.n, 3) if w.n else 0.0,
        "finish": "all_done"
        if w.done()
        else ("max_time" if w.tick >= max_ticks else "interrupted"),
        "path_m_mean": round(float(np.mean([rm.path_length_m for rm in metrics.robots])), 3)
        if w.n
        else 0.0,
        "min_clearance_m": round(min(rm.min_clearance_m for rm in metrics.robots), 3)
        if w.n
        else 0.0,
        "robots": rows,
        "collision_events": list(metrics.collision_events),
    }
