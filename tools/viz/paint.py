"""The Rerun side of vtpc-viz: what each entity looks like and how one tick is logged.

Pure drawing helpers (arrow scaling, sonar beam segments, colours), the static ``Scene``
built from the scenario, the ``Painter`` that logs one tick as one batch per entity kind,
and the default blueprint. The Zenoh side (subscriptions, the CLI) is in
``tools/viz/bridge.py``, whose docstring lists the entity paths and the choices made; the
tick grouping in ``loop.py``, the sinks in ``sinks.py``.
Over 400 lines because each entity kind's look (colours, radii, arrow scale) and the
blueprint that shows it stay together: split apart, a change to one would need the other.
"""

from __future__ import annotations

import colorsys
import functools
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from vtpc.protocol import messages as msg
from vtpc.protocol.ids import format_ids
from vtpc.protocol.types import FloatArray
from vtpc.world.scenario_types import Scenario

ARROW_MAX = 1.5  # [m] longest force arrow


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
    from vtpc.world.sonar import sensor_rays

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
    """(n, 3) uint8 colours: the first eight as paths.png (tools/viz/palette.py), then golden-ratio
    hues."""
    from vtpc.tools.viz.palette import ROBOT_COLOURS

    out = [ROBOT_COLOURS[i] if i < len(ROBOT_COLOURS) else None for i in range(n)]
    for i in range(len(ROBOT_COLOURS), n):
        r, g, b = colorsys.hsv_to_rgb((i * 0.618034) % 1.0, 0.75, 0.85)
        out[i] = (int(255 * r), int(255 * g), int(255 * b))
    return np.array(out, dtype=np.uint8).reshape(n, 3)


# --- tick grouping (no I/O) --------------------------------------------------------------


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
    from vtpc.world import shapes

    smap = shapes.StaticMap.from_scenario(sc)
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

    def event(self, ev: msg.Event) -> None:
        import rerun as rr

        level, text = "INFO", ""
        match ev:
            case msg.Started(robots=robots):
                text = f"started: robots {format_ids(robots)}"
            case msg.Reached(robot=rid):
                text = f"robot {rid} reached its goal"
            case msg.Collided(robot=rid, with_=what):
                level, text = "WARN", f"robot {rid} collided with {what or 'something'}"
            case msg.AgentLost(robot=rid):
                level, text = "WARN", f"agent {rid} lost: its robot stops"
            case msg.AgentJoined(robot=rid):
                text = f"agent {rid} joined"
            case msg.Finished(all_reached=ok, reason=reason):
                text = f"finished ({reason}): {'all reached' if ok else 'NOT all reached'}"
        self.rec.set_time("tick", sequence=ev.tick)
        self.rec.set_time("sim_time", duration=ev.t)
        self.rec.log("events", rr.TextLog(f"t={ev.t:.2f} s: {text}", level=level))

    def tick(self, ws: msg.WorldState, traces: dict[int, msg.PlanTrace]) -> None:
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

    def _truth(self, ws: msg.WorldState) -> tuple[np.ndarray, FloatArray]:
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
        if self.body_colours is None or not np.array_equal(colours, self.body_colours):
            body = rr.Points2D(pos, colors=colours)  # only when a status colour changes
            self.body_colours = colours
        else:
            body = rr.Points2D(pos)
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

    def _plans(self, rows: list[tuple[int, msg.PlanTrace]]) -> None:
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
        self, driving: np.ndarray, movers: FloatArray, rows: list[tuple[int, msg.PlanTrace]]
    ) -> None:
        """One Scalars batch per kind, one instance per robot."""
        import rerun as rr

        from vtpc.world import shapes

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
