"""The tables of ``vtpc-bench scale``, one per mode: its columns (markdown and CSV), the
panels of its figure (``viz.charts.chart``), the notes under it and its files' stem.

- ``distributed``: the runtime, one ``vtpc-world`` and agent processes over Zenoh;
- ``world``: ``--world-only``, the pure ``World`` under the stand-in controller;
- ``inproc``: ``--in-process``, world and planners in one process (``launch/inproc.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

from vtpc.tools.bench.report import Column

Panels = tuple[tuple[str, list[tuple[str, str]]], ...]  # (title, [(key, legend)]) per panel

DIST_COLUMNS = (
    Column("n", "N", 0),
    Column("radius_m", "R [m]", 1),
    Column("processes", "agent procs", 0),
    Column("ticks", "ticks", 0),
    Column("ticks_per_s", "ticks/s", 1),
    Column("driving_ticks", "ticks all N drive", 0),
    Column("ticks_per_s_driving", "ticks/s all N drive", 1),
    Column("sim_per_real", "sim/real", 2),
    Column("step_ms_p50", "step p50 [ms]", 3),
    Column("step_ms_p99", "step p99 [ms]", 3),
    Column("latency_ms_p50", "scan->cmd p50 [ms]", 3),
    Column("latency_ms_p99", "scan->cmd p99 [ms]", 3),
    Column("pulse_ms_p50", "pulse p50 [ms]", 4),
    Column("pulse_ms_p99", "pulse p99 [ms]", 4),
    Column("rss_world_mb", "RSS world [MB]", 1),
    Column("rss_agent_mb", "RSS agent [MB]", 1),
    Column("rss_agent_max_mb", "RSS agent max [MB]", 1),
    Column("success", "success", 3),
    Column("collisions", "collisions", 0),
    Column("missed_ticks", "missed", 0),
    Column("finish", "finish", 0, left=True),
)
INPROC_COLUMNS = (
    Column("n", "N", 0),
    Column("radius_m", "R [m]", 1),
    Column("ticks", "ticks", 0),
    Column("sim_time_s", "sim time [s]", 1),
    Column("wall_s", "wall [s]", 1),
    Column("path_m_mean", "mean path [m]", 2),
    Column("min_clearance_m", "min clearance [m]", 3),
    Column("success", "success", 3),
    Column("collisions", "collisions", 0),
    Column("finish", "finish", 0, left=True),
)
WORLD_COLUMNS = (
    Column("n", "N", 0),
    Column("radius_m", "R [m]", 1),
    Column("segments", "segments", 0),
    Column("ticks", "ticks", 0),
    Column("world_ms_p50", "scans+step p50 [ms]", 3),
    Column("world_ms_p99", "scans+step p99 [ms]", 3),
    Column("world_cpu_ms_p50", "CPU p50 [ms]", 3),
    Column("scans_ms_p50", "scans p50 [ms]", 3),
    Column("scans_ms_p99", "scans p99 [ms]", 3),
    Column("step_ms_p50", "step p50 [ms]", 3),
    Column("step_ms_p99", "step p99 [ms]", 3),
    Column("ticks_per_s", "ticks/s", 1),
    Column("reached", "reached", 0),
    Column("collided", "collided", 0),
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
`--in-process`: `world.sim.World` and every robot's planner in one process (tools/launch/inproc.py),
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


@dataclass(frozen=True)
class Table:
    columns: tuple[Column, ...]
    panels: Panels
    notes: str
    stem: str  # STEM.md, STEM.csv, STEM.png
    label: str  # in the title: "vtpc-bench scale (LABEL, open)"


MODES = {
    "distributed": Table(DIST_COLUMNS, DIST_PANELS, DIST_NOTES, "scale", "distributed"),
    "world": Table(WORLD_COLUMNS, WORLD_PANELS, WORLD_NOTES, "scale_world", "world only"),
    "inproc": Table(INPROC_COLUMNS, INPROC_PANELS, INPROC_NOTES, "scale_inproc", "in process"),
}
