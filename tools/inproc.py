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

from agents import planners
from world.scenario import Scenario, task_for
from world.sim import COLLIDED, DRIVING, REACHED, World


def run(
    sc: Scenario, planner: str | None = None, stop: threading.Event | None = None
) -> dict[str, Any]:
    """Run ``sc`` to its end (every robot reached or collided, or ``max_time``); returns
    reached / collided counts (``collisions_at_fault``: those whose robot was driving into
    the contact), ticks, sim and wall time, and per-robot path lengths [m]."""
    t0 = time.perf_counter()
    w = World(sc)
    robots = [
        planners.make(planner or r.planner, task_for(sc, i, planner))
        for i, r in enumerate(sc.robots)
    ]
    max_ticks = round(sc.max_time / sc.dt)
    length = np.zeros(w.n)
    min_clearance = np.array(w.last_clearance, dtype=float)
    at_fault = 0
    while not w.done() and w.tick < max_ticks and not (stop is not None and stop.is_set()):
        scans = w.scans()
        vr, vl = np.zeros(w.n), np.zeros(w.n)
        for i in np.flatnonzero(w.status == DRIVING).tolist():
            vr[i], vl[i], _ = robots[i].step(w.poses[i].copy(), scans[i])
        before = w.poses[:, :2].copy()
        at_fault += sum(c.at_fault for c in w.step(vr, vl).collided)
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
        "collisions_at_fault": at_fault,
        "success": round(reached / w.n, 3) if w.n else 0.0,
        "finish": "all_done"
        if w.done()
        else ("max_time" if w.tick >= max_ticks else "interrupted"),
        "path_m_mean": round(float(length.mean()), 3) if w.n else 0.0,
        "min_clearance_m": round(float(min_clearance.min()), 3) if w.n else 0.0,
    }
