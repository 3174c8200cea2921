"""Run figures in the paper's style (§V), drawn with matplotlib: start orange, goal green,
static obstacles black, movers' trajectories red, each robot's path in its own colour (the
first green, the second blue, as in the paper), every collision a red X at the robot's
position when it happened, axes in metres and a legend beside the map. Each figure is a PNG
and a PDF beside it (``figure.save``).

The map's place in the figure is fixed, not left to matplotlib's layout: ``MapFrame`` puts
it at ``px_per_m`` with a ``margin`` on every side (and the legend's panel right of it), so
``MapFrame.pixel`` says which pixel of the PNG shows a point of the world.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon
from matplotlib.ticker import MultipleLocator

from vtpc.tools.viz.figure import PX, figure, save
from vtpc.tools.viz.palette import (
    BLACK,
    GREEN,
    GRID,
    ORANGE,
    OVERLAY_COLOURS,
    RED,
    RGB,
    ROBOT_COLOURS,
    mpl,
)
from vtpc.world.scenario_types import Scenario
from vtpc.world.shapes import StaticMap


def read_paths(run_dir: Path) -> tuple[dict[int, np.ndarray], list[np.ndarray]]:
    """Robot id -> (T,2) path and per-mover (T,2) tracks from a run's trajectory.jsonl."""
    paths: dict[int, list[tuple[float, float]]] = {}
    movers: list[list[tuple[float, float]]] = []
    with (run_dir / "trajectory.jsonl").open() as f:
        for line in f:
            if not line.strip():
                continue
            rec = json.loads(line)
            for r in rec["robots"]:
                paths.setdefault(r["id"], []).append((r["pose"][0], r["pose"][1]))
            for k, (x, y) in enumerate(rec.get("movers", [])):
                while len(movers) <= k:
                    movers.append([])
                movers[k].append((x, y))
    return ({k: np.array(v) for k, v in paths.items()}, [np.array(v) for v in movers])


def collision_points(run_dir: Path, dt: float) -> list[tuple[float, float]]:
    """Where each collision in the run's metrics.json happened: the robot's (x, y) [m] at
    the tick of the event's time (``dt`` [s] per tick), from trajectory.jsonl."""
    mpath = run_dir / "metrics.json"
    if not mpath.exists():
        return []
    events = json.loads(mpath.read_text()).get("collision_events", [])
    want = {(round(e["t"] / dt), e["robot"]) for e in events}
    found: dict[tuple[int, int], tuple[float, float]] = {}
    if want:
        with (run_dir / "trajectory.jsonl").open() as f:
            for line in f:
                if not line.strip():
                    continue
                rec = json.loads(line)
                for r in rec["robots"]:
                    if (rec["tick"], r["id"]) in want:
                        found[(rec["tick"], r["id"])] = (r["pose"][0], r["pose"][1])
    return [found[k] for k in sorted(want) if k in found]


LEGEND_W = 150  # [px] the legend's panel right of the map
LEGEND_ROBOTS = 8  # robots listed by name in the legend; more are summed up
PATH_W, TRACK_W = 3, 2  # [px] a robot's path, a mover's track
CROSS = 12  # [px] a collision's X, across


@dataclass(frozen=True)
class MapFrame:
    """Where the map of ``bounds`` (xmin ymin xmax ymax [m]) sits in its figure: ``px_per_m``
    pixels per metre, ``margin`` [px] on each side (ticks, labels, title) and, if ``legend``,
    the legend's ``LEGEND_W`` px panel right of it."""

    bounds: tuple[float, float, float, float]
    px_per_m: float = 40.0
    margin: int = 50
    legend: bool = True

    @property
    def map_px(self) -> tuple[int, int]:
        """The map's width and height [px] (the bounds at ``px_per_m``)."""
        x0, y0, x1, y1 = self.bounds
        return int((x1 - x0) * self.px_per_m), int((y1 - y0) * self.px_per_m)

    @property
    def size(self) -> tuple[int, int]:
        """The figure's width and height [px]."""
        w, h = self.map_px
        return w + 2 * self.margin + (LEGEND_W if self.legend else 0), h + 2 * self.margin

    def pixel(self, x: float, y: float) -> tuple[float, float]:
        """The PNG's (column, row) [px] of the world point (x, y) [m]; row 0 is the top, the
        world's y points up."""
        x0, y0, _, _ = self.bounds
        return (
            self.margin + (x - x0) * self.px_per_m,
            self.size[1] - self.margin - (y - y0) * self.px_per_m,
        )

    def axes_box(self) -> tuple[float, float, float, float]:
        """The map's axes as figure fractions (left, bottom, width, height)."""
        (w, h), (fw, fh) = self.map_px, self.size
        return (self.margin / fw, self.margin / fh, w / fw, h / fh)


def _map_axes(fig_axes: Axes, sc: Scenario, title: str) -> None:
    """The static map of ``sc`` in ``fig_axes``: a grid every metre, ticks labelled every 2
    m (5 m past 30 m wide), the boundary wall, rectangles, thick walls, bare segments and
    circles in black, the movers' starts as red rings."""
    ax = fig_axes
    x0, y0, x1, y1 = sc.bounds
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    step = 2 if (x1 - x0) <= 30 else 5
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MultipleLocator(step))
        axis.set_minor_locator(MultipleLocator(1))
    ax.grid(which="both", color=mpl(GRID), linewidth=PX, zorder=0)
    ax.set_axisbelow(True)
    for spine in ax.spines.values():
        spine.set_linewidth(3 * PX)
    ax.set_xlabel("x [m]", labelpad=2)
    ax.set_ylabel("y [m]", labelpad=2)
    ax.set_title(title or sc.name, loc="left")
    smap = StaticMap.from_scenario(sc)
    black = mpl(BLACK)
    for poly in smap.polygons:
        ax.add_patch(Polygon(poly, closed=True, facecolor=black, edgecolor=black, zorder=2))
    for sx0, sy0, sx1, sy1 in smap.segments.tolist():  # zero-thickness walls live only here
        ax.plot([sx0, sx1], [sy0, sy1], color=black, linewidth=3 * PX, zorder=2)
    for cx, cy, r in smap.circles.tolist():
        ax.add_patch(Circle((cx, cy), r, facecolor=black, edgecolor=black, zorder=2))
    for mv in sc.movers:
        ring = Circle(mv.start, mv.radius, fill=False, edgecolor=mpl(RED), linewidth=2 * PX)
        ring.set_zorder(4)
        ax.add_patch(ring)


def _ends(ax: Axes, sc: Scenario, colours: Sequence[RGB] | None) -> None:
    """Each robot's start (orange) and goal (green) discs of its radius and, given
    ``colours`` (one per robot), its name beside the start in its path's colour."""
    for k, rob in enumerate(sc.robots):
        for centre, fill in ((rob.start[:2], ORANGE), (rob.goal, GREEN)):
            disc = Circle(centre, rob.radius, facecolor=mpl(fill), edgecolor=mpl(BLACK))
            disc.set_linewidth(PX)
            disc.set_zorder(6)
            ax.add_patch(disc)
        if colours is not None:
            ax.annotate(
                f"R{rob.id}",
                rob.start[:2],
                xytext=(10 * PX, 8 * PX),
                textcoords="offset points",
                color=mpl(colours[k]),
                zorder=7,
            )


def _collisions(ax: Axes, collisions: Sequence[tuple[float, float]]) -> None:
    """A red X (filled, ``CROSS`` px across) at each (x, y) [m], above everything."""
    if collisions:
        xy = np.array(collisions)
        ax.plot(
            *xy.T, linestyle="none", marker="X", markersize=CROSS * PX, color=mpl(RED), zorder=8
        )


def _proxy(
    colour: RGB,
    marker: str = "None",
    line: bool = False,
    ring: bool = False,
    edge: RGB | None = None,
) -> Line2D:
    """A legend entry's symbol: a line of ``colour`` and/or a ``marker``, filled (edged in
    ``edge``, else ``colour``) or a ``ring``."""
    c = mpl(colour)
    return Line2D(
        [],
        [],
        color=c,
        linestyle="-" if line else "none",
        linewidth=PATH_W * PX,
        marker=marker,
        markersize=8,
        markerfacecolor="none" if ring else c,
        markeredgecolor=mpl(edge) if edge else c,
    )


def draw(
    sc: Scenario,
    out: Path,
    paths: dict[int, np.ndarray] | None = None,
    mover_tracks: Sequence[np.ndarray] = (),
    title: str = "",
    px_per_m: float = 40.0,
    collisions: Sequence[tuple[float, float]] = (),
    legend: bool = True,
) -> Path:
    """The map of ``sc`` with robot ``paths`` (id -> (T, 2) [m]), ``mover_tracks`` ((T, 2)
    each), ``collisions`` ((x, y) [m] each, a red X) and, if ``legend``, a legend right of
    the map: ``out`` (PNG, ``MapFrame(sc.bounds, px_per_m, legend=legend)``'s size) and its
    PDF."""
    frame = MapFrame(sc.bounds, px_per_m, legend=legend)
    colours = [ROBOT_COLOURS[k % len(ROBOT_COLOURS)] for k in range(len(sc.robots))]
    with figure(*frame.size) as fig:
        ax = fig.add_axes(frame.axes_box())
        _map_axes(ax, sc, title)
        for track in mover_tracks:
            if len(track) > 1:
                ax.plot(*track.T, color=mpl(RED), linewidth=TRACK_W * PX, zorder=3)
        for k, rob in enumerate(sc.robots):
            if paths and rob.id in paths and len(paths[rob.id]) > 1:
                p = paths[rob.id]
                ax.plot(p[:, 0], p[:, 1], color=mpl(colours[k]), linewidth=PATH_W * PX, zorder=5)
        _ends(ax, sc, colours)
        _collisions(ax, collisions)
        if legend:
            _legend_panel(fig, frame, [r.id for r in sc.robots], colours)
        return save(fig, out)


def legend_entries(ids: Sequence[int], colours: Sequence[RGB]) -> list[tuple[Line2D, str]]:
    """The legend's symbols and words: start, goal, the path of each robot of ``ids`` (in
    ``colours``; the first ``LEGEND_ROBOTS``, then how many more), static obstacle, mover,
    collision."""
    entries = [
        (_proxy(ORANGE, "o", edge=BLACK), "start"),
        (_proxy(GREEN, "o", edge=BLACK), "goal"),
    ]
    entries += [
        (_proxy(colours[k], line=True), f"path of robot {rid}")
        for k, rid in enumerate(ids[:LEGEND_ROBOTS])
    ]
    if len(ids) > LEGEND_ROBOTS:
        entries.append((Line2D([], [], linestyle="none"), f"... {len(ids) - LEGEND_ROBOTS} more"))
    return [
        *entries,
        (_proxy(BLACK, "s"), "static obstacle"),
        (_proxy(RED, "o", line=True, ring=True), "mover (start, track)"),
        (_proxy(RED, "X"), "collision"),
    ]


def _legend_panel(fig: Figure, frame: MapFrame, ids: list[int], colours: list[RGB]) -> None:
    """``legend_entries`` in the panel right of the map, level with its top."""
    entries = legend_entries(ids, colours)
    (fw, fh), (mw, _) = frame.size, frame.map_px
    fig.legend(
        [h for h, _ in entries],
        [t for _, t in entries],
        loc="upper left",
        bbox_to_anchor=((frame.margin + mw + 12) / fw, 1 - frame.margin / fh),
        frameon=False,
        handlelength=2.2,
        borderaxespad=0.0,
    )


def draw_run(sc: Scenario, run_dir: Path, out: Path, title: str = "") -> Path:
    """``draw`` of a run folder: its paths and mover tracks (trajectory.jsonl) and its
    collisions (metrics.json)."""
    paths, movers = read_paths(run_dir)
    return draw(sc, out, paths, movers, title=title, collisions=collision_points(run_dir, sc.dt))


# --- several runs on one map (vtpc-bench table3, table4) ------------------------------------


def overlay(
    sc: Scenario,
    runs: dict[str, dict[int, np.ndarray]],
    out: Path,
    title: str,
    colours: dict[str, RGB] | None = None,
    collisions: Sequence[tuple[float, float]] = (),
) -> Path:
    """Several runs' robot paths over the map of ``sc`` in one figure: ``runs`` maps a label
    (a planner, a variant) to its paths (robot id -> (T, 2) [m]), each label in one colour
    (``colours``, else ``OVERLAY_COLOURS`` in order), with a legend inside the bottom-right
    corner of the map; ``collisions`` ((x, y) [m]) are red Xs. The frame is ``draw``'s
    without the legend panel (``MapFrame(sc.bounds, legend=False)``)."""
    frame = MapFrame(sc.bounds, legend=False)
    pick = {
        label: (colours or {}).get(label, OVERLAY_COLOURS[k % len(OVERLAY_COLOURS)])
        for k, label in enumerate(runs)
    }
    with figure(*frame.size) as fig:
        ax = fig.add_axes(frame.axes_box())
        _map_axes(ax, sc, title)
        _ends(ax, sc, None)
        for label, robots in runs.items():
            for path in robots.values():
                if len(path) > 1:
                    ax.plot(*path.T, color=mpl(pick[label]), linewidth=2 * PX, zorder=7)
        _collisions(ax, collisions)
        handles = [_proxy(pick[label], line=True) for label in runs]
        labels = list(runs)
        if collisions:
            handles.append(_proxy(RED, "X"))
            labels.append("collision")
        ax.legend(handles, labels, loc="lower right", facecolor="white", framealpha=1.0)
        return save(fig, out)
