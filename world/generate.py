"""Scenario generators and the TOML writer behind ``vtpc-scenario circle|clutter|corridor``.

Each generator returns a ``ScenarioFile`` (the Struct the loader decodes into), so what it
writes is exactly what ``world.scenario.loads`` reads back: ``dumps`` then ``loads`` gives
the same scenario. Pure: no files, no clock; randomness only from the ``seed`` argument.

- ``circle``: N robots evenly spaced on a circle, each driving to the antipodal point (the
  classic swap; every straight path crosses the centre).
- ``clutter``: M random rectangles in a W x H room, none within ``keep_clear`` of the start or
  the goal, and the goal kept reachable: a rectangle that would cut every path of the robot's
  disc from start to goal (on a 0.1 m grid) is drawn again.
- ``corridor``: two rooms joined by a straight corridor of a given clear width; one robot
  goes through it, or two swap ends (a head-on meeting in the corridor).

Not done: ``clutter`` guarantees that a path exists, not that a purely reactive planner
finds it (a random map can hold U-shaped pockets that trap potential-field methods).
"""

from __future__ import annotations

import json
import math
from typing import Any

import msgspec
import numpy as np
from scipy import ndimage  # type: ignore[import-untyped]  # scipy ships no type stubs

from vtpc.world import shapes
from vtpc.world.scenario_types import (
    ROBOT_FIELDS,
    Rect,
    RobotDefaults,
    RobotSpec,
    Scenario,
    ScenarioFile,
    Wall,
)

# --- TOML writer ---------------------------------------------------------------------------

_FAR = (-1e6, -1e6, 1e6, 1e6)  # bounds that never matter
_MAX_MISSES = 1000  # clutter: give up after this many rejected draws in a row
_TOP_ORDER = ("name", "description", "dt", "max_time", "seed", "bounds")
_TABLE_ARRAYS = ("robots", "rects", "walls", "circles", "movers")


def _scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)  # shortest round-tripping form; "1e-05" and "2.0" are valid TOML
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # JSON escapes are valid TOML basic strings
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_scalar(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as a TOML value")


def _table(d: dict[str, Any]) -> list[str]:
    return [f"{k} = {_scalar(v)}" for k, v in d.items() if v is not None]


def dumps(sf: ScenarioFile, *, omit_defaults: bool = False) -> str:
    """TOML text of a scenario file, fields in the order of DESIGN.md; ``loads`` reads it back
    to an equal ``ScenarioFile``. Fields left at ``None`` are omitted. ``omit_defaults``: the
    ``[robot]`` table keeps only values that differ from ``RobotDefaults()``, so the file
    names no planner and follows the loader's defaults as they change."""
    d: dict[str, Any] = msgspec.to_builtins(sf)
    lines = [f"{k} = {_scalar(d[k])}" for k in _TOP_ORDER if k in d]
    robot: dict[str, Any] = d["robot"]
    if omit_defaults:
        base = msgspec.to_builtins(RobotDefaults())
        robot = {k: v for k, v in robot.items() if v != base[k]}
    if robot or not omit_defaults:
        lines += ["", "[robot]", *_table(robot)]
    for key in _TABLE_ARRAYS:
        for item in d.get(key, []):
            lines += ["", f"[[{key}]]", *_table(item)]
    return "\n".join(lines) + "\n"


def to_file(sc: Scenario) -> ScenarioFile:
    """The ``ScenarioFile`` of a loaded scenario: robot defaults as they were filled in, and
    only the per-robot values that differ from the first robot's written per robot."""
    base = sc.robots[0] if sc.robots else None
    defaults = (
        RobotDefaults(**{f: getattr(base, f) for f in ROBOT_FIELDS}) if base else RobotDefaults()
    )
    robots = [
        RobotSpec(
            id=r.id,
            start=r.start,
            goal=r.goal,
            **{f: getattr(r, f) for f in ROBOT_FIELDS if getattr(r, f) != getattr(defaults, f)},
        )
        for r in sc.robots
    ]
    return ScenarioFile(
        name=sc.name,
        description=sc.description,
        dt=sc.dt,
        max_time=sc.max_time,
        seed=sc.seed,
        bounds=sc.bounds,
        robot=defaults,
        robots=robots,
        rects=list(sc.rects),
        walls=list(sc.walls),
        circles=list(sc.circles),
        movers=list(sc.movers),
    )


def _robot_defaults(max_wheel_speed: float, traffic: bool = False) -> RobotDefaults:
    return RobotDefaults(max_wheel_speed=max_wheel_speed, traffic=traffic)


def _r6(x: float) -> float:
    return round(float(x), 6)


# --- circle --------------------------------------------------------------------------------


def circle(
    robots: int,
    radius: float,
    *,
    name: str | None = None,
    margin: float = 1.5,
    max_wheel_speed: float = 0.5,
    seed: int = 0,
    max_time: float | None = None,
    traffic: bool = True,
) -> ScenarioFile:
    """``robots`` robots evenly spaced on a circle of ``radius`` [m] centred in a square room
    ``margin`` [m] wider than the circle on every side; robot k starts at angle 2πk/N facing
    the centre and drives to the antipodal point. ``traffic``: the robots run the fleet
    traffic rule (agents/traffic.py), without which swaps of 8 or more collide."""
    if robots < 1:
        raise ValueError(f"--robots must be >= 1, got {robots}")
    body = RobotDefaults().radius
    if not radius > 0:
        raise ValueError(f"--radius must be > 0 m, got {radius}")
    if robots > 1:
        spacing = 2 * radius * math.sin(math.pi / robots)  # chord between neighbours [m]
        need = 2 * body + 0.1
        if spacing < need:
            rmin = need / (2 * math.sin(math.pi / robots))
            raise ValueError(
                f"{robots} robots of radius {body} m do not fit on a circle of radius "
                f"{radius} m (neighbours {spacing:.2f} m apart); use --radius >= {rmin:.2f}"
            )
    c = radius + margin
    specs = []
    for k in range(robots):
        a = 2 * math.pi * k / robots
        x, y = c + radius * math.cos(a), c + radius * math.sin(a)
        gx, gy = c - radius * math.cos(a), c - radius * math.sin(a)
        heading = math.remainder(a + math.pi, math.tau)
        specs.append(RobotSpec(id=k, start=(_r6(x), _r6(y), _r6(heading)), goal=(_r6(gx), _r6(gy))))
    t = max_time if max_time is not None else _r6(max(60.0, 10 * 2 * radius / max_wheel_speed))
    return ScenarioFile(
        name=name or f"circle{robots}",
        description=f"{robots} robots on a circle of radius {radius} m swap to the antipodal "
        f"points (generated: vtpc-scenario circle --robots {robots} --radius {radius})",
        seed=seed,
        max_time=t,
        bounds=(0.0, 0.0, _r6(2 * c), _r6(2 * c)),
        robot=_robot_defaults(max_wheel_speed, traffic),
        robots=specs,
    )


# --- clutter -------------------------------------------------------------------------------


class _Grid:
    """Free cells (cell centres on a ``cell`` [m] grid) for a disc of radius ``body`` [m], so a
    candidate rectangle's effect on reachability costs one small clearance call."""

    def __init__(
        self, bounds: tuple[float, float, float, float], body: float, cell: float = 0.1
    ) -> None:
        x0, y0, x1, y1 = bounds
        self.x0, self.y0, self.cell, self.body = x0, y0, cell, body
        self.nx, self.ny = int((x1 - x0) / cell), int((y1 - y0) / cell)
        xs = x0 + (np.arange(self.nx) + 0.5) * cell
        ys = y0 + (np.arange(self.ny) + 0.5) * cell
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        self.centres = np.column_stack([gx.ravel(), gy.ravel()])
        room = shapes.build_static_map(bounds)
        self.free = (shapes.clearance(self.centres, body, room) > 0).reshape(self.nx, self.ny)

    def cell_of(self, p: tuple[float, float]) -> tuple[int, int]:
        i = int((p[0] - self.x0) / self.cell)
        j = int((p[1] - self.y0) / self.cell)
        return min(self.nx - 1, max(0, i)), min(self.ny - 1, max(0, j))

    def without(self, rect: Rect) -> np.ndarray:
        """The free mask with the cells ``rect`` blocks removed (the grid is not changed)."""
        corners = shapes.rect_corners(rect.center, rect.size, rect.angle)
        lo = corners.min(axis=0) - self.body - self.cell
        hi = corners.max(axis=0) + self.body + self.cell
        near = np.flatnonzero(np.all((self.centres >= lo) & (self.centres <= hi), axis=1))
        alone = shapes.build_static_map(_FAR, [(rect.center, rect.size, rect.angle)])
        blocked = near[shapes.clearance(self.centres[near], self.body, alone) <= 0]
        free = self.free.copy()
        free.ravel()[blocked] = False
        return free

    def connected(self, free: np.ndarray, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """True if the cells of ``a`` and ``b`` are joined through ``free`` cells (4-connected)."""
        s, g = self.cell_of(a), self.cell_of(b)
        if not (free[s] and free[g]):
            return False
        labels, _ = ndimage.label(free)
        return bool(labels[s] == labels[g])


def clutter(
    seed: int,
    obstacles: int,
    size: tuple[float, float],
    *,
    name: str | None = None,
    start: tuple[float, float] | None = None,
    goal: tuple[float, float] | None = None,
    keep_clear: float = 1.0,
    side: tuple[float, float] = (0.5, 1.8),
    max_wheel_speed: float = 0.5,
    max_time: float | None = None,
) -> ScenarioFile:
    """``obstacles`` random rectangles (sides in ``side`` [m], any angle) in a room of
    ``size`` = (W, H) [m]. The robot starts at ``start`` (default 1 m in from the lower-left
    corner) facing the goal (default 1 m in from the upper-right corner); no rectangle comes
    within ``keep_clear`` [m] of either disc, and the goal stays reachable."""
    w, h = size
    if not (w > 2 and h > 2):
        raise ValueError(f"--size must be at least 2 m x 2 m, got {w},{h}")
    if obstacles < 0:
        raise ValueError(f"--obstacles must be >= 0, got {obstacles}")
    s = start if start is not None else (1.0, 1.0)
    g = goal if goal is not None else (w - 1.0, h - 1.0)
    body = RobotDefaults().radius
    for what, (px, py) in (("start", s), ("goal", g)):
        if not (body < px < w - body and body < py < h - body):
            raise ValueError(f"the {what} ({px}, {py}) must lie inside the {w} x {h} m room")
    rng = np.random.default_rng(seed & 0xFFFF_FFFF_FFFF_FFFF)
    bounds = (0.0, 0.0, float(w), float(h))
    rects: list[Rect] = []
    keep = np.array([s, g], dtype=float)
    grid = _Grid(bounds, body)
    misses = 0  # draws in a row that could not be placed
    while len(rects) < obstacles:
        misses += 1
        if misses > _MAX_MISSES:
            raise ValueError(
                f"could place only {len(rects)} of {obstacles} rectangles in {w} x {h} m "
                f"keeping start and goal free and reachable; use fewer or a larger --size"
            )
        rw, rh = rng.uniform(*side, size=2)
        cx, cy = rng.uniform(0.0, w), rng.uniform(0.0, h)
        ang = rng.uniform(0.0, math.pi)
        cand = Rect(center=(_r6(cx), _r6(cy)), size=(_r6(rw), _r6(rh)), angle=_r6(ang))
        corners = shapes.rect_corners(cand.center, cand.size, cand.angle)
        if np.any(corners <= 0) or np.any(corners[:, 0] >= w) or np.any(corners[:, 1] >= h):
            continue  # keep rectangles inside the room
        # the rectangle alone, in a boundless room: the gap of the start and goal discs to it
        alone = shapes.build_static_map(_FAR, [(cand.center, cand.size, cand.angle)])
        if np.any(shapes.clearance(keep, np.full(2, body), alone) < keep_clear):
            continue
        free = grid.without(cand)
        if not grid.connected(free, s, g):
            continue
        grid.free = free
        rects.append(cand)
        misses = 0
    heading = math.atan2(g[1] - s[1], g[0] - s[0])
    t = max_time if max_time is not None else _r6(30.0 + 4 * math.dist(s, g) / max_wheel_speed)
    return ScenarioFile(
        name=name or f"clutter_s{seed}_m{obstacles}",
        description=f"{obstacles} random rectangles in a {w} x {h} m room, start and goal kept "
        f"free (generated: vtpc-scenario clutter --seed {seed} --obstacles {obstacles} "
        f"--size {w},{h})",
        seed=seed,
        max_time=t,
        bounds=bounds,
        robot=_robot_defaults(max_wheel_speed),
        robots=[
            RobotSpec(id=0, start=(_r6(s[0]), _r6(s[1]), _r6(heading)), goal=(_r6(g[0]), _r6(g[1])))
        ],
        rects=rects,
    )


# --- corridor ------------------------------------------------------------------------------


def corridor(
    *,
    length: float = 12.0,
    width: float = 1.2,
    robots: int = 1,
    room: float = 4.0,
    thickness: float = 0.2,
    name: str | None = None,
    max_wheel_speed: float = 0.5,
    max_time: float | None = None,
) -> ScenarioFile:
    """Two ``room`` [m] wide rooms joined by a straight corridor ``length`` [m] long with
    ``width`` [m] between the wall faces. Robot 0 drives from the left room to the right one;
    with ``robots=2`` robot 1 drives the other way (they meet head-on in the corridor)."""
    body = RobotDefaults().radius
    if not width > 2 * body:
        raise ValueError(f"--width must exceed the robot's diameter {2 * body} m, got {width}")
    if not length > 0:
        raise ValueError(f"--length must be > 0 m, got {length}")
    if robots not in (1, 2):
        raise ValueError(f"--robots must be 1 or 2, got {robots}")
    h = max(2 * room, width + 2 * thickness + 2.0)
    w = 2 * room + length
    yc = h / 2
    x0, x1 = room, room + length
    off = width / 2 + thickness / 2  # wall centre line from the corridor axis
    walls = [
        # the corridor's two sides, each closing its room's wall to the bounds
        Wall(
            points=[(x0, 0.0), (x0, _r6(yc - off)), (x1, _r6(yc - off)), (x1, 0.0)],
            thickness=thickness,
        ),
        Wall(
            points=[(x0, h), (x0, _r6(yc + off)), (x1, _r6(yc + off)), (x1, h)], thickness=thickness
        ),
    ]
    specs = [RobotSpec(id=0, start=(1.0, _r6(yc), 0.0), goal=(_r6(w - 1.0), _r6(yc)))]
    if robots == 2:
        specs.append(
            RobotSpec(
                id=1, start=(_r6(w - 1.0), _r6(yc + 0.01), _r6(math.pi)), goal=(1.0, _r6(yc + 0.01))
            )
        )
    t = max_time if max_time is not None else _r6(max(60.0, 6 * w / max_wheel_speed))
    return ScenarioFile(
        name=name or f"corridor_w{str(width).replace('.', 'p')}",
        description=f"a straight corridor {length} m long and {width} m wide between two rooms"
        f", {robots} robot(s) (generated: vtpc-scenario corridor --length {length} "
        f"--width {width} --robots {robots})",
        max_time=t,
        bounds=(0.0, 0.0, _r6(w), _r6(h)),
        robot=_robot_defaults(max_wheel_speed),
        robots=specs,
        walls=walls,
    )
