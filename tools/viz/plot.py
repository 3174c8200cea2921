"""Run figures in the paper's style (§V): start orange, goal green, static obstacles black,
movers' trajectories red, each robot's path in its own colour (the first green, as in the
paper), every collision a red X at the robot's position when it happened, and a legend
beside the map. Drawn with Pillow so the figure needs nothing beyond what rerun-sdk brings.
Also the small-multiple line charts of ``vtpc-bench scale`` (``chart``)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from vtpc.world import shapes
from vtpc.world.scenario_types import Scenario

ROBOT_COLOURS = [
    (0, 160, 0),
    (30, 80, 230),
    (200, 0, 200),
    (0, 170, 190),
    (150, 90, 0),
    (90, 90, 90),
    (240, 120, 0),
    (120, 0, 240),
]
ORANGE, GREEN, BLACK, RED = (255, 140, 0), (0, 200, 0), (0, 0, 0), (220, 0, 0)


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
    each), ``collisions`` ((x, y) [m] each, a red X) and, if ``legend``, a legend panel
    right of the map (the map keeps its 50 px margin and ``px_per_m`` scale either way)."""
    x0, y0, x1, y1 = sc.bounds
    margin = 50
    map_w = int((x1 - x0) * px_per_m) + 2 * margin
    w = map_w + (LEGEND_W if legend else 0)
    h = int((y1 - y0) * px_per_m) + 2 * margin
    img = Image.new("RGB", (w, h), "white")
    d = ImageDraw.Draw(img)
    font = ImageFont.load_default()

    def px(x: float, y: float) -> tuple[float, float]:  # y up, as in the paper's figures
        return (margin + (x - x0) * px_per_m, h - margin - (y - y0) * px_per_m)

    # grid and axis ticks every metre (labels every 2 or 5 m)
    step = 2 if (x1 - x0) <= 30 else 5
    for gx in range(math.ceil(x0), math.floor(x1) + 1):
        d.line([px(gx, y0), px(gx, y1)], fill=(235, 235, 235))
        if gx % step == 0:
            d.text((px(gx, y0)[0] - 4, h - margin + 6), str(gx), fill=BLACK, font=font)
    for gy in range(math.ceil(y0), math.floor(y1) + 1):
        d.line([px(x0, gy), px(x1, gy)], fill=(235, 235, 235))
        if gy % step == 0:
            d.text((margin - 24, px(x0, gy)[1] - 6), str(gy), fill=BLACK, font=font)
    d.rectangle([px(x0, y1), px(x1, y0)], outline=BLACK, width=3)
    smap = shapes.StaticMap.from_scenario(sc)
    for poly in smap.polygons:
        d.polygon([px(float(a), float(b)) for a, b in poly], fill=BLACK, outline=BLACK)
    for sx0, sy0, sx1, sy1 in smap.segments:  # zero-thickness walls live only here
        d.line([px(float(sx0), float(sy0)), px(float(sx1), float(sy1))], fill=BLACK, width=3)
    for cx, cy, r in smap.circles:
        d.ellipse([px(cx - r, cy + r), px(cx + r, cy - r)], fill=BLACK)
    for track in mover_tracks:
        if len(track) > 1:
            d.line([px(*p) for p in track.tolist()], fill=RED, width=2)
    for mv in sc.movers:
        cx, cy = mv.start
        r = mv.radius
        d.ellipse([px(cx - r, cy + r), px(cx + r, cy - r)], outline=RED, width=2)
    for k, rob in enumerate(sc.robots):
        colour = ROBOT_COLOURS[k % len(ROBOT_COLOURS)]
        if paths and rob.id in paths and len(paths[rob.id]) > 1:
            d.line([px(*p) for p in paths[rob.id].tolist()], fill=colour, width=3)
        rr = rob.radius
        sx, sy = rob.start[0], rob.start[1]
        ox, oy = rob.goal
        d.ellipse([px(sx - rr, sy + rr), px(sx + rr, sy - rr)], fill=ORANGE, outline=BLACK)
        d.ellipse([px(ox - rr, oy + rr), px(ox + rr, oy - rr)], fill=GREEN, outline=BLACK)
        d.text((px(sx, sy)[0] + 10, px(sx, sy)[1] - 16), f"R{rob.id}", fill=colour, font=font)
    cross = max(6.0, 0.3 * px_per_m)  # [px] half the X's size
    for cx, cy in collisions:
        qx, qy = px(cx, cy)
        d.line([(qx - cross, qy - cross), (qx + cross, qy + cross)], fill=RED, width=4)
        d.line([(qx - cross, qy + cross), (qx + cross, qy - cross)], fill=RED, width=4)
    if legend:
        _legend(d, font, map_w, margin, [r.id for r in sc.robots])
    d.text((margin, 15), title or sc.name, fill=BLACK, font=font)
    d.text((map_w // 2 - 20, h - 20), "x [m]", fill=BLACK, font=font)
    d.text((5, 25), "y [m]", fill=BLACK, font=font)
    out.parent.mkdir(parents=True, exist_ok=True)
    img.save(out)
    return out


def _legend(d: ImageDraw.ImageDraw, font: Any, left: int, top: int, ids: list[int]) -> None:
    """The legend panel from x = ``left`` [px]: start, goal, a path per robot (its colour;
    the first ``LEGEND_ROBOTS`` by id), static obstacles, movers, collision."""
    x, y, row = left + 8, top, 16

    def label(text: str) -> None:
        nonlocal y
        d.text((x + 30, y), text, fill=BLACK, font=font)
        y += row

    d.ellipse([x + 8, y, x + 20, y + 12], fill=ORANGE, outline=BLACK)
    label("start")
    d.ellipse([x + 8, y, x + 20, y + 12], fill=GREEN, outline=BLACK)
    label("goal")
    for k, rid in enumerate(ids[:LEGEND_ROBOTS]):
        colour = ROBOT_COLOURS[k % len(ROBOT_COLOURS)]
        d.line([(x, y + 6), (x + 24, y + 6)], fill=colour, width=3)
        label(f"path of robot {rid}")
    if len(ids) > LEGEND_ROBOTS:
        label(f"... {len(ids) - LEGEND_ROBOTS} more robots")
    d.rectangle([x + 6, y + 1, x + 22, y + 11], fill=BLACK)
    label("static obstacle")
    d.ellipse([x + 8, y, x + 20, y + 12], outline=RED, width=2)
    d.line([(x + 20, y + 6), (x + 28, y + 6)], fill=RED, width=2)
    label("mover (start, track)")
    d.line([(x + 8, y), (x + 20, y + 12)], fill=RED, width=3)
    d.line([(x + 8, y + 12), (x + 20, y)], fill=RED, width=3)
    label("collision")


def draw_run(sc: Scenario, run_dir: Path, out: Path, title: str = "") -> Path:
    """``draw`` of a run folder: its paths and mover tracks (trajectory.jsonl) and its
    collisions (metrics.json)."""
    paths, movers = read_paths(run_dir)
    return draw(sc, out, paths, movers, title=title, collisions=collision_points(run_dir, sc.dt))


# --- several runs on one map (vtpc-bench table3, table4) ------------------------------------

OVERLAY_COLOURS = [
    (0, 150, 0),
    (230, 120, 0),
    (30, 80, 230),
    (200, 0, 200),
    (120, 120, 120),
    (0, 170, 190),
    (150, 90, 0),
    (120, 0, 240),
]


def overlay(
    sc: Scenario,
    runs: dict[str, dict[int, np.ndarray]],
    out: Path,
    title: str,
    colours: dict[str, tuple[int, int, int]] | None = None,
    collisions: Sequence[tuple[float, float]] = (),
) -> Path:
    """Several runs' robot paths over the map of ``sc`` in one figure: ``runs`` maps a label
    (a planner, a variant) to its paths (robot id -> (T, 2) [m]), each label in one colour
    (``colours``, else ``OVERLAY_COLOURS`` in order), with a legend inside the bottom-right
    corner of the map; ``collisions`` ((x, y) [m]) are red Xs. The map is ``draw``'s; the
    paths go on top with its transform (50 px margin, 40 px/m, y up)."""
    px_per_m, margin = 40.0, 50
    draw(sc, out, None, title=title, px_per_m=px_per_m, legend=False, collisions=collisions)
    img = Image.open(out).convert("RGB")
    d = ImageDraw.Draw(img)
    font = ImageFont.load_default()
    x0, y0, _, _ = sc.bounds
    h = img.height

    def px(x: float, y: float) -> tuple[float, float]:
        return (margin + (x - x0) * px_per_m, h - margin - (y - y0) * px_per_m)

    pick = {
        label: (colours or {}).get(label, OVERLAY_COLOURS[k % len(OVERLAY_COLOURS)])
        for k, label in enumerate(runs)
    }
    for label, robots in runs.items():
        for path in robots.values():
            if len(path) > 1:
                d.line(
                    [px(float(a), float(b)) for a, b in path.tolist()], fill=pick[label], width=2
                )
    labels = list(runs) + (["collision"] if collisions else [])
    box_w = 44 + 6 * max((len(s) for s in labels), default=0)
    box_h = 8 + 14 * len(labels)
    lx, ly = img.width - margin - box_w - 8, h - margin - 8 - box_h
    d.rectangle([lx, ly, lx + box_w, ly + box_h], fill="white", outline=BLACK)
    for k, label in enumerate(labels):
        y = ly + 5 + 14 * k
        if label in pick:
            d.line([(lx + 6, y + 6), (lx + 30, y + 6)], fill=pick[label], width=3)
        else:
            d.line([(lx + 12, y), (lx + 24, y + 12)], fill=RED, width=3)
            d.line([(lx + 12, y + 12), (lx + 24, y)], fill=RED, width=3)
        d.text((lx + 36, y), label, fill=BLACK, font=font)
    img.save(out)
    return out


# --- line charts against N (vtpc-bench scale) ----------------------------------------------

CHART_COLOURS = [(30, 80, 230), (220, 60, 0), (0, 150, 60), (150, 0, 170), (120, 120, 120)]


def chart(
    rows: Sequence[dict[str, Any]],
    panels: Sequence[tuple[str, list[tuple[str, str]]]],
    out: Path,
    title: str,
) -> Path:
    """Small multiples: one line chart per panel ``(title, [(row key, legend)])``, x = the
    rows' ``n`` (log scale), y from 0 (``vtpc-bench scale``'s figures)."""
    cols = 2 if len(panels) > 1 else 1
    nrows = math.ceil(len(panels) / cols)
    pw, ph = 460, 260
    img = Image.new("RGB", (cols * pw, nrows * ph + 30), "white")
    d = ImageDraw.Draw(img)
    font = ImageFont.load_default()
    d.text((10, 8), title, fill=(0, 0, 0), font=font)
    ns = [float(r["n"]) for r in rows]
    for k, (ptitle, series) in enumerate(panels):
        x0, y0 = (k % cols) * pw, 30 + (k // cols) * ph
        _panel(
            d,
            font,
            (x0, y0, x0 + pw, y0 + ph),
            ptitle,
            ns,
            [(label, [float(r.get(key) or 0.0) for r in rows]) for key, label in series],
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    img.save(out)
    return out


def _panel(
    d: ImageDraw.ImageDraw,
    font: Any,
    box: tuple[int, int, int, int],
    title: str,
    ns: Sequence[float],
    series: Sequence[tuple[str, Sequence[float]]],
) -> None:
    left, top, right, bottom = box[0] + 55, box[1] + 22, box[2] - 15, box[3] - 35
    d.text((box[0] + 55, box[1] + 4), title, fill=(0, 0, 0), font=font)
    d.rectangle((left, top, right, bottom), outline=(0, 0, 0))
    ymax = _nice(max([v for _, ys in series for v in ys] + [0.0]))
    lx = [math.log2(max(n, 1.0)) for n in ns]
    xlo, xhi = (min(lx), max(lx)) if lx else (0.0, 1.0)
    xspan = (xhi - xlo) or 1.0

    def px(i: int, v: float) -> tuple[float, float]:
        return (left + (lx[i] - xlo) / xspan * (right - left), bottom - v / ymax * (bottom - top))

    for f in (0.0, 0.5, 1.0):
        y = bottom - f * (bottom - top)
        d.line((left, y, right, y), fill=(225, 225, 225))
        v = f * ymax
        d.text(
            (box[0] + 4, y - 6), f"{v:.0f}" if v >= 10 else f"{v:.3g}", fill=(0, 0, 0), font=font
        )
    for i, n in enumerate(ns):
        x, _ = px(i, 0.0)
        d.line((x, bottom, x, bottom + 4), fill=(0, 0, 0))
        d.text((x - 8, bottom + 6), f"{n:g}", fill=(0, 0, 0), font=font)
    d.text((right - 60, bottom + 20), "N (log)", fill=(0, 0, 0), font=font)
    for s, (label, ys) in enumerate(series):
        colour = CHART_COLOURS[s % len(CHART_COLOURS)]
        pts = [px(i, v) for i, v in enumerate(ys)]
        if len(pts) > 1:
            d.line(pts, fill=colour, width=2)
        for x, y in pts:
            d.ellipse((x - 3, y - 3, x + 3, y + 3), fill=colour)
        d.text((left + 190 + 85 * s, box[1] + 4), label, fill=colour, font=font)


def _nice(v: float) -> float:
    """The smallest of 1, 2, 5 x 10^k at or above v (1 for v <= 0)."""
    if v <= 0:
        return 1.0
    e = 10.0 ** math.floor(math.log10(v))
    return next(m * e for m in (1.0, 2.0, 5.0, 10.0) if m * e >= v * (1 - 1e-12))


# --- grouped bars per category (vtpc-bench suite) ------------------------------------------


def bars(
    groups: Sequence[str],
    series: Sequence[tuple[str, Sequence[float]]],
    out: Path,
    title: str,
    ymax: float = 1.0,
) -> Path:
    """One group of bars per category of ``groups``, one bar per ``(legend, values)`` series
    (values in group order, y from 0 to ``ymax``). ``chart`` draws lines against a numeric,
    log-scaled N; categories such as scenario families need bars."""
    bar, pad = 14, 18  # [px] one bar's width, the space between groups
    left, top, bottom = 55, 50, 70
    plot_w = max(300, len(groups) * (len(series) * bar + pad))
    w, h = left + plot_w + 20, top + 240 + bottom
    img = Image.new("RGB", (w, h), "white")
    d = ImageDraw.Draw(img)
    font = ImageFont.load_default()
    d.text((10, 8), title, fill=BLACK, font=font)
    y0, y1 = h - bottom, top
    for f in (0.0, 0.25, 0.5, 0.75, 1.0):
        y = y0 - f * (y0 - y1)
        d.line((left, y, left + plot_w, y), fill=(225, 225, 225))
        d.text((8, y - 6), f"{f * ymax:.2g}", fill=BLACK, font=font)
    d.rectangle((left, y1, left + plot_w, y0), outline=BLACK)
    group_w = plot_w / max(1, len(groups))
    for g, name in enumerate(groups):
        x = left + g * group_w + (group_w - len(series) * bar) / 2
        for s, (_, values) in enumerate(series):
            v = min(max(float(values[g]), 0.0), ymax)
            colour = CHART_COLOURS[s % len(CHART_COLOURS)]
            d.rectangle((x + s * bar, y0 - v / ymax * (y0 - y1), x + (s + 1) * bar - 2, y0), colour)
        d.text((left + g * group_w + 4, y0 + 6 + 12 * (g % 2)), name, fill=BLACK, font=font)
    for s, (label, _) in enumerate(series):
        colour = CHART_COLOURS[s % len(CHART_COLOURS)]
        lx = left + 110 * s
        d.rectangle((lx, 28, lx + 10, 38), colour)
        d.text((lx + 14, 27), label, fill=BLACK, font=font)
    out.parent.mkdir(parents=True, exist_ok=True)
    img.save(out)
    return out
