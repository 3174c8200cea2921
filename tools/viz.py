"""``vtpc-viz --world W``: the Rerun bridge — the whole system, live.

A plain Zenoh subscriber to one world's ``state``, ``events`` and every ``robot/*/trace``;
the lockstep world does not know it exists and never waits for it (DESIGN.md, "Clocks").
Zenoh callbacks only enqueue bytes; the main loop decodes, groups by tick and logs.
The static map comes from the world's ``srv/scenario`` query (never ``srv/task/K``: that
one is an agent's).

Entity paths (everything under ``world`` is in the paper's frame, metres, y up):

    world                          static Transform3D scale (1, -1, 1): Rerun's 2D views are
                                   y-down, so the map is mirrored once, at its root; the data
                                   below keeps the world's own coordinates
    world/map/bounds               LineStrips2D, the boundary wall
    world/map/obstacles            LineStrips2D, rectangles and thick wall pieces (closed)
                                   and zero-thickness wall segments
    world/map/circles              Points2D, static circles (filled discs)
    world/robots/start|goal        Points2D, static
    world/robots/body              Points2D, one disc per robot (radius = robot radius)
    world/robots/heading           Arrows2D, centre -> rim along theta
    world/robots/trail             LineStrips2D, this tick's segment per robot; the blueprint
                                   shows it over all time up to the cursor (a path)
    world/robots/beams             LineStrips2D, N x 16 sonar beams (to the echo, or full range)
    world/robots/echoes            Points2D, every echo point (grey)
    world/robots/relevant          Points2D, the relevant ones: inside both circles (red)
    world/robots/perception_circle Ellipses2D, radius = PlanTrace.perception_radius
    world/robots/target_circle     Ellipses2D, centre = (robot + goal) / 2, radius = half
                                   their distance (the paper's variable target circle)
    world/robots/forces/attractive|repulsive|total   Arrows2D (green, red, blue)
    world/robots/waypoint          Points2D
    world/movers, world/movers/trail                 as body / trail
    events                         TextLog: started, reached, collided, agent lost/joined,
                                   finished
    plots/wheel_speed              Scalars [m/s], "robot K right" and "robot K left" (the
                                   commanded speeds; zero once a robot stops driving)
    plots/dist_to_goal             Scalars [m], ground truth from WorldState
    plots/clearance                Scalars [m], ground truth: the world's own
                                   ``shapes.clearance`` on the WorldState poses, the scenario's
                                   map and radii (metrics.json's min_clearance_m is its minimum)
    plots/pulse_ms                 Scalars [ms], the agent's compute_s (a gap: no pulse)

Per-robot series are one instance each of a single batch, named "robot K" (SeriesLines).

Choices made here:
- Batched: one ``rr.log`` per entity kind per tick for all robots, never per robot.
- Grouping: state k (poses after step k) and trace k (planned from scan k, taken at that
  same pose) describe one instant, but trace k leaves the agent after state k. A state is
  held until every robot driving in it has its trace, or the next state or ``Finished``
  arrives; a driving robot whose trace is missing shows its latest older one.
- Force arrows: eqs. (7)-(8) mix units (Fa in metres, Fr in 1/m^2) and Fr grows without
  bound near an echo, so arrows keep the exact direction and are drawn
  ``1.5 m * |F| / (1 + |F|)`` long (monotone in |F|, never longer than 1.5 m).
- Time: timelines ``tick`` (sequence) and ``sim_time`` (duration) from the messages; the
  SDK's wall-clock ``log_time`` and ``log_tick`` timelines are turned off.
"""

from __future__ import annotations

import argparse
import colorsys
import functools
import logging
import os
import queue
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from protocol import keys
from protocol import messages as m
from protocol.zenoh_cfg import add_zenoh_args, config_from_args, open_session, stop_on_signals
from world.scenario import Scenario

log = logging.getLogger("vtpc.viz")

APP_ID = "vtpc"  # Rerun application id (no dots)
READY = "vtpc-viz: ready"  # the line vtpc-run waits for
ARROW_MAX = 1.5  # [m] longest force arrow
FLUSH_TIMEOUT = 1.0  # [s] bound on flushing the sinks at exit
SHUTDOWN_TIMEOUT = 1.3  # [s] bound on flushing and closing them (exit within 2 s of a signal)
SHUTDOWN_FINISHED = 8.0  # [s] the same after Finished: time for a stuck viewer's 5 s wait
FINISH_GRACE = 2.0  # [s] after Finished, wait this long past the last message for state N
HOLD_MAX = 0.5  # [s] longest a state waits for its traces (e.g. agents run --no-trace)
FloatArray = np.ndarray


# --- pure helpers ------------------------------------------------------------------------


def arrow_vectors(forces: FloatArray) -> FloatArray:
    """(T, 2) drawable arrows for forces (T, 2): same direction, length 1.5 m·|F|/(1+|F|)."""
    f = np.asarray(forces, dtype=np.float64).reshape(-1, 2)
    mag = np.hypot(f[:, 0], f[:, 1])
    scale = np.divide(ARROW_MAX, 1.0 + mag, out=np.zeros_like(mag), where=mag > 0)
    out: FloatArray = f * scale[:, None]
    return out


def beam_segments(
    poses: FloatArray,
    echoes: Sequence[FloatArray],
    sonar_poses: FloatArray,
    max_range: FloatArray,
) -> tuple[FloatArray, np.ndarray]:
    """Every sonar beam of T robots as a segment, and which beams returned an echo.

    poses: (T, 3) x y theta; echoes: T arrays (E_i, 2) of world-frame echo points (a
    PlanTrace carries the points, not the ranges); sonar_poses: (S, 3) body frame;
    max_range: (T,) [m]. Each echo is matched to the beam it lies on (smallest
    perpendicular offset, ahead of the sensor). Returns (T, S, 2, 2) segments [m] and
    (T, S) bool.
    """
    from world.sonar import sensor_rays

    origins, dirs = sensor_rays(poses, sonar_poses)  # (T, S, 2) each
    t, s = origins.shape[:2]
    rng = np.broadcast_to(np.asarray(max_range, dtype=np.float64).reshape(-1, 1), (t, s)).copy()
    hit = np.zeros((t, s), dtype=bool)
    e_max = max((len(e) for e in echoes), default=0)
    if e_max and t:
        pts = np.full((t, e_max, 2), np.nan)
        for i, e in enumerate(echoes):
            pts[i, : len(e)] = e
        rel = pts[:, :, None, :] - origins[:, None, :, :]  # (T, E, S, 2)
        along = np.einsum("tesk,tsk->tes", rel, dirs)
        perp = np.abs(rel[..., 0] * dirs[:, None, :, 1] - rel[..., 1] * dirs[:, None, :, 0])
        perp = np.where((along > 0) & np.isfinite(perp), perp, np.inf)
        beam = np.argmin(perp, axis=2)  # (T, E)
        ok = np.isfinite(np.min(perp, axis=2))
        ti, ei = np.nonzero(ok)
        si = beam[ti, ei]
        rng[ti, si] = along[ti, ei, si]
        hit[ti, si] = True
    ends = origins + dirs * rng[..., None]
    return np.stack([origins, ends], axis=2), hit


@functools.cache
def _strip_type() -> Any:
    import rerun as rr

    return rr.components.LineStrip2DBatch([[[0.0, 0.0], [1.0, 1.0]]]).as_arrow_array().type


def segments_arrow(segs: FloatArray) -> Any:
    """(M, 2, 2) segments [m] as the Arrow array of M two-point LineStrip2D components.

    Rerun's own conversion walks the strips in Python (about 0.5 µs each, 1024 beams at 64
    robots); this builds the same array with numpy offsets. The type comes from Rerun itself.
    """
    import pyarrow as pa  # type: ignore[import-untyped]  # pyarrow ships no type hints

    typ = _strip_type()
    flat = pa.array(np.ascontiguousarray(segs, dtype=np.float32).reshape(-1))
    inner = pa.FixedSizeListArray.from_arrays(flat, type=typ.value_type)
    offsets = pa.array(np.arange(0, 2 * len(segs) + 1, 2, dtype=np.int32))
    return pa.ListArray.from_arrays(offsets, inner, type=typ)


def palette(n: int) -> np.ndarray:
    """(n, 3) uint8 colours: the first eight as tools/plot.py's paths.png, then golden-ratio
    hues."""
    from tools.plot import ROBOT_COLOURS

    out = [ROBOT_COLOURS[i] if i < len(ROBOT_COLOURS) else None for i in range(n)]
    for i in range(len(ROBOT_COLOURS), n):
        r, g, b = colorsys.hsv_to_rgb((i * 0.618034) % 1.0, 0.75, 0.85)
        out[i] = (int(255 * r), int(255 * g), int(255 * b))
    return np.array(out, dtype=np.uint8).reshape(n, 3)


# --- tick grouping (no I/O) --------------------------------------------------------------


Ready = tuple[m.WorldState, dict[int, m.PlanTrace]]


class TickGrouper:
    """Pairs each WorldState with the PlanTraces of the same tick (see the module doc).

    At most one state is held. ``add_*`` return the ticks that became ready, oldest first.
    Stale or duplicate states (tick not after the last released one) are dropped.
    """

    def __init__(self) -> None:
        self.pending: m.WorldState | None = None
        self.held_since = 0.0  # [s] monotonic, when ``pending`` started waiting
        self.traces: dict[int, dict[int, m.PlanTrace]] = {}  # tick -> robot id -> trace
        self.latest: dict[int, m.PlanTrace] = {}  # robot id -> newest trace released
        self.last_tick = -1  # last released tick

    def add_state(self, ws: m.WorldState, now: float = 0.0) -> list[Ready]:
        floor = self.pending.tick if self.pending is not None else self.last_tick
        if ws.tick <= floor:
            return []
        out = [self._release()] if self.pending is not None else []
        self.pending, self.held_since = ws, now
        if self._complete():
            out.append(self._release())
        return out

    def add_trace(self, robot: int, tr: m.PlanTrace) -> list[Ready]:
        if tr.tick <= self.last_tick:
            old = self.latest.get(robot)
            if old is None or tr.tick > old.tick:
                self.latest[robot] = tr
            return []
        self.traces.setdefault(tr.tick, {})[robot] = tr
        if len(self.traces) > 32:  # ticks no state claims (a peer far ahead): bounded
            del self.traces[min(self.traces)]
        if self.pending is not None and tr.tick == self.pending.tick and self._complete():
            return [self._release()]
        return []

    def flush(self) -> list[Ready]:
        """Release the held state with whatever traces it has (Finished, or held too long)."""
        return [self._release()] if self.pending is not None else []

    def _complete(self) -> bool:
        assert self.pending is not None
        got = self.traces.get(self.pending.tick, {})
        return all(r.id in got for r in self.pending.robots if r.status == "driving")

    def _release(self) -> Ready:
        ws = self.pending
        assert ws is not None
        self.pending = None
        got = self.traces.pop(ws.tick, {})
        for k in [k for k in self.traces if k < ws.tick]:
            for rid, tr in self.traces.pop(k).items():
                old = self.latest.get(rid)
                if old is None or tr.tick > old.tick:
                    self.latest[rid] = tr
        chosen: dict[int, m.PlanTrace] = {}
        for r in ws.robots:
            if r.status != "driving":
                continue
            found = got.get(r.id) or self.latest.get(r.id)
            if found is not None:
                chosen[r.id] = found
                self.latest[r.id] = found
        self.last_tick = ws.tick
        return ws, chosen


# --- the scene and the painter -----------------------------------------------------------


@dataclass(frozen=True, eq=False)  # arrays inside: identity, not ==
class Scene:
    """What the bridge knows from the world's scenario and task answers."""

    name: str
    world: str
    ids: list[int]  # scenario order
    index: dict[int, int]
    radii: FloatArray  # (N,) [m]
    goals: FloatArray  # (N, 2) [m]
    starts: FloatArray  # (N, 3)
    sonar_range: FloatArray  # (N,) [m]
    sonar_poses: FloatArray  # (S, 3) body frame
    mover_radii: FloatArray  # (K,) [m]
    static_map: Any  # world.shapes.StaticMap
    thin_walls: list[FloatArray]  # (P, 2) polylines of zero-thickness walls
    bounds: tuple[float, float, float, float]
    colours: np.ndarray  # (N, 3) uint8

    @property
    def n(self) -> int:
        return len(self.ids)


def make_scene(sc: Scenario, world: str, sonar_poses: Any) -> Scene:
    """Scene from the scenario the world serves; ``sonar_poses`` (S, 3) body frame."""
    from world import shapes

    smap = shapes.build_static_map(
        sc.bounds,
        [(r.center, r.size, r.angle) for r in sc.rects],
        [(w.points, w.thickness) for w in sc.walls],
        [(c.center, c.radius) for c in sc.circles],
    )
    ids = [r.id for r in sc.robots]
    return Scene(
        name=sc.name,
        world=world,
        ids=ids,
        index={rid: i for i, rid in enumerate(ids)},
        radii=np.array([r.radius for r in sc.robots], dtype=float),
        goals=np.array([r.goal for r in sc.robots], dtype=float).reshape(-1, 2),
        starts=np.array([r.start for r in sc.robots], dtype=float).reshape(-1, 3),
        sonar_range=np.array([r.sonar_range for r in sc.robots], dtype=float),
        sonar_poses=np.asarray(sonar_poses, dtype=float).reshape(-1, 3),
        mover_radii=np.array([mv.radius for mv in sc.movers], dtype=float),
        static_map=smap,
        thin_walls=[np.array(w.points, dtype=float) for w in sc.walls if w.thickness <= 0],
        bounds=sc.bounds,
        colours=palette(len(ids)),
    )


GREY, RED, GREEN, ORANGE, BLACK, DARK = (
    (150, 150, 150),
    (220, 0, 0),
    (0, 190, 0),
    (255, 140, 0),
    (0, 0, 0),
    (60, 60, 60),
)
BEAM, PERCEPTION, TARGET, WAYPOINT = (
    (235, 120, 0, 130),
    (90, 160, 255),
    (150, 90, 255),
    (255, 0, 200),
)
FORCES = (("attractive", GREEN), ("repulsive", RED), ("total", (0, 0, 255)))


def _closed(polys: FloatArray) -> FloatArray:
    """(P, V, 2) polygons -> (P, V + 1, 2) closed strips."""
    return np.concatenate([polys, polys[:, :1]], axis=1)


class Painter:
    """Turns one scene's messages into Rerun log calls on ``rec`` (main loop only).

    Whatever does not change (radii, colours, draw order, labels, series names) is logged
    once, static; a tick then sends only what moved — about 17 ``rr.log`` calls per tick,
    each carrying every robot.
    """

    def __init__(self, rec: Any, scene: Scene) -> None:
        self.rec = rec
        self.sc = scene
        self.pose = scene.starts.copy()  # (N, 3) last logged poses
        self.movers = np.zeros((0, 2))  # (K, 2) last logged mover positions
        self.wheels = np.zeros((scene.n, 2))  # last commanded right, left [m/s]
        self.body_colours: np.ndarray | None = None
        self.ticks = 0
        self.last_tick: int | None = None
        self.cost_s: list[float] = []  # [s] wall time of each tick's logging
        self.cpu_s: list[float] = []  # [s] this thread's CPU time for it

    def static(self) -> None:
        import rerun as rr

        rec, sc = self.rec, self.sc

        def style(path: str, arch: Any) -> None:
            rec.log(path, arch, static=True)

        style("world", rr.Transform3D(scale=[1.0, -1.0, 1.0]))
        x0, y0, x1, y1 = sc.bounds
        box = np.array([[[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]])
        style("world/map/bounds", rr.LineStrips2D(box, radii=0.05, colors=BLACK))
        smap = sc.static_map
        strips = [*(_closed(smap.polygons) if len(smap.polygons) else []), *sc.thin_walls]
        style("world/map/obstacles", rr.LineStrips2D(strips, radii=0.06, colors=BLACK))
        circ = smap.circles
        style("world/map/circles", rr.Points2D(circ[:, :2], radii=circ[:, 2], colors=DARK))
        labels = [f"R{i}" for i in sc.ids] if sc.n <= 16 else None
        style(
            "world/robots/start",
            rr.Points2D(sc.starts[:, :2], radii=0.12, colors=ORANGE, draw_order=5.0),
        )
        style(
            "world/robots/goal",
            rr.Points2D(sc.goals, radii=0.15, colors=GREEN, labels=labels, draw_order=5.0),
        )
        P, A, L, E = rr.Points2D, rr.Arrows2D, rr.LineStrips2D, rr.Ellipses2D
        style("world/robots/body", P.from_fields(radii=sc.radii, labels=labels, draw_order=20.0))
        style("world/robots/heading", A.from_fields(colors=BLACK, radii=0.02, draw_order=21.0))
        style("world/robots/trail", L.from_fields(colors=sc.colours, radii=0.03, draw_order=4.0))
        style("world/robots/beams", L.from_fields(colors=BEAM, radii=0.008, draw_order=8.0))
        style("world/robots/echoes", P.from_fields(colors=GREY, radii=0.05, draw_order=24.0))
        style("world/robots/relevant", P.from_fields(colors=RED, radii=0.09, draw_order=25.0))
        style(
            "world/robots/perception_circle",
            E.from_fields(colors=PERCEPTION, line_radii=0.015, draw_order=9.0),
        )
        style(
            "world/robots/target_circle",
            E.from_fields(colors=TARGET, line_radii=0.015, draw_order=9.0),
        )
        for name, col in FORCES:
            style(
                f"world/robots/forces/{name}",
                A.from_fields(colors=col, radii=0.025, draw_order=30.0),
            )
        style("world/robots/waypoint", P.from_fields(colors=WAYPOINT, radii=0.07, draw_order=31.0))
        style("world/movers", P.from_fields(colors=RED, radii=sc.mover_radii, draw_order=15.0))
        style("world/movers/trail", L.from_fields(colors=RED, radii=0.02, draw_order=4.0))
        names = [f"robot {i}" for i in sc.ids]
        both = np.stack([sc.colours, (0.55 * sc.colours).astype(np.uint8)], axis=1).reshape(-1, 3)
        style(
            "plots/wheel_speed",
            rr.SeriesLines(
                names=[f"{n} {w}" for n in names for w in ("right", "left")], colors=both
            ),
        )
        for path in ("plots/dist_to_goal", "plots/clearance", "plots/pulse_ms"):
            style(path, rr.SeriesLines(names=names, colors=sc.colours))

    def event(self, ev: m.Event) -> None:
        import rerun as rr

        level, text = "INFO", ""
        match ev:
            case m.Started(robots=robots):
                text = f"started: robots {','.join(map(str, robots))}"
            case m.Reached(robot=rid):
                text = f"robot {rid} reached its goal"
            case m.Collided(robot=rid, with_=what):
                level, text = "WARN", f"robot {rid} collided with {what or 'something'}"
            case m.AgentLost(robot=rid):
                level, text = "WARN", f"agent {rid} lost: its robot stops"
            case m.AgentJoined(robot=rid):
                text = f"agent {rid} joined"
            case m.Finished(all_reached=ok, reason=reason):
                text = f"finished ({reason}): {'all reached' if ok else 'NOT all reached'}"
        self.rec.set_time("tick", sequence=ev.tick)
        self.rec.set_time("sim_time", duration=ev.t)
        self.rec.log("events", rr.TextLog(f"t={ev.t:.2f} s: {text}", level=level))

    def tick(self, ws: m.WorldState, traces: dict[int, m.PlanTrace]) -> None:
        """Log one tick: the ground truth of ``ws`` and the plans in ``traces`` (robot id ->
        trace), then the time series."""
        t0, c0 = time.perf_counter(), time.thread_time()
        self.rec.set_time("tick", sequence=ws.tick)
        self.rec.set_time("sim_time", duration=ws.t)
        driving, movers = self._truth(ws)
        rows = [(self.sc.index[rid], tr) for rid, tr in traces.items() if rid in self.sc.index]
        self._plans(rows)
        self._series(driving, movers, rows)
        self.ticks += 1
        self.last_tick = ws.tick
        self.cost_s.append(time.perf_counter() - t0)
        self.cpu_s.append(time.thread_time() - c0)

    def _truth(self, ws: m.WorldState) -> tuple[np.ndarray, FloatArray]:
        """Bodies, headings, trails, movers. Returns (driving (N,) bool, movers (K, 3) x y r)."""
        import rerun as rr

        rec, sc = self.rec, self.sc
        prev = self.pose[:, :2].copy()
        colours = sc.colours.copy()
        driving = np.zeros(sc.n, dtype=bool)
        for r in ws.robots:
            i = sc.index.get(r.id)
            if i is None:
                continue
            self.pose[i] = r.pose
            driving[i] = r.status == "driving"
            if r.status == "collided":
                colours[i] = RED
        pos, th = self.pose[:, :2], self.pose[:, 2]
        body = rr.Points2D(pos)
        if self.body_colours is None or not np.array_equal(colours, self.body_colours):
            body = rr.Points2D(pos, colors=colours)  # only when a status colour changes
            self.body_colours = colours
        rec.log("world/robots/body", body)
        heading = sc.radii[:, None] * np.column_stack([np.cos(th), np.sin(th)])
        rec.log("world/robots/heading", rr.Arrows2D(origins=pos, vectors=heading))
        # every robot's segment, zero-length when it stood still: colours stay static
        rec.log("world/robots/trail", rr.LineStrips2D(segments_arrow(np.stack([prev, pos], 1))))
        mov = np.asarray(ws.movers, dtype=float).reshape(-1, 2)
        if len(mov):
            rec.log("world/movers", rr.Points2D(mov))
            if len(self.movers) == len(mov):
                trail = segments_arrow(np.stack([self.movers, mov], 1))
                rec.log("world/movers/trail", rr.LineStrips2D(trail))
        self.movers = mov
        radii = (
            np.resize(sc.mover_radii, len(mov)) if len(sc.mover_radii) else np.full(len(mov), 0.3)
        )
        return driving, np.column_stack([mov, radii])

    def _plans(self, rows: list[tuple[int, m.PlanTrace]]) -> None:
        """What each planner saw and decided: beams, echoes, circles, forces, way-points.
        ``rows``: (robot index, trace)."""
        import rerun as rr

        rec, sc = self.rec, self.sc
        idx = np.array([i for i, _ in rows], dtype=int)
        tp = np.array([tr.pose for _, tr in rows], dtype=float).reshape(-1, 3)
        at = tp[:, :2]
        goal = np.array([tr.goal for _, tr in rows], dtype=float).reshape(-1, 2)
        echoes = [np.asarray(tr.points, dtype=float).reshape(-1, 2) for _, tr in rows]
        segs, _hit = beam_segments(tp, echoes, sc.sonar_poses, sc.sonar_range[idx])
        rec.log("world/robots/beams", rr.LineStrips2D(segments_arrow(segs.reshape(-1, 2, 2))))
        pts = np.concatenate(echoes) if echoes else np.zeros((0, 2))
        mask = np.zeros(len(pts), dtype=bool)
        k = 0
        for (_, tr), e in zip(rows, echoes, strict=True):
            if len(tr.relevant) == len(e):  # else a malformed trace: nothing highlighted
                mask[k : k + len(e)] = tr.relevant
            k += len(e)
        rec.log("world/robots/echoes", rr.Points2D(pts))
        rec.log("world/robots/relevant", rr.Points2D(pts[mask]))
        rf = np.array([tr.perception_radius for _, tr in rows], dtype=float)
        rec.log(
            "world/robots/perception_circle",
            rr.Ellipses2D(centers=at, half_sizes=np.column_stack([rf, rf])),
        )
        half = 0.5 * np.hypot(*(goal - at).T)
        rec.log(
            "world/robots/target_circle",
            rr.Ellipses2D(centers=0.5 * (goal + at), half_sizes=np.column_stack([half, half])),
        )
        for (name, _col), attr in zip(FORCES, ("f_att", "f_rep", "f_total"), strict=True):
            f = np.array([getattr(tr, attr) for _, tr in rows], dtype=float).reshape(-1, 2)
            rec.log(
                f"world/robots/forces/{name}", rr.Arrows2D(origins=at, vectors=arrow_vectors(f))
            )
        wp = np.array([tr.waypoint for _, tr in rows], dtype=float).reshape(-1, 2)
        rec.log("world/robots/waypoint", rr.Points2D(wp))

    def _series(
        self, driving: np.ndarray, movers: FloatArray, rows: list[tuple[int, m.PlanTrace]]
    ) -> None:
        """One Scalars batch per kind, one instance per robot."""
        import rerun as rr

        from world import shapes

        rec, sc = self.rec, self.sc
        pos = self.pose[:, :2]
        pulse = np.full(sc.n, np.nan)  # no pulse this tick: a gap
        self.wheels[~driving] = 0.0  # the world applies zero to robots that are not driving
        for i, tr in rows:
            self.wheels[i] = (tr.v_right, tr.v_left)
            pulse[i] = 1e3 * tr.compute_s
        rec.log("plots/wheel_speed", rr.Scalars(self.wheels.reshape(-1)))
        rec.log("plots/dist_to_goal", rr.Scalars(np.hypot(*(sc.goals - pos).T)))
        discs = np.vstack([np.column_stack([pos, sc.radii]), movers])
        owner = np.concatenate([np.arange(sc.n), np.full(len(movers), -1)])
        gap = shapes.clearance(pos, sc.radii, sc.static_map, discs, owner)
        rec.log("plots/clearance", rr.Scalars(gap))
        rec.log("plots/pulse_ms", rr.Scalars(pulse))


def blueprint(scene: Scene) -> Any:
    """The map (y up, framed on the bounds) with the time series and events beside it."""
    import rerun.blueprint as rrb

    x0, y0, x1, y1 = scene.bounds
    pad = 0.05 * max(x1 - x0, y1 - y0)
    everything = rrb.VisibleTimeRanges(
        [
            rrb.VisibleTimeRange(
                tl,
                start=rrb.TimeRangeBoundary.infinite(),
                end=rrb.TimeRangeBoundary.cursor_relative(),
            )
            for tl in ("tick", "sim_time")
        ]
    )
    view = rrb.Spatial2DView(
        name=f"{scene.name} (y up)",
        origin="/",
        contents=["+ /world/**"],
        # view coordinates are the mirrored ones (see the root transform): y in [-ymax, -ymin]
        visual_bounds=rrb.VisualBounds2D(
            x_range=[x0 - pad, x1 + pad], y_range=[-(y1 + pad), -(y0 - pad)]
        ),
        overrides={"world/robots/trail": everything, "world/movers/trail": everything},
        background=(255, 255, 255),  # the paper's figures: black obstacles on white
    )
    side = rrb.Vertical(
        rrb.TimeSeriesView(name="wheel speeds [m/s]", origin="/plots/wheel_speed"),
        rrb.TimeSeriesView(name="distance to goal [m]", origin="/plots/dist_to_goal"),
        rrb.TimeSeriesView(name="clearance [m]", origin="/plots/clearance"),
        rrb.TimeSeriesView(name="pulse time [ms]", origin="/plots/pulse_ms"),
        rrb.TextLogView(name="events", origin="/events"),
    )
    return rrb.Blueprint(rrb.Horizontal(view, side, column_shares=[3, 2]), collapse_panels=True)


# --- sinks -------------------------------------------------------------------------------


def open_sinks(rec: Any, args: argparse.Namespace, bp: Any) -> list[str]:
    """Attach every requested sink at once (rr.set_sinks); returns a description of each."""
    import rerun as rr

    sinks: list[Any] = []
    what: list[str] = []
    if args.save:
        args.save.parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(args.save))
        what.append(f"file {args.save}")
    if args.spawn:
        exe = Path(sys.executable).with_name("rerun")
        rr.spawn(
            port=args.spawn_port,
            connect=False,
            recording=rec,
            executable_path=str(exe) if exe.exists() else None,
        )
        url = f"rerun+http://127.0.0.1:{args.spawn_port}/proxy"
        sinks.append(rr.GrpcSink(url))
        what.append(f"viewer {url}")
    if args.serve is not None:
        srv = rr.GrpcServerSink(port=args.serve)
        sinks.append(srv)
        what.append(f"gRPC server {srv.uri}")
        print(
            f"vtpc-viz: serving gRPC at {srv.uri} — open it with: rerun --connect "
            f"rerun+http://<this host>:{args.serve}/proxy",
            flush=True,
        )
    for url in args.connect_viewer:
        sinks.append(rr.GrpcSink(url))
        what.append(f"viewer {url}")
    rec.set_sinks(*sinks, default_blueprint=bp)
    return what


# --- the Zenoh shell ---------------------------------------------------------------------


def _fetch(session: zenoh.Session, key: str, stop: threading.Event) -> bytes | None:
    for _attempt in range(5):
        if stop.is_set():
            return None
        for reply in session.get(key, timeout=2.0):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
    return None


def run(
    session: zenoh.Session, args: argparse.Namespace, stop: threading.Event
) -> tuple[int, bool]:
    """Bridge one world to Rerun until Finished (or a signal). Returns (exit code, whether
    the Rerun sinks closed in time)."""
    import rerun as rr

    w = args.world
    inbox: queue.SimpleQueue[tuple[Any, ...]] = queue.SimpleQueue()

    def on_state(s: zenoh.Sample) -> None:
        inbox.put(("state", "", s.payload.to_bytes()))

    def on_trace(s: zenoh.Sample) -> None:
        inbox.put(("trace", str(s.key_expr), s.payload.to_bytes()))

    def on_event(s: zenoh.Sample) -> None:
        inbox.put(("event", "", s.payload.to_bytes()))

    def on_world(s: zenoh.Sample) -> None:
        inbox.put(("world", "", s.kind == zenoh.SampleKind.PUT))

    subs = [
        session.declare_subscriber(keys.state(w), on_state),
        session.declare_subscriber(keys.all_traces(w), on_trace),
        session.declare_subscriber(keys.events(w), on_event),
        session.liveliness().declare_subscriber(keys.world_token(w), on_world, history=True),
    ]
    early: list[tuple[Any, ...]] = []  # what arrives before the world is known
    if not _wait_world(inbox, early, w, stop):
        return _close(subs, None, None, 130)
    scene = _learn(session, w, stop)
    if scene is None:
        return _close(subs, None, None, 1)

    rec = rr.RecordingStream(APP_ID)
    rec.set_log_time_enabled(False)  # never the wall clock: tick and sim_time only
    rec.set_log_tick_enabled(False)
    try:
        sinks = open_sinks(rec, args, blueprint(scene))
    except Exception as e:  # a sink that cannot open (bad path, viewer binary missing)
        log.error("cannot open the Rerun sinks: %s", e)
        return _close(subs, None, None, 1)
    rec.send_recording_name(f"{scene.name} (world {w})")
    painter = Painter(rec, scene)
    painter.static()
    token = session.liveliness().declare_token(keys.viz_token(w, str(os.getpid())))
    print(
        f"{READY} (world {w}, scenario {scene.name}, {scene.n} robots; {'; '.join(sinks)})",
        file=sys.stderr,
        flush=True,
    )

    bridge = Bridge(painter, scene, args)
    code = bridge.loop(inbox, early, stop)
    token.undeclare()
    return _close(subs, rec, bridge, code, hurry=stop.is_set())


def _wait_world(
    inbox: queue.SimpleQueue[tuple[Any, ...]],
    early: list[tuple[Any, ...]],
    world: str,
    stop: threading.Event,
) -> bool:
    """Wait (until a signal) for the world's liveliness token; keep whatever else arrives."""
    t0, said = time.monotonic(), False
    while not stop.is_set():
        try:
            item = inbox.get(timeout=0.1)
        except queue.Empty:
            if not said and time.monotonic() - t0 > 2.0:
                log.info("waiting for world %r ...", world)
                said = True
            continue
        if item[0] != "world":
            early.append(item)
        elif item[2]:
            return True
    return False


def _learn(session: zenoh.Session, world: str, stop: threading.Event) -> Scene | None:
    """The scene, from the world's scenario query. The sonar poses are the P3-DX ones the
    world ray-casts for every robot: a ``srv/task/K`` query is an agent's (it binds robot K
    to the asker's nonce), so the bridge never sends one."""
    from world.scenario import ScenarioError, loads
    from world.sonar import P3DX_SONAR

    text = _fetch(session, keys.scenario(world), stop)
    if text is None:
        log.error("world %r did not answer the scenario query", world)
        return None
    try:
        sc = loads(text.decode(), f"<world {world} srv/scenario>")
    except (ScenarioError, UnicodeDecodeError) as e:
        log.error("bad scenario from world %r: %s", world, e)
        return None
    return make_scene(sc, world, P3DX_SONAR)


def _finite_trace(tr: m.PlanTrace) -> bool:
    flat = [v for p in tr.points for v in p]
    vec = (*tr.pose, *tr.goal, *tr.waypoint, *tr.f_att, *tr.f_rep, *tr.f_total)
    return m.finite(*vec, *flat, tr.perception_radius, tr.v_right, tr.v_left, tr.compute_s)


class Bridge:
    """The main loop's state: decode, group by tick, paint; decides when to stop."""

    def __init__(self, painter: Painter, scene: Scene, args: argparse.Namespace) -> None:
        self.painter = painter
        self.scene = scene
        self.args = args
        self.grouper = TickGrouper()
        self.rejected: dict[str, int] = {}
        self.finished: m.Finished | None = None
        self.finish_by = 0.0  # [s] monotonic
        self.world_gone_at: float | None = None
        self.backlog = 0  # largest inbox size seen [messages]
        self.lingering = False

    def _reject(self, kind: str, detail: str) -> None:
        if self.rejected.setdefault(kind, 0) == 0:
            log.warning("dropped a message: %s (%s); further ones are only counted", kind, detail)
        self.rejected[kind] += 1

    def _emit(self, ready: list[Ready]) -> None:
        for ws, traces in ready:
            self.painter.tick(ws, traces)

    def handle(self, item: tuple[Any, ...], now: float) -> None:
        kind, key, data = item
        if self.finished is not None:  # still draining: the grace runs from the last message
            self.finish_by = now + FINISH_GRACE
        try:
            if kind == "state":
                self._emit(self.grouper.add_state(m.decode(data, m.WorldState), now))
            elif kind == "trace":
                rid = keys.robot_of(key)
                if rid is None or rid not in self.scene.index:
                    self._reject("unknown_robot", key)
                    return
                tr: m.PlanTrace = m.decode(data, m.PlanTrace)
                if not _finite_trace(tr):
                    self._reject("non_finite", f"trace of robot {rid}")
                    return
                self._emit(self.grouper.add_trace(rid, tr))
            elif kind == "event":
                ev: m.Event = m.decode(data, m.Event)
                self.painter.event(ev)
                if isinstance(ev, m.Finished):
                    self.finished, self.finish_by = ev, now + FINISH_GRACE
            elif kind == "world":
                self.world_gone_at = None if data else now
        except m.BadMessage as e:
            self._reject(e.kind, str(e))

    def check(self, now: float) -> int | None:
        """None to go on, else the exit code."""
        g, fin = self.grouper, self.finished
        # Finished at tick N means no scan N was sent: state N gets no traces
        last_state = fin is not None and g.pending is not None and g.pending.tick >= fin.tick
        if g.pending is not None and (last_state or now - g.held_since > HOLD_MAX):
            self._emit(g.flush())
        if fin is not None:
            last = self.painter.last_tick
            if (last is not None and last >= fin.tick) or now > self.finish_by:
                self._emit(g.flush())  # state N itself was lost: keep what came
                if self.args.serve is None:
                    return 0
                if not self.lingering:
                    print(
                        "vtpc-viz: run finished; still serving (Ctrl-C to stop)",
                        file=sys.stderr,
                        flush=True,
                    )
                    self.lingering = True
        elif self.world_gone_at is not None and now - self.world_gone_at > self.args.world_timeout:
            log.error(
                "world %r gone for more than %.1f s: exiting",
                self.args.world,
                self.args.world_timeout,
            )
            self._emit(g.flush())
            return 1
        return None

    def loop(
        self,
        inbox: queue.SimpleQueue[tuple[Any, ...]],
        early: list[tuple[Any, ...]],
        stop: threading.Event,
    ) -> int:
        code: int | None = None
        while code is None and not stop.is_set():
            item: tuple[Any, ...] | None
            if early:
                item = early.pop(0)
            else:
                try:
                    item = inbox.get(timeout=0.1)
                except queue.Empty:
                    item = None
            now = time.monotonic()
            if item is not None:
                self.backlog = max(self.backlog, inbox.qsize())
                self.handle(item, now)
            code = self.check(now)
        if code is None:  # a signal: keep what has arrived
            self._emit(self.grouper.flush())
            code = 0 if self.lingering else 130
        if self.rejected:
            log.warning("rejected messages: %s", dict(sorted(self.rejected.items())))
        return code


def _shut_sinks(rec: Any, timeout: float) -> bool:
    """Flush and close every sink (the .rrd gets its footer) within ``timeout`` [s]; False
    if Rerun is still busy then (an unreachable viewer: its gRPC client waits 5 s)."""

    def work() -> None:
        try:
            rec.flush(timeout_sec=FLUSH_TIMEOUT)
        except Exception as e:  # a viewer that went away must not crash the exit
            log.warning("flushing the Rerun sinks: %s", e)
        rec.disconnect()

    t = threading.Thread(target=work, name="rerun-shutdown", daemon=True)
    t.start()
    t.join(timeout)
    if t.is_alive():
        log.warning(
            "a Rerun sink is still busy after %.1f s; leaving it (a .rrd then has no "
            "footer: `rerun rrd optimize` adds one)",
            timeout,
        )
    return not t.is_alive()


def _close(
    subs: list[Any], rec: Any, bridge: Bridge | None, code: int, hurry: bool = True
) -> tuple[int, bool]:
    """Undeclare, shut the sinks (bounded: 1.3 s after a signal, 8 s after Finished), print
    the summary line(s). Returns (exit code, whether the sinks closed)."""
    for sub in subs:
        sub.undeclare()
    timeout = SHUTDOWN_TIMEOUT if hurry else SHUTDOWN_FINISHED
    clean = _shut_sinks(rec, timeout) if rec is not None else True
    p = bridge.painter if bridge is not None else None
    last = p.last_tick if p is not None and p.last_tick is not None else "none"
    print(
        f"vtpc-viz: logged {p.ticks if p else 0} ticks (last tick {last})",
        file=sys.stderr,
        flush=True,
    )
    if bridge is not None and p is not None and p.cost_s:
        c, cpu = 1e3 * np.array(p.cost_s), 1e3 * np.array(p.cpu_s)
        print(
            f"vtpc-viz: per-tick logging {c.mean():.3f} ms mean wall (p50 "
            f"{np.percentile(c, 50):.3f}, p99 {np.percentile(c, 99):.3f}), {cpu.mean():.3f} ms "
            f"mean CPU ({p.sc.n} robots); largest inbox backlog {bridge.backlog} messages",
            file=sys.stderr,
            flush=True,
        )
    return code, clean


# --- CLI ---------------------------------------------------------------------------------


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="vtpc-viz",
        description=__doc__.split("\n\n")[0],
        epilog="With no sink given, --spawn is assumed.",
    )
    p.add_argument("--world", default="default", help="world name (default: default)")
    g = p.add_argument_group("Rerun sinks (any combination)")
    g.add_argument("--save", type=Path, metavar="FILE.rrd", help="write a recording file")
    g.add_argument("--spawn", action="store_true", help="start a local Rerun viewer")
    g.add_argument(
        "--spawn-port",
        type=int,
        default=9876,
        metavar="PORT",
        help="port of the spawned viewer (default 9876)",
    )
    g.add_argument(
        "--serve",
        type=int,
        nargs="?",
        const=9876,
        metavar="PORT",
        help="host a gRPC server for remote viewers (default port 9876) and print "
        "its URL; keeps serving after the run until Ctrl-C",
    )
    g.add_argument(
        "--connect-viewer",
        action="append",
        default=[],
        metavar="URL",
        help="stream to a running viewer, e.g. rerun+http://HOST:9876/proxy "
        "(--connect is the Zenoh endpoint)",
    )
    p.add_argument(
        "--world-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="exit when the world's token has been gone this long [s] (default 10)",
    )
    p.add_argument("-v", "--verbose", action="store_true")
    add_zenoh_args(p, role="connect")
    args = p.parse_args(argv)
    for ep in args.connect or []:
        if ep.startswith("rerun"):
            p.error(
                f"--connect {ep}: --connect takes a Zenoh endpoint (tcp/HOST:PORT); "
                "to stream to a Rerun viewer use --connect-viewer URL"
            )
    if not (args.save or args.spawn or args.serve is not None or args.connect_viewer):
        args.spawn = True
    if args.spawn and args.serve == args.spawn_port:
        p.error(f"--spawn and --serve both want port {args.serve}; give --serve another port")
    if not args.world_timeout > 0:
        p.error(f"--world-timeout must be positive, got {args.world_timeout}")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s vtpc-viz %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    try:
        keys.check_world(args.world)
        conf = config_from_args(args)
    except ValueError as e:
        print(f"vtpc-viz: {e}", file=sys.stderr)
        return 2
    stop = stop_on_signals()
    session = open_session(conf, "vtpc-viz")
    if session is None:
        return 1
    try:
        code, clean = run(session, args, stop)
    finally:
        session.close()
    if not clean:  # Rerun's atexit would wait for the stuck sink: exit now, within 2 s
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
