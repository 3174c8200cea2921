"""The layouts of the scenario families (world/families.py): each family draws one map, its
robots and its movers from a random generator, in its own frame (a W x H room from (0, 0),
travel mostly along +x). Sizes, positions, angles and counts are all drawn:

- ``clutter``: a 10-18 x 8-14 m room, 0.05-0.1 random rectangles (sides 0.4-1.6 m, any
  angle) and circles (radius 0.2-0.6 m) per m², most within 1.5 m of a straight line from a
  start to its goal; 1-3 robots, each crossing the room one way or the other.
- ``door``: a wall (0.15-0.3 m thick, slanted up to ±0.6 m over its height) across the room
  with one door of 0.9-1.4 m, its centre at least half its width + 0.8 m along the wall from
  where every robot's straight line crosses it; 1-2 robots, all the same way.
- ``trap_u``: a U (inner width 1.6-3 m, depth 1.2-2.5 m, turned ±20°) on the straight line,
  its opening facing the robot. ``trap_l``: an L (back 0.8-2 m either side of the line, arm
  1.2-2.5 m on a random side, turned ±30°), its inside corner facing the robot.
  ``trap_c``: a C (inner width 1.8-2.6 m, arms 2-3.2 m, lips closing up to 40 % of the mouth)
  with the robot inside, between the back and the lips, and the mouth facing away from the
  goal, 2.5-5 m behind the back.
- ``slalom``: 3-5 barriers 1.8-3 m apart, from alternate sides, each leaving a 1-1.6 m gap;
  a barrier is a wall (slanted up to ±0.3 rad) or a fence of posts (radius 0.15-0.3 m) too
  close together to pass (0.2-0.4 m apart) but seen by the sonar as separate echoes.
- ``corridor``: ``generate.corridor``'s two rooms (3.5-5 m) and corridor (6-12 m long,
  1.6-2.4 m wide); 1-2 robots start in each room and swap rooms, so they meet inside.
- ``door_swap``: the ``door`` wall with a 0.9-1.4 m door anywhere along it; two robots
  take it in opposite directions.
- ``circle``: ``generate.circle`` with 4-12 robots, 1.3-2 m apart along a circle of radius
  >= 3 m at a random phase; every start jittered by up to 0.1-0.25 m and ±0.3 rad, goals the
  exact antipodes.
- ``movers``: 3-8 movers (radius 0.2-0.4 m, up to 0.15-0.4 m/s, half random motion in the
  middle band, half way-points looping across it) between the start and goal bands of 1-2
  robots. ``mixed``: 2-4 robots, 2-5 movers and clutter at half the ``clutter`` density.

A draw that cannot be completed raises ``Retry``; ``families.scenario`` then mirrors or
transposes the layout, checks it and, if needed, draws again with the next sub-seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from vtpc.protocol.types import Point, Pose
from vtpc.world import generate, shapes
from vtpc.world.movers import check as check_movers
from vtpc.world.placement import (
    BODY,
    MARGIN,
    Retry,
    clutter,
    crossers,
    facing,
    frame,
    r4,
    scatter,
    spaced,
    uniform,
)
from vtpc.world.scenario_types import Circle, Mover, Rect, Wall


@dataclass
class Layout:
    """A family's draw in its own frame: a W x H room from (0, 0), robots as (start, goal)."""

    size: Point  # [m] W, H
    robots: list[tuple[Pose, Point]]
    note: str  # the drawn parameters, for the description
    rects: list[Rect] = field(default_factory=list)
    walls: list[Wall] = field(default_factory=list)
    circles: list[Circle] = field(default_factory=list)
    movers: list[Mover] = field(default_factory=list)


Generator = Callable[[np.random.Generator], Layout]
FAMILIES: dict[str, Generator] = {}


def _family(name: str) -> Callable[[Generator], Generator]:
    def deco(gen: Generator) -> Generator:
        if name in FAMILIES:
            raise ValueError(f"scenario family {name!r} is already registered")
        FAMILIES[name] = gen
        return gen

    return deco


# --- the families --------------------------------------------------------------------------


@_family("clutter")
def _clutter_family(rng: np.random.Generator) -> Layout:
    w, h = uniform(rng, 10.0, 18.0), uniform(rng, 8.0, 14.0)
    n = int(rng.integers(1, 4))
    robots = crossers(rng, n, w, h, 1.0)
    rects, circles = clutter(rng, w, h, uniform(rng, 0.05, 0.1), robots)
    note = f"{w:.1f} x {h:.1f} m, {len(rects)} rectangles and {len(circles)} circles, {n} robot(s)"
    return Layout((w, h), robots, note, rects=rects, circles=circles)


class _DoorWall:
    """A wall across a W x H room from (x_mid - slant, 0) to (x_mid + slant, H)."""

    def __init__(self, w: float, h: float, x_mid: float, slant: float, thickness: float) -> None:
        self.a = (x_mid - slant, 0.0)
        self.b = (x_mid + slant, h)
        self.length = math.dist(self.a, self.b)
        self.d = ((self.b[0] - self.a[0]) / self.length, h / self.length)
        self.thickness = thickness

    def at(self, s: float) -> Point:
        """The point ``s`` [m] along the wall from its lower end."""
        return (r4(self.a[0] + s * self.d[0]), r4(self.a[1] + s * self.d[1]))

    def crossing(self, p: Point, q: Point) -> float:
        """Where [m along the wall] the line through ``p`` and ``q`` meets the wall's line."""
        ex, ey = q[0] - p[0], q[1] - p[1]
        den = ex * self.d[1] - ey * self.d[0]
        if abs(den) < 1e-9:
            raise Retry("a robot's line runs along the wall")
        return ((p[0] - self.a[0]) * ey - (p[1] - self.a[1]) * ex) / -den

    def walls(self, centre: float, gap: float) -> list[Wall]:
        lo, hi = centre - gap / 2, centre + gap / 2
        t = r4(self.thickness, 3)
        return [
            Wall(points=[self.at(0.0), self.at(lo)], thickness=t),
            Wall(points=[self.at(hi), self.at(self.length)], thickness=t),
        ]


def _door_room(rng: np.random.Generator) -> tuple[float, float, _DoorWall, float]:
    w, h = uniform(rng, 10.0, 16.0), uniform(rng, 8.0, 12.0)
    wall = _DoorWall(
        w, h, w / 2 + uniform(rng, -0.8, 0.8), uniform(rng, -0.6, 0.6), uniform(rng, 0.15, 0.3)
    )
    return w, h, wall, uniform(rng, 0.9, 1.4)


@_family("door")
def _door_family(rng: np.random.Generator) -> Layout:
    w, h, wall, gap = _door_room(rng)
    n = int(rng.integers(1, 3))
    left = spaced(rng, n, 1.0, h - 1.0, 1.3)
    right = spaced(rng, n, 1.0, h - 1.0, 1.3)
    robots = []
    for k in range(n):
        s, g = (uniform(rng, 1.0, 2.0), left[k]), (uniform(rng, w - 2.0, w - 1.0), right[k])
        robots.append((facing(s, g, rng), g))
    lines = [wall.crossing(s[:2], g) for s, g in robots]
    lo, hi = gap / 2 + 0.6, wall.length - gap / 2 - 0.6
    for _ in range(100):
        centre = uniform(rng, lo, hi)
        if all(abs(centre - c) >= gap / 2 + 0.8 for c in lines):
            break
    else:
        raise Retry("no door position off every robot's straight line")
    note = f"{w:.1f} x {h:.1f} m, a {gap:.2f} m door off the straight line, {n} robot(s)"
    return Layout((w, h), robots, note, walls=wall.walls(centre, gap))


@_family("door_swap")
def _door_swap_family(rng: np.random.Generator) -> Layout:
    w, h, wall, gap = _door_room(rng)
    left = spaced(rng, 2, 1.0, h - 1.0, 1.3)
    right = spaced(rng, 2, 1.0, h - 1.0, 1.3)
    a = [(uniform(rng, 1.0, 2.5), y) for y in left]
    b = [(uniform(rng, w - 2.5, w - 1.0), y) for y in right]
    robots = [(facing(a[0], b[0], rng), b[0]), (facing(b[1], a[1], rng), a[1])]
    centre = uniform(rng, gap / 2 + 0.6, wall.length - gap / 2 - 0.6)
    note = f"{w:.1f} x {h:.1f} m, a {gap:.2f} m door two robots take in opposite directions"
    return Layout((w, h), robots, note, walls=wall.walls(centre, gap))


def _trap_room(rng: np.random.Generator) -> tuple[float, float, Point, Point]:
    """A room and a start/goal pair 7-14 m apart along +x (the trap goes between them)."""
    w, h = uniform(rng, 12.0, 18.0), uniform(rng, 9.0, 14.0)
    s = (uniform(rng, 1.0, 2.0), h / 2 + uniform(rng, -1.0, 1.0))
    g = (uniform(rng, w - 2.0, w - 1.0), h / 2 + uniform(rng, -1.5, 1.5))
    return w, h, s, g


@_family("trap_u")
def _trap_u_family(rng: np.random.Generator) -> Layout:
    w, h, s, g = _trap_room(rng)
    inner, depth, t = uniform(rng, 1.6, 3.0), uniform(rng, 1.2, 2.5), uniform(rng, 0.15, 0.3)
    f = uniform(rng, 0.5, 0.65)
    back = (s[0] + f * (g[0] - s[0]), s[1] + f * (g[1] - s[1]))
    to_start = math.atan2(s[1] - back[1], s[0] - back[0])
    # u points from the back toward the robot (the opening), v across; the line enters the U
    at = frame(back, to_start + uniform(rng, -0.35, 0.35))
    half, off = (inner + t) / 2, uniform(rng, -0.3, 0.3) * inner
    pts = [at(depth, off + half), at(0.0, off + half), at(0.0, off - half), at(depth, off - half)]
    note = f"{w:.1f} x {h:.1f} m, a U {inner:.1f} m wide and {depth:.1f} m deep facing the robot"
    return Layout((w, h), [(facing(s, g, rng, 0.2), g)], note, walls=[Wall(pts, r4(t, 3))])


@_family("trap_l")
def _trap_l_family(rng: np.random.Generator) -> Layout:
    w, h, s, g = _trap_room(rng)
    a, b, arm, t = (
        uniform(rng, 0.8, 2.0),
        uniform(rng, 0.8, 2.0),
        uniform(rng, 1.2, 2.5),
        uniform(rng, 0.15, 0.3),
    )
    f = uniform(rng, 0.5, 0.65)
    back = (s[0] + f * (g[0] - s[0]), s[1] + f * (g[1] - s[1]))
    to_start = math.atan2(s[1] - back[1], s[0] - back[0])
    side = 1.0 if rng.random() < 0.5 else -1.0  # which end of the back carries the arm
    at = frame(back, to_start + uniform(rng, -0.5, 0.5))
    pts = [at(0.0, -side * a), at(0.0, side * b), at(arm, side * b)]
    note = f"{w:.1f} x {h:.1f} m, an L (back {a + b:.1f} m, arm {arm:.1f} m) facing the robot"
    return Layout((w, h), [(facing(s, g, rng, 0.2), g)], note, walls=[Wall(pts, r4(t, 3))])


@_family("trap_c")
def _trap_c_family(rng: np.random.Generator) -> Layout:
    w, h = uniform(rng, 12.0, 18.0), uniform(rng, 10.0, 14.0)
    inner, arms, t = uniform(rng, 1.8, 2.6), uniform(rng, 2.0, 3.2), uniform(rng, 0.15, 0.3)
    lip = uniform(rng, 0.0, 0.2) * inner  # each lip closes up to 20 % of the mouth
    back = (uniform(rng, 0.5, 0.6) * w, h / 2 + uniform(rng, -1.0, 1.0))
    # u points from the back away from the goal (toward the mouth), v across
    axis = math.pi + uniform(rng, -0.4, 0.4)
    at = frame(back, axis)
    half = (inner + t) / 2
    pts = [
        at(arms, half - lip),
        at(arms, half),
        at(0.0, half),
        at(0.0, -half),
        at(arms, -half),
        at(arms, -half + lip),
    ]
    clear = t / 2 + BODY + MARGIN + 0.05  # [m] start to a wall's centre line
    start = at(uniform(rng, clear, arms - clear), uniform(rng, -1.0, 1.0) * max(0.0, half - clear))
    gx, gy = frame(back, axis)(-uniform(rng, 2.5, 5.0), uniform(rng, -1.5, 1.5))
    goal = (min(max(gx, 1.0), w - 1.0), min(max(gy, 1.0), h - 1.0))
    note = (
        f"{w:.1f} x {h:.1f} m, the robot inside a C {inner:.1f} m wide with {arms:.1f} m arms, "
        f"its mouth away from the goal"
    )
    return Layout((w, h), [(facing(start, goal, rng), goal)], note, walls=[Wall(pts, r4(t, 3))])


@_family("slalom")
def _slalom_family(rng: np.random.Generator) -> Layout:
    k = int(rng.integers(3, 6))
    pitch = [uniform(rng, 1.8, 3.0) for _ in range(k)]
    w, h = 5.0 + sum(pitch), uniform(rng, 4.0, 7.0)
    gap, t, posts = uniform(rng, 1.0, 1.6), uniform(rng, 0.1, 0.25), bool(rng.random() < 0.5)
    top = bool(rng.random() < 0.5)  # the first gap is at the top
    walls: list[Wall] = []
    circles: list[Circle] = []
    x = 2.5
    for i in range(k):
        x += pitch[i] / 2 if i == 0 else (pitch[i - 1] + pitch[i]) / 2
        lean = uniform(rng, -0.3, 0.3)
        y0, y1 = (0.0, h - gap) if top else (h, gap)  # from the bounds to the gap
        x1 = x + (y1 - y0) * math.tan(lean)
        if posts:
            rp, space = uniform(rng, 0.15, 0.3), uniform(rng, 0.2, 0.4)
            n = max(2, math.ceil(abs(y1 - y0) / (2 * rp + space)))
            for j in range(n):
                f = (j + 0.5) / n
                c = (r4(x + f * (x1 - x)), r4(y0 + f * (y1 - y0)))
                circles.append(Circle(center=c, radius=r4(rp, 3)))
        else:
            walls.append(Wall(points=[(r4(x), y0), (r4(x1), r4(y1))], thickness=r4(t, 3)))
        top = not top
    s = (1.2, uniform(rng, 1.0, h - 1.0))
    g = (w - 1.2, uniform(rng, 1.0, h - 1.0))
    kind = "fences of posts" if posts else "walls"
    note = f"{w:.1f} x {h:.1f} m, {k} alternating {kind} with {gap:.2f} m gaps"
    return Layout((w, h), [(facing(s, g, rng), g)], note, walls=walls, circles=circles)


@_family("corridor")
def _corridor_family(rng: np.random.Generator) -> Layout:
    length, width, room = uniform(rng, 6.0, 12.0), uniform(rng, 1.6, 2.4), uniform(rng, 3.5, 5.0)
    base = generate.corridor(length=r4(length, 2), width=r4(width, 3), room=r4(room, 2))
    w, h = base.bounds[2], base.bounds[3]
    n_left, n_right = int(rng.integers(1, 3)), int(rng.integers(1, 3))
    inset = 0.1 + BODY + MARGIN + 0.1  # [m] from a room's walls
    boxes = [
        (inset, inset, room - inset, h - inset),
        (w - room + inset, inset, w - inset, h - inset),
    ]
    sep = 2 * BODY + MARGIN + 0.4
    left = scatter(rng, n_left + n_right, boxes[0], sep)
    right = scatter(rng, n_left + n_right, boxes[1], sep)
    robots = [(facing(left[k], right[k], rng), right[k]) for k in range(n_left)]
    robots += [(facing(right[k], left[k], rng), left[k]) for k in range(n_left, n_left + n_right)]
    note = (
        f"a corridor {length:.1f} m long and {width:.2f} m wide, {n_left} robot(s) entering "
        f"from one end and {n_right} from the other"
    )
    return Layout((w, h), robots, note, walls=list(base.walls))


@_family("circle")
def _circle_family(rng: np.random.Generator) -> Layout:
    n = int(rng.integers(4, 13))
    radius = max(3.0, n * uniform(rng, 1.3, 2.0) / (2 * math.pi))
    base = generate.circle(n, r4(radius, 3), traffic=False)
    c = base.bounds[2] / 2
    phase, jitter = uniform(rng, 0.0, 2 * math.pi), uniform(rng, 0.1, 0.25)
    around = frame((c, c), phase)
    robots = []
    for r in base.robots:
        sx, sy = around(r.start[0] - c, r.start[1] - c)
        jr, ja = jitter * math.sqrt(rng.random()), uniform(rng, 0.0, 2 * math.pi)
        start = (sx + jr * math.cos(ja), sy + jr * math.sin(ja), r.start[2] + phase)
        robots.append(
            ((*start[:2], start[2] + uniform(rng, -0.3, 0.3)), around(r.goal[0] - c, r.goal[1] - c))
        )
    note = f"{n} robots swap across a circle of radius {radius:.2f} m, start jitter {jitter:.2f} m"
    return Layout((base.bounds[2], base.bounds[3]), robots, note)


def _movers(
    rng: np.random.Generator,
    n: int,
    w: float,
    h: float,
    smap: shapes.StaticMap | None = None,
) -> list[Mover]:
    """``n`` movers in the band x in [3, w - 3]: half random motion, half way-points looping
    from the bottom to the top and back; clear of the static map ``smap``."""
    band = (3.0, 0.3, w - 3.0, h - 0.3)
    smap = smap if smap is not None else shapes.build_static_map((0.0, 0.0, w, h))
    out: list[Mover] = []
    starts: list[Point] = []
    for _ in range(40 * n):
        if len(out) == n:
            break
        r, v = r4(uniform(rng, 0.2, 0.4), 3), r4(uniform(rng, 0.15, 0.4), 3)
        lo_x, hi_x, lo_y, hi_y = band[0] + r + 0.05, band[2] - r - 0.05, band[1] + r, band[3] - r
        start = (r4(uniform(rng, lo_x, hi_x)), r4(uniform(rng, lo_y + 0.05, hi_y - 0.05)))
        if any(math.dist(start, q) < 2 * r + 0.8 for q in starts):
            continue
        if rng.random() < 0.5:
            mv = Mover(radius=r, start=start, max_speed=v, motion="random", area=band)
        else:
            x = uniform(rng, lo_x, hi_x)
            wps = [
                (r4(x), r4(uniform(rng, lo_y + 0.3, lo_y + 2.0))),
                (
                    r4(min(max(x + uniform(rng, -2.0, 2.0), lo_x), hi_x)),
                    r4(uniform(rng, hi_y - 2.0, hi_y)),
                ),
            ]
            if rng.random() < 0.5:
                wps.reverse()
            mv = Mover(radius=r, start=start, max_speed=v, motion="waypoints", waypoints=wps)
        if check_movers([mv], smap):
            continue
        out.append(mv)
        starts.append(start)
    if len(out) < n:
        raise Retry(f"placed only {len(out)} of {n} movers")
    return out


@_family("movers")
def _movers_family(rng: np.random.Generator) -> Layout:
    w, h = uniform(rng, 12.0, 18.0), uniform(rng, 9.0, 14.0)
    n_rob, n_mov = int(rng.integers(1, 3)), int(rng.integers(3, 9))
    robots = crossers(rng, n_rob, w, h, 1.0)
    movers = _movers(rng, n_mov, w, h)
    note = f"{w:.1f} x {h:.1f} m, {n_rob} robot(s) crossing a field of {n_mov} movers"
    return Layout((w, h), robots, note, movers=movers)


@_family("mixed")
def _mixed_family(rng: np.random.Generator) -> Layout:
    w, h = uniform(rng, 12.0, 18.0), uniform(rng, 9.0, 14.0)
    n_rob, n_mov = int(rng.integers(2, 5)), int(rng.integers(2, 6))
    robots = crossers(rng, n_rob, w, h, 1.0)
    rects, circles = clutter(rng, w, h, uniform(rng, 0.025, 0.05), robots)
    smap = shapes.build_static_map(
        (0.0, 0.0, w, h),
        [(r.center, r.size, r.angle) for r in rects],
        [],
        [(c.center, c.radius) for c in circles],
    )
    movers = _movers(rng, n_mov, w, h, smap)
    note = (
        f"{w:.1f} x {h:.1f} m, {n_rob} robots, {n_mov} movers, {len(rects)} rectangles and "
        f"{len(circles)} circles"
    )
    return Layout((w, h), robots, note, rects=rects, circles=circles, movers=movers)
