"""``vtpc-bench scale --world-only``: the pure ``world.sim.World`` timed, no Zenoh.

Each tick ``scans()`` then ``step()`` under the stand-in controller's commands (standin.py):
wall-clock time of each, and the CPU time of this process (what other load on the machine
does not inflate).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from vtpc.tools.bench.standin import standin_commands
from vtpc.world.scenario_types import Scenario
from vtpc.world.sim import DRIVING, REACHED, World
from vtpc.world.swaps import circle_radius


def world_only(sc: Scenario, sim_time: float) -> dict[str, Any]:
    """Time ``World.scans()`` and ``World.step()`` for ``sim_time`` [s] of stand-in driving."""
    t0 = time.perf_counter()
    w = World(sc)
    build_s = time.perf_counter() - t0
    ticks = round(sim_time / sc.dt)
    scan_s: list[float] = []
    step_s: list[float] = []
    cpu_s: list[float] = []  # this process's CPU time: what a loaded machine does not inflate
    for _ in range(ticks):
        if w.done():
            break
        a, a_cpu = time.perf_counter(), time.process_time()
        ranges = w.scans()
        b, b_cpu = time.perf_counter(), time.process_time()
        vr, vl = standin_commands(w, ranges)
        c, c_cpu = time.perf_counter(), time.process_time()
        w.step(vr, vl)
        scan_s.append(b - a)
        step_s.append(time.perf_counter() - c)
        cpu_s.append((b_cpu - a_cpu) + (time.process_time() - c_cpu))
    total = np.add(scan_s, step_s)
    return {
        "n": w.n,
        "radius_m": circle_radius(w.n),
        "segments": int(w.map.segments.shape[0]),
        "ticks": len(total),
        "world_ms_p50": _ms(total, 50),
        "world_ms_p99": _ms(total, 99),
        "world_cpu_ms_p50": _ms(cpu_s, 50),
        "scans_ms_p50": _ms(scan_s, 50),
        "scans_ms_p99": _ms(scan_s, 99),
        "step_ms_p50": _ms(step_s, 50),
        "step_ms_p99": _ms(step_s, 99),
        "ticks_per_s": round(len(total) / float(np.sum(total)), 1) if len(total) else 0.0,
        "build_s": round(build_s, 2),
        "reached": int(np.sum(w.status == REACHED)),
        "collided": int(np.sum((w.status != REACHED) & (w.status != DRIVING))),
    }


def _ms(xs: Sequence[float] | np.ndarray, q: float) -> float:
    return round(1e3 * float(np.percentile(xs, q)), 3) if len(xs) else 0.0
