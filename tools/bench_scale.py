"""``vtpc-bench scale``: how the runtime grows with N robots (issue 8).

Antipodal circle swaps (``world.generate.circle``, as ``vtpc-scenario circle``) at each N,
optionally with static clutter inside the circle. Per N, through the distributed runtime in
lockstep (one ``vtpc-world``, agent processes over Zenoh on loopback): ticks/s and
sim-time/real-time, world step time, loop latency scan -> cmd, planner pulse time, RSS of
the world and of each agent process, success rate and collisions. ``--world-only`` times the
pure ``world.sim.World`` instead (``scans()`` + ``step()``) with stand-in commands and no
Zenoh: the simulator's own cost. Writes the scenarios, one run folder per N, ``scale.md``,
``scale.csv`` and ``scale.png`` (one panel per figure against N); ``--world-only`` writes
``scale_world.*`` so both can share a folder.

Radius rule: R = max(4 m, N * 6r / 2pi) with r = 0.25 m, i.e. neighbouring robots' centres
1.5 m apart along the circle: one robot diameter plus two diameters of free arc.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import os
import platform
import signal
import statistics
import sys
import threading
import time
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import psutil  # type: ignore[import-untyped]  # psutil ships no type stubs

from vtpc.protocol.ids import format_ids
from vtpc.tools import inproc
from vtpc.tools.plot import chart
from vtpc.tools.procs import Proc, free_port, script, signals_stop
from vtpc.world import generate
from vtpc.world.kinematics import wrap_angle
from vtpc.world.scenario import load, loads
from vtpc.world.scenario_types import Rect, Scenario, ScenarioFile
from vtpc.world.sim import DRIVING, REACHED, World

BODY = 0.25  # [m] robot radius the radius rule is written for (scenario default)
ARC_SPACING = 6 * BODY  # [m] centre to centre along the circle: 1 diameter + 2 of free arc
MIN_RADIUS = 4.0  # [m] smallest circle
SPEED = 0.5  # [m/s] max wheel speed of the generated swaps (as the paper's scenarios)
# Each goal is the antipode turned this far counter-clockwise about the centre: it breaks the
# mirror symmetry of the exact swap, in which a purely reactive pair met head-on has no side
# to choose and collides (every planner here does, at N = 2).
GOAL_TURN = 0.05  # [rad]
DEFAULT_N = (2, 8, 32, 64, 128, 256)
WORLD_ONLY_N = (100, 1000)  # added to the default list by --world-only
WORLD_ONLY_TIME = 30.0  # [s] sim time of a --world-only run unless --max-time
# clutter: rectangles on a jittered lattice; any two are >= ~1.5 m apart (3 diameters)
CLUTTER_PITCH = 4.5  # [m] lattice pitch
CLUTTER_JITTER = 0.8  # [m] +- per axis
CLUTTER_SIDE = (0.4, 1.0)  # [m] rectangle sides
CLUTTER_KEEP = 2.0  # [m] no rectangle centre within this of the circle (starts and goals)
MAX_PROCESSES = 64  # default: one process per robot up to this many robots ...
HOSTED_PROCESSES = 8  # ... beyond it the robots are shared out over this many processes
RSS_EVERY = 0.5  # [s] RSS sampling period
STANDIN_STOP = 0.6  # [m] stand-in controller: stop when a front sonar reads less
STANDIN_GAIN = 2.0  # [1/s] stand-in controller: turn rate per radian of heading error
FRONT_SONARS = (2, 3, 4, 5)  # P3-DX front ring, +-30 and +-10 degrees

HELP = "ticks/s, latency, step time, RSS and success of circle swaps against N robots"


# --- scenarios -----------------------------------------------------------------------------


def circle_radius(n: int) -> float:
    """[m] The radius rule: neighbours ``ARC_SPACING`` apart along the arc, at least 4 m."""
    return round(max(MIN_RADIUS, n * ARC_SPACING / (2 * math.pi)), 3)


def default_max_time(n: int) -> float:
    """[s] Four times the time to cross the diameter at full speed, plus 60 s: the crowd
    in the middle waits and backs off (agents/traffic.py) before it gets through."""
    return round(4 * 2 * circle_radius(n) / SPEED + 60.0, 1)


def clutter_rects(center: float, radius: float, seed: int) -> list[Rect]:
    """Rectangles on a jittered ``CLUTTER_PITCH`` lattice inside the circle (centres at least
    ``CLUTTER_KEEP`` in from it), sides in ``CLUTTER_SIDE``, any angle."""
    rng = np.random.default_rng(seed)
    k = int(radius / CLUTTER_PITCH) + 1
    g = np.arange(-k, k + 1) * CLUTTER_PITCH
    gx, gy = np.meshgrid(g, g)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    pts = pts + rng.uniform(-CLUTTER_JITTER, CLUTTER_JITTER, pts.shape)
    pts = pts[np.hypot(pts[:, 0], pts[:, 1]) < radius - CLUTTER_KEEP]
    sides = rng.uniform(*CLUTTER_SIDE, (pts.shape[0], 2))
    angles = rng.uniform(0.0, math.pi, pts.shape[0])
    return [
        Rect(
            center=(round(center + float(x), 6), round(center + float(y), 6)),
            size=(round(float(w), 6), round(float(h), 6)),
            angle=round(float(a), 6),
        )
        for (x, y), (w, h), a in zip(pts, sides, angles, strict=True)
    ]


def scale_scenario(
    n: int,
    *,
    cluttered: bool,
    max_time: float | None,
    seed: int = 1,
    traffic: bool = True,
    sonar_model: str | None = None,
) -> str:
    """TOML text of the N-robot circle swap (with clutter inside the circle if asked);
    ``traffic``: the robots run the fleet traffic rule (agents/traffic.py); ``sonar_model``:
    "cone" or "ray" (None: the scenario default, the cone)."""
    radius = circle_radius(n)
    name = f"scale{n}" + ("_clutter" if cluttered else "")
    sf: ScenarioFile = generate.circle(
        n,
        radius,
        name=name,
        max_wheel_speed=SPEED,
        seed=seed,
        max_time=max_time if max_time is not None else default_max_time(n),
        traffic=traffic,
    )
    if sonar_model is not None:
        robot = msgspec.structs.replace(sf.robot, sonar_model=sonar_model)
        sf = msgspec.structs.replace(sf, robot=robot)
    center = sf.bounds[2] / 2
    turned = []
    for r in sf.robots:
        gx, gy = r.goal[0] - center, r.goal[1] - center
        c, s = math.cos(GOAL_TURN), math.sin(GOAL_TURN)
        goal = (round(center + c * gx - s * gy, 6), round(center + s * gx + c * gy, 6))
        turned.append(msgspec.structs.replace(r, goal=goal))
    sf = msgspec.structs.replace(
        sf,
        robots=turned,
        description=sf.description + f"; goals turned {GOAL_TURN} rad from the antipodes",
    )
    if cluttered:
        sf = msgspec.structs.replace(
            sf,
            rects=clutter_rects(center, radius, seed),
            description=sf.description + f"; clutter: rectangles every {CLUTTER_PITCH} m",
        )
    return generate.dumps(sf)


# --- world only ----------------------------------------------------------------------------


def standin_commands(w: World, ranges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wheel speeds (N,) [m/s] that drive each robot straight at its goal at full speed,
    turning on the spot while it faces away, and zero when a front sonar reads less than
    ``STANDIN_STOP``. Not a planner: it only gives the world something to integrate."""
    to_goal = w.goals - w.poses[:, :2]
    err = wrap_angle(np.arctan2(to_goal[:, 1], to_goal[:, 0]) - w.poses[:, 2])
    v = w.vmax * np.clip(np.cos(err), 0.0, 1.0)
    omega = np.clip(STANDIN_GAIN * err, -2 * w.vmax / w.wheel_base, 2 * w.vmax / w.wheel_base)
    blocked = ranges[:, list(FRONT_SONARS)].min(axis=1) < STANDIN_STOP
    vr = np.where(blocked, 0.0, v + 0.5 * omega * w.wheel_base)
    vl = np.where(blocked, 0.0, v - 0.5 * omega * w.wheel_base)
    return vr, vl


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


# --- distributed ---------------------------------------------------------------------------


def default_hosts(n: int) -> int:
    """Robots per agent process when --hosts-per-process is not given."""
    return 1 if n <= MAX_PROCESSES else math.ceil(n / HOSTED_PROCESSES)


def _rss_mb(p: psutil.Process) -> float:
    try:
        return float(p.memory_info().rss) / 2**20
    except psutil.Error:
        return 0.0


def run_distributed(
    path: Path,
    out: Path,
    hosts_per_process: int,
    stop: threading.Event,
    planner: str | None = None,
) -> dict[str, Any]:
    """Run the scenario file through ``vtpc-world`` + agent processes in lockstep, sampling
    every process's RSS; returns the row of figures (metrics.json plus what is measured
    here). Every process started is ended on return."""
    from vtpc.tools.run import agent_groups, read_metrics

    sc = load(str(path))
    out.mkdir(parents=True, exist_ok=True)
    logs = out / "logs"
    logs.mkdir(exist_ok=True)
    ep = f"tcp/127.0.0.1:{free_port()}"
    groups = agent_groups([r.id for r in sc.robots], hosts_per_process)
    # every agent process imports numpy, scipy and zenoh before its token is up: on a small
    # machine N of them take a while
    agent_timeout = 60.0 + 3.0 * len(groups)
    planner_args = ["--planner", planner] if planner else []
    procs: list[Proc] = []
    peak: dict[int, float] = {}
    clock = _TickClock(out / "trajectory.jsonl")
    try:
        world = Proc(
            "world",
            [
                script("vtpc-world"),
                "--scenario",
                str(path.resolve()),
                "--listen",
                ep,
                "--record",
                str(out.resolve()),
                "--agent-timeout",
                str(agent_timeout),
                *planner_args,
            ],
            logs / "world.log",
        )
        procs.append(world)
        for name, g in groups:
            procs.append(
                Proc(
                    name,
                    [script("vtpc-agent"), "--id", format_ids(g), "--connect", ep],
                    logs / f"{name}.log",
                )
            )
        handles = {pr.pid: psutil.Process(pr.pid) for pr in procs}
        limit = agent_timeout + sc.max_time * 20 + 60
        t0 = time.monotonic()
        next_rss = t0
        while world.poll() is None:
            now = time.monotonic()
            if stop.is_set():
                world.signal(signal.SIGTERM)
                break
            if now - t0 > limit:
                raise RuntimeError(f"{sc.name}: the world did not finish within {limit:.0f} s")
            clock.poll()
            if now >= next_rss:
                for pid, h in handles.items():
                    peak[pid] = max(peak.get(pid, 0.0), _rss_mb(h))
                next_rss = now + RSS_EVERY
            time.sleep(0.01)
        code = world.wait(30)
        clock.poll()
    finally:
        clock.close()
        for pr in reversed(procs):
            pr.stop()
    return figures(sc, read_metrics(out, sc.name, code, logs), peak, procs, clock)


class _TickClock:
    """Wall-clock stamps of the ticks as ``trajectory.jsonl`` grows (one line per tick,
    flushed as it goes; line 0 is tick 0, written once every agent is up)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._f: Any = None
        self.stamps: list[float] = []  # [s] time.monotonic() when line k was first seen

    def poll(self) -> None:
        if self._f is None:
            if not self.path.exists():
                return
            self._f = self.path.open("rb")
        new = self._f.read().count(b"\n")
        self.stamps += [time.monotonic()] * new

    def close(self) -> None:
        if self._f is not None:
            self._f.close()

    def first_stop(self) -> int | None:
        """The first tick at which some robot no longer drives (reached, collided, lost)."""
        if not self.path.exists():
            return None
        with self.path.open("rb") as f:
            for k, line in enumerate(f):
                if any(s in line for s in _STOPPED):
                    return k
        return None


_STOPPED = (b'"status": "reached"', b'"status": "collided"', b'"status": "lost"')


def _rate(stamps: Sequence[float], ticks: int) -> float:
    """[1/s] ticks per second of wall time from tick 0 to tick ``ticks``."""
    if ticks < 1 or len(stamps) <= ticks:
        return 0.0
    return round(ticks / max(stamps[ticks] - stamps[0], 1e-9), 1)


def figures(
    sc: Scenario,
    metrics: dict[str, Any],
    peak: dict[int, float],
    procs: Sequence[Proc],
    clock: _TickClock,
) -> dict[str, Any]:
    """One table row from a run's metrics.json and what the launcher measured."""
    robots = metrics["robots"]
    ticks = int(metrics["ticks"])
    # lockstep wall time: from tick 0 (all agents up) to the last tick written
    stamps = clock.stamps
    wall = stamps[-1] - stamps[0] if len(stamps) > 1 else float(metrics["wall_time_s"])
    wall = max(wall, 1e-9)
    stop = clock.first_stop()
    driving = ticks if stop is None else min(stop, ticks)
    agents = [peak.get(pr.pid, 0.0) for pr in procs[1:]]
    p50s = [r["pulse_time_p50_ms"] for r in robots if r["planner_calls"]]
    p99s = [r["pulse_time_p99_ms"] for r in robots if r["planner_calls"]]
    reached = sum(bool(r["reached"]) for r in robots)
    return {
        "n": len(robots),
        "radius_m": circle_radius(len(robots)),
        "processes": len(procs) - 1,
        "ticks": ticks,
        "sim_s": round(ticks * sc.dt, 2),
        "lockstep_wall_s": round(wall, 2),
        "ticks_per_s": round(ticks / wall, 1),
        "driving_ticks": driving,
        "ticks_per_s_driving": _rate(stamps, driving),
        "sim_per_real": round(ticks * sc.dt / wall, 2),
        "step_ms_p50": metrics["world_step_ms"]["p50"],
        "step_ms_p99": metrics["world_step_ms"]["p99"],
        "latency_ms_p50": metrics["loop_latency_ms"]["p50"],
        "latency_ms_p99": metrics["loop_latency_ms"]["p99"],
        "pulse_ms_p50": round(statistics.median(p50s), 4) if p50s else 0.0,
        "pulse_ms_p99": round(max(p99s), 4) if p99s else 0.0,
        "rss_world_mb": round(peak.get(procs[0].pid, 0.0), 1),
        "rss_agent_mb": round(statistics.median(agents), 1) if agents else 0.0,
        "rss_agent_max_mb": round(max(agents), 1) if agents else 0.0,
        "reached": reached,
        "success": round(reached / len(robots), 3) if robots else 0.0,
        "collisions": int(metrics["collisions"]),
        "missed_ticks": sum(int(r["missed_ticks"]) for r in robots),
        "finish": metrics["finish_reason"],
    }


# --- tables --------------------------------------------------------------------------------

# (key, markdown title, digits); the CSV uses the keys
DIST_COLUMNS = (
    ("n", "N", 0),
    ("radius_m", "R [m]", 1),
    ("processes", "agent procs", 0),
    ("ticks", "ticks", 0),
    ("ticks_per_s", "ticks/s", 1),
    ("driving_ticks", "ticks all N drive", 0),
    ("ticks_per_s_driving", "ticks/s all N drive", 1),
    ("sim_per_real", "sim/real", 2),
    ("step_ms_p50", "step p50 [ms]", 3),
    ("step_ms_p99", "step p99 [ms]", 3),
    ("latency_ms_p50", "scan->cmd p50 [ms]", 3),
    ("latency_ms_p99", "scan->cmd p99 [ms]", 3),
    ("pulse_ms_p50", "pulse p50 [ms]", 4),
    ("pulse_ms_p99", "pulse p99 [ms]", 4),
    ("rss_world_mb", "RSS world [MB]", 1),
    ("rss_agent_mb", "RSS agent [MB]", 1),
    ("rss_agent_max_mb", "RSS agent max [MB]", 1),
    ("success", "success", 3),
    ("collisions", "collisions", 0),
    ("missed_ticks", "missed", 0),
    ("finish", "finish", 0),
)
INPROC_COLUMNS = (
    ("n", "N", 0),
    ("radius_m", "R [m]", 1),
    ("ticks", "ticks", 0),
    ("sim_time_s", "sim time [s]", 1),
    ("wall_s", "wall [s]", 1),
    ("path_m_mean", "mean path [m]", 2),
    ("min_clearance_m", "min clearance [m]", 3),
    ("success", "success", 3),
    ("collisions", "collisions", 0),
    ("finish", "finish", 0),
)
WORLD_COLUMNS = (
    ("n", "N", 0),
    ("radius_m", "R [m]", 1),
    ("segments", "segments", 0),
    ("ticks", "ticks", 0),
    ("world_ms_p50", "scans+step p50 [ms]", 3),
    ("world_ms_p99", "scans+step p99 [ms]", 3),
    ("world_cpu_ms_p50", "CPU p50 [ms]", 3),
    ("scans_ms_p50", "scans p50 [ms]", 3),
    ("scans_ms_p99", "scans p99 [ms]", 3),
    ("step_ms_p50", "step p50 [ms]", 3),
    ("step_ms_p99", "step p99 [ms]", 3),
    ("ticks_per_s", "ticks/s", 1),
    ("reached", "reached", 0),
    ("collided", "collided", 0),
)
# panels of the figure: (title, [(key, legend)])
DIST_PANELS = (
    ("ticks/s (lockstep)", [("ticks_per_s", "whole run"), ("ticks_per_s_driving", "all N drive")]),
    ("sim time / real time", [("sim_per_real", "ratio")]),
    ("world step [ms]", [("step_ms_p50", "p50"), ("step_ms_p99", "p99")]),
    ("loop latency scan->cmd [ms]", [("latency_ms_p50", "p50"), ("latency_ms_p99", "p99")]),
    ("pulse time [ms]", [("pulse_ms_p50", "p50"), ("pulse_ms_p99", "p99 worst robot")]),
    ("RSS [MB]", [("rss_world_mb", "world"), ("rss_agent_mb", "agent (median)")]),
    ("success rate", [("success", "reached / N")]),
    ("collisions", [("collisions", "robots")]),
)
INPROC_PANELS = (
    ("success rate", [("success", "reached / N")]),
    ("collisions", [("collisions", "robots")]),
    ("sim time to the end [s]", [("sim_time_s", "sim time")]),
    ("mean path [m]", [("path_m_mean", "mean path")]),
)
WORLD_PANELS = (
    (
        "scans + step [ms]",
        [("world_ms_p50", "p50"), ("world_ms_p99", "p99"), ("world_cpu_ms_p50", "CPU time p50")],
    ),
    ("scans [ms]", [("scans_ms_p50", "p50"), ("scans_ms_p99", "p99")]),
    ("step [ms]", [("step_ms_p50", "p50"), ("step_ms_p99", "p99")]),
    ("ticks/s", [("ticks_per_s", "ticks/s")]),
)

DIST_NOTES = """\
Columns: ticks/s and sim/real over the lockstep part of the run (tick 0, when every agent is
up, to the last tick); "all N drive": ticks/s from tick 0 to the first tick at which a robot
stopped (reached, collided or lost: from then on the world publishes fewer scans), over that
many ticks (stamped from trajectory.jsonl as it grows, 10 ms resolution); step = the world's
`World.step` (kinematics + clearance + movers, from metrics.json; the sonar cast happens
before the scans are published and is timed by `--world-only`); scan->cmd = scan published to
its command received by the world; pulse = the agent's planner + controller time per pulse
(median over robots of each robot's p50; p99 of the worst robot); RSS = peak resident set
sampled every 0.5 s (agent: median over agent processes, and the largest); success = robots
that reached their goal / N; missed = ticks a robot got no command within --step-timeout.
"""
INPROC_NOTES = """\
`--in-process`: `world.sim.World` and every robot's planner in one process (tools/inproc.py),
the same lockstep as a distributed run (so the same trajectories) without Zenoh or agent
processes: for success and collisions at N where 2 cores cannot host N agents quickly. Not a
measure of the runtime (the distributed table is).
"""
WORLD_NOTES = """\
The pure `world.sim.World`, no Zenoh: each tick `scans()` (16 sonars per robot against walls,
rectangles, circles and the other robots) then `step()` (kinematics, clearance and collision
check) with stand-in commands (drive straight at the goal at full speed, zero when a front
sonar reads < 0.6 m). Times per tick over the first --max-time seconds of the swap: wall
clock, and the CPU time of the benchmark process (what other load on the machine does not
inflate).
"""


# mode -> (columns, figure panels, notes, file stem)
MODES: dict[str, tuple[Any, Any, str, str]] = {
    "distributed": (DIST_COLUMNS, DIST_PANELS, DIST_NOTES, "scale"),
    "world": (WORLD_COLUMNS, WORLD_PANELS, WORLD_NOTES, "scale_world"),
    "inproc": (INPROC_COLUMNS, INPROC_PANELS, INPROC_NOTES, "scale_inproc"),
}


def _fmt(v: Any, digits: int) -> str:
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def markdown(rows: Sequence[dict[str, Any]], columns: Sequence[tuple[str, str, int]]) -> str:
    head = "| " + " | ".join(t for _, t, _ in columns) + " |"
    rule = "|" + "|".join("---" if k == "finish" else "---:" for k, _, _ in columns) + "|"
    body = ["| " + " | ".join(_fmt(r.get(k, ""), d) for k, _, d in columns) + " |" for r in rows]
    return "\n".join([head, rule, *body]) + "\n"


def to_csv(rows: Sequence[dict[str, Any]], columns: Sequence[tuple[str, str, int]]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(
        buf, fieldnames=[k for k, _, _ in columns], lineterminator="\n", extrasaction="ignore"
    )
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


# --- command -------------------------------------------------------------------------------


def _n_list(text: str) -> list[int]:
    try:
        ns = sorted({int(x) for x in text.split(",") if x.strip()})
    except ValueError:
        raise argparse.ArgumentTypeError(f"--n {text!r}: expected a comma list of counts") from None
    if not ns or ns[0] < 1:
        raise argparse.ArgumentTypeError(f"--n {text!r}: counts must be >= 1")
    return ns


def configure(p: argparse.ArgumentParser) -> None:
    """The arguments of ``vtpc-bench scale``."""
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="scenarios, run folders, scale.md/.csv/.png (scale_world.* with --world-only, "
        "scale_inproc.* with --in-process)",
    )
    p.add_argument(
        "--n",
        type=_n_list,
        metavar="N,N,...",
        help=f"robot counts (default {','.join(map(str, DEFAULT_N))}; with "
        f"--world-only also {','.join(map(str, WORLD_ONLY_N))})",
    )
    p.add_argument(
        "--world-only",
        action="store_true",
        help="time the pure World with stand-in commands, no Zenoh",
    )
    p.add_argument(
        "--in-process",
        action="store_true",
        help="world and planners in one process, no Zenoh (tools/inproc.py): success and "
        "collisions only, for large N",
    )
    p.add_argument(
        "--cluttered",
        action="store_true",
        help=f"rectangles every {CLUTTER_PITCH} m inside the circle",
    )
    p.add_argument(
        "--hosts-per-process",
        type=int,
        metavar="K",
        help=f"robots per agent process (default: 1 up to N = {MAX_PROCESSES}, "
        f"beyond that N / {HOSTED_PROCESSES})",
    )
    p.add_argument(
        "--max-time",
        type=float,
        metavar="S",
        help="sim-time limit per run [s] (default: 8R / v + 60 s; --world-only "
        f"{WORLD_ONLY_TIME:g} s)",
    )
    p.add_argument("--planner", help="planner for every robot (default: the scenario's, vtpc)")
    p.add_argument("--seed", type=int, default=1, help="clutter seed (default 1)")
    p.add_argument(
        "--sonar-model",
        choices=("cone", "ray"),
        help="the robots' sonar model (default: the scenario default, cone)",
    )


def register(subparsers: Any) -> None:
    """Add ``scale`` to an argparse subparsers object."""
    p = subparsers.add_parser("scale", help=HELP, description=HELP)
    configure(p)
    p.set_defaults(func=cmd_scale)


def cmd_scale(args: argparse.Namespace) -> int:
    if args.hosts_per_process is not None and args.hosts_per_process < 1:
        print("vtpc-bench scale: --hosts-per-process must be >= 1", file=sys.stderr)
        return 2
    if args.max_time is not None and not args.max_time > 0:
        print("vtpc-bench scale: --max-time must be > 0", file=sys.stderr)
        return 2
    if args.world_only and args.in_process:
        print("vtpc-bench scale: --world-only and --in-process exclude each other", file=sys.stderr)
        return 2
    with signals_stop() as stop:
        return _scale(args, stop)


def _scale(args: argparse.Namespace, stop: threading.Event) -> int:
    out: Path = args.out
    (out / "scenarios").mkdir(parents=True, exist_ok=True)
    world_only_mode = bool(args.world_only)
    ns = (
        list(args.n)
        if args.n
        else sorted(set(DEFAULT_N) | (set(WORLD_ONLY_N) if world_only_mode else set()))
    )
    rows: list[dict[str, Any]] = []
    mode = "world" if world_only_mode else ("inproc" if args.in_process else "distributed")
    columns = MODES[mode][0]
    max_time = (
        args.max_time
        if args.max_time is not None
        else (WORLD_ONLY_TIME if world_only_mode else None)
    )
    ok = True
    for n in ns:
        if stop.is_set():
            print("vtpc-bench scale: interrupted", file=sys.stderr)
            return 130
        text = scale_scenario(
            n,
            cluttered=args.cluttered,
            max_time=max_time,
            seed=args.seed,
            sonar_model=args.sonar_model,
        )
        sc, path = load_text(text, out / "scenarios")
        t0 = time.monotonic()
        if world_only_mode:
            row = world_only(sc, sc.max_time)
        elif args.in_process:
            row = {**inproc.run(sc, args.planner, stop), "radius_m": circle_radius(n)}
            ok &= row["collisions"] == 0 and row["success"] == 1.0
        else:
            k = args.hosts_per_process or default_hosts(n)
            try:
                row = run_distributed(path, out / "runs" / sc.name, k, stop, args.planner)
            except RuntimeError as e:
                print(f"vtpc-bench scale: N={n}: {e}", file=sys.stderr)
                ok = False
                continue
            ok &= row["collisions"] == 0 and row["success"] == 1.0
        rows.append(row)
        print(
            f"scale: N={n} ({time.monotonic() - t0:.1f} s): "
            + ", ".join(f"{t} {_fmt(row.get(key, ''), dg)}" for key, t, dg in columns[1:]),
            file=sys.stderr,
            flush=True,
        )
    stem = MODES[mode][3]
    write_report(out, stem, rows, args, mode)
    print(markdown(rows, columns), end="")
    print(
        f"wrote {out / (stem + '.md')}, {out / (stem + '.csv')}, {out / (stem + '.png')}",
        file=sys.stderr,
    )
    return 0 if ok else 1


def load_text(text: str, folder: Path) -> tuple[Scenario, Path]:
    """Load the scenario TOML and write it into ``folder`` as NAME.toml; both."""
    sc = loads(text, "<vtpc-bench scale>")
    path = folder / f"{sc.name}.toml"
    path.write_text(text)
    return sc, path


def write_report(
    out: Path,
    stem: str,
    rows: Sequence[dict[str, Any]],
    args: argparse.Namespace,
    mode: str,
) -> None:
    columns, panels, notes, _ = MODES[mode]
    cmd = "vtpc-bench scale " + " ".join(_argv(args))
    variant = "cluttered" if args.cluttered else "open"
    label = {"world": "world only", "inproc": "in process"}.get(mode, mode)
    title = f"vtpc-bench scale ({label}, {variant})"
    head = (
        f"# {title}\n\n`{cmd}`\n\n"
        f"{datetime.now():%Y-%m-%d %H:%M}, {platform.node()}: {os.cpu_count()} CPUs, "
        f"load average {', '.join(f'{x:.1f}' for x in os.getloadavg())} at the end, "
        f"Python {platform.python_version()}, numpy {np.__version__}.\n\n"
        "Antipodal circle swaps; radius rule R = max(4 m, N * 1.5 m / 2pi): neighbours' centres "
        "1.5 m apart along the circle (one robot diameter plus two diameters of free arc); "
        f"max wheel speed {SPEED} m/s, dt 0.05 s.\n\n"
    )
    (out / f"{stem}.md").write_text(head + markdown(rows, columns) + "\n" + notes)
    (out / f"{stem}.csv").write_text(to_csv(rows, columns))
    chart(rows, panels, out / f"{stem}.png", title)


def _argv(args: argparse.Namespace) -> list[str]:
    parts = ["--out", str(args.out)]
    if args.n:
        parts += ["--n", ",".join(map(str, args.n))]
    if args.world_only:
        parts.append("--world-only")
    if args.in_process:
        parts.append("--in-process")
    if args.cluttered:
        parts.append("--cluttered")
    if args.hosts_per_process is not None:
        parts += ["--hosts-per-process", str(args.hosts_per_process)]
    if args.max_time is not None:
        parts += ["--max-time", f"{args.max_time:g}"]
    if args.planner:
        parts += ["--planner", args.planner]
    if args.seed != 1:
        parts += ["--seed", str(args.seed)]
    if args.sonar_model:
        parts += ["--sonar-model", args.sonar_model]
    return parts
