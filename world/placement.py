"""Placing things in a family's room (world/layouts.py): values kept apart, points
scattered, start poses facing their goals, robots crossing the room, clutter along their
straight lines but clear of their starts and goals, and a turned local frame. Every draw
comes from the generator passed in, in a fixed order, so a seed gives the same layout.
A draw that cannot be completed raises ``Retry``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from vtpc.protocol.types import Point, Pose
from vtpc.world import shapes
from vtpc.world.scenario_types import Circle, Rect, RobotDefaults

MARGIN = 0.4  # [m] smallest gap of a start/goal disc to anything
BODY = RobotDefaults().radius  # [m]
_FAR = (-1e6, -1e6, 1e6, 1e6)  # bounds that never matter


class Retry(Exception):
    """A draw that cannot be completed; the family tries its next sub-seed."""


def r4(x: float, nd: int = 4) -> float:
    """``x`` rounded to ``nd`` decimals (0.1 mm by default): short, exact TOML."""
    return round(float(x), nd)


def uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    """One draw in [lo, hi), as a float."""
    return float(rng.uniform(lo, hi))


def spaced(rng: np.random.Generator, n: int, lo: float, hi: float, sep: float) -> list[float]:
    """``n`` values in [lo, hi], at least ``sep`` apart, in random order."""
    room = hi - lo - (n - 1) * sep
    if room < 0:
        raise Retry(f"{n} points {sep} m apart do not fit in {hi - lo:.1f} m")
    vals = np.sort(rng.uniform(0.0, room, n)) + lo + sep * np.arange(n)
    return [float(v) for v in rng.permutation(vals)]


def scatter(
    rng: np.random.Generator, n: int, box: tuple[float, float, float, float], sep: float
) -> list[Point]:
    """``n`` points in ``box`` (xmin ymin xmax ymax), pairwise at least ``sep`` [m] apart."""
    pts: list[Point] = []
    for _ in range(200 * n):
        if len(pts) == n:
            break
        p = (uniform(rng, box[0], box[2]), uniform(rng, box[1], box[3]))
        if all(math.dist(p, q) >= sep for q in pts):
            pts.append(p)
    if len(pts) < n:
        raise Retry(f"could not scatter {n} points {sep} m apart")
    return pts


def facing(s: Point, g: Point, rng: np.random.Generator, jitter: float = 0.3) -> Pose:
    """A start pose at ``s`` heading for ``g``, turned by up to ``jitter`` [rad] either way."""
    return (s[0], s[1], math.atan2(g[1] - s[1], g[0] - s[0]) + uniform(rng, -jitter, jitter))


def crossers(
    rng: np.random.Generator, n: int, w: float, h: float, band: float, sep: float = 1.3
) -> list[tuple[Pose, Point]]:
    """``n`` robots between a left band (x in [1, 1 + band]) and a right band (x in
    [w - 1 - band, w - 1]), each going one way or the other; y kept ``sep`` apart per band."""
    left = spaced(rng, n, 1.0, h - 1.0, sep)
    right = spaced(rng, n, 1.0, h - 1.0, sep)
    out = []
    for k in range(n):
        a = (uniform(rng, 1.0, 1.0 + band), left[k])
        b = (uniform(rng, w - 1.0 - band, w - 1.0), right[k])
        s, g = (b, a) if k > 0 and rng.random() < 0.5 else (a, b)
        out.append((facing(s, g, rng), g))
    return out


def gap_to(pts: list[Point], radius: float, rect: Rect | None, circle: Circle | None) -> float:
    """Smallest gap [m] from discs of ``radius`` at ``pts`` to one shape alone."""
    alone = shapes.build_static_map(
        _FAR,
        [(rect.center, rect.size, rect.angle)] if rect else [],
        [],
        [(circle.center, circle.radius)] if circle else [],
    )
    return float(shapes.clearance(np.array(pts), radius, alone).min())


def clutter(
    rng: np.random.Generator,
    w: float,
    h: float,
    density: float,
    robots: list[tuple[Pose, Point]],
) -> tuple[list[Rect], list[Circle]]:
    """Random rectangles and circles, ``density`` per m²; 70 % of them centred within 1.5 m
    of a robot's straight line (20-80 % of the way along), the rest anywhere in the room;
    none within ``MARGIN`` + 0.2 m of a start or goal disc."""
    n = max(1, round(density * w * h))
    keep = [p for s, g in robots for p in (s[:2], g)]
    rects: list[Rect] = []
    circles: list[Circle] = []
    for _ in range(30 * n):
        if len(rects) + len(circles) == n:
            break
        if rng.random() < 0.7:
            s, g = robots[int(rng.integers(len(robots)))]
            f, side = uniform(rng, 0.2, 0.8), uniform(rng, -1.5, 1.5)
            ux, uy = g[0] - s[0], g[1] - s[1]
            norm = math.hypot(ux, uy)
            x = s[0] + f * ux - side * uy / norm
            y = s[1] + f * uy + side * ux / norm
        else:
            x, y = uniform(rng, 0.4, w - 0.4), uniform(rng, 0.4, h - 0.4)
        if not (0.4 < x < w - 0.4 and 0.4 < y < h - 0.4):
            continue
        c = (r4(x), r4(y))
        rect = circ = None
        if rng.random() < 0.6:
            rect = Rect(
                center=c,
                size=(r4(uniform(rng, 0.4, 1.6)), r4(uniform(rng, 0.3, 1.2))),
                angle=r4(uniform(rng, 0.0, math.pi)),
            )
        else:
            circ = Circle(center=c, radius=r4(uniform(rng, 0.2, 0.6)))
        if gap_to(keep, BODY, rect, circ) < MARGIN + 0.2:
            continue
        if rect is not None:
            rects.append(rect)
        elif circ is not None:
            circles.append(circ)
    return rects, circles


def rot(v: Point, a: float) -> Point:
    """``v`` turned by ``a`` [rad] about the origin."""
    c, s = math.cos(a), math.sin(a)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def frame(origin: Point, axis: float) -> Callable[[float, float], Point]:
    """Local (u, v) -> world point, u along ``axis`` [rad] from ``origin``."""

    def at(u: float, v: float) -> Point:
        du, dv = rot((u, v), axis)
        return (r4(origin[0] + du), r4(origin[1] + dv))

    return at
