"""The console table ``vtpc-run`` prints from a run's metrics.json: one row per robot (the
paper's Table IV columns plus reached, time to goal, clearance, collisions), a legend that
says what each column is, and the run's one-line summary."""

from __future__ import annotations

import textwrap
from typing import Any


def finish_text(metrics: dict[str, Any]) -> str:
    """The finish reason and, if any robot collided, how many collisions and how many at
    fault: "all_done", "all_done, 2 collisions (1 at fault)"."""
    events = metrics.get("collision_events", [])
    n = len(events)
    if not n:
        return str(metrics["finish_reason"])
    fault = sum(1 for e in events if e["at_fault"])
    return f"{metrics['finish_reason']}, {n} collision{'s' if n != 1 else ''} ({fault} at fault)"


def _collided(events: list[dict[str, Any]]) -> str:
    """A robot's collisions as a table cell: "robot 2, at fault", "static, hit", "-"."""
    if not events:
        return "-"
    return "; ".join(f"{e['other']}, {'at fault' if e['at_fault'] else 'hit'}" for e in events)


LEGEND = (
    "robot: its id; planner: what its agent ran; reached: within its goal tolerance; "
    "path [m]: the length driven; CT [s] / PT [ms]: planner + controller time, the sum and "
    "the mean per pulse (the paper's Table III), PT p50 / p99 its percentiles [ms]; goal [s]: "
    "time to goal; clear [m]: smallest gap to anything; coll: collisions; miss: ticks without "
    "a command; collided: the other party and whether this robot was driving into it (at "
    "fault) or was hit (hit)"
)


def table(metrics: dict[str, Any]) -> str:
    head = (
        f"{'robot':>5} {'planner':>7} {'reached':>7} {'path[m]':>8} {'CT[s]':>7} {'PT[ms]':>7} "
        f"{'PT p50':>7} {'PT p99':>7} {'goal[s]':>8} {'clear[m]':>8} {'coll':>4} {'miss':>4} "
        f"collided"
    )
    lines = [head, "-" * len(head)]
    by_robot: dict[int, list[dict[str, Any]]] = {}
    for e in metrics.get("collision_events", []):
        by_robot.setdefault(e["robot"], []).append(e)
    for r in metrics["robots"]:
        ttg = r["time_to_goal_s"]
        clear = r["min_clearance_m"]
        lines.append(
            f"{r['id']:>5} {r['planner']:>7} {'yes' if r['reached'] else 'NO':>7} "
            f"{r['path_length_m']:>8.3f} {r['computational_time_s']:>7.4f} "
            f"{r['pulse_time_ms']:>7.4f} {r['pulse_time_p50_ms']:>7.4f} "
            f"{r['pulse_time_p99_ms']:>7.4f} "
            f"{(f'{ttg:.2f}' if ttg is not None else '-'):>8} "
            f"{(f'{clear:.3f}' if clear is not None else '-'):>8} "
            f"{r['collisions']:>4} {r['missed_ticks']:>4} {_collided(by_robot.get(r['id'], []))}"
        )
    lat = metrics["loop_latency_ms"]
    lines += textwrap.wrap(LEGEND, 100, initial_indent="legend: ", subsequent_indent="  ")
    lines.append(
        f"{metrics['scenario']}: {metrics['ticks']} ticks, {metrics['sim_time_s']:.2f} s sim in "
        f"{metrics['wall_time_s']:.2f} s wall ({finish_text(metrics)}); "
        f"loop latency scan->cmd p50 {lat['p50']:.3f} ms, p99 {lat['p99']:.3f} ms"
    )
    return "\n".join(lines)
