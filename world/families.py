"""The scenario families of ``vtpc-bench suite`` (issue 12): one seeded generator per family.

``scenario(family, seed)`` returns a ``ScenarioFile`` (what ``world.scenario.loads`` reads),
``text(family, seed)`` its TOML. Pure: no files, no clock; randomness only from the seed.
The families (their layouts and parameter ranges are in world/layouts.py): ``clutter``,
``door``, ``door_swap``, ``trap_u``, ``trap_l``, ``trap_c``, ``slalom``, ``corridor``,
``circle``, ``movers``, ``mixed``.

Every layout is then mirrored and/or transposed (one of the 8 symmetries of the rectangle,
drawn from the seed), so travel runs along +-x or +-y.

A scenario is kept only if ``check`` finds nothing: every start and goal disc keeps
``MARGIN`` from the static map, from the other starts (goals) and from every mover's start,
and every goal is reachable from its start on a ``CELL`` grid of the static map inflated by
the robot radius + ``INFLATE`` (4-connected components, i.e. a breadth-first flood). Else the
family draws again with the next sub-seed (``SeedSequence([seed, crc32(family), attempt])``),
so the result is still a function of the family and the seed alone.

What a generated file leaves out: no planner (the loader's default applies) and no robot
dynamics or sonar fields (their defaults apply). ``max_time`` is 3 x the longest straight
line / 0.5 m/s + 60 s.
"""

from __future__ import annotations

import math
import zlib

import numpy as np
from msgspec.structs import replace
from scipy import ndimage  # type: ignore[import-untyped]  # scipy ships no type stubs

from vtpc.protocol.types import Point
from vtpc.world import generate, shapes
from vtpc.world.layouts import FAMILIES, Layout
from vtpc.world.placement import MARGIN, Retry, r4
from vtpc.world.scenario import ScenarioError, loads
from vtpc.world.scenario_types import RobotSpec, Scenario, ScenarioFile

__all__ = ["FAMILIES", "MARGIN", "check", "reachable", "scenario", "text"]

INFLATE = 0.05  # [m] reachability: the map grown by the robot radius + this
CELL = 0.1  # [m] reachability grid
SPEED = 0.5  # [m/s] max_time assumes this speed (the paper's)
ATTEMPTS = 60  # sub-seeds tried before a family gives up
_MASK = 0xFFFF_FFFF_FFFF_FFFF  # negative seeds map to distinct entropy


# --- the public entry points ---------------------------------------------------------------


def scenario(family: str, seed: int) -> ScenarioFile:
    """The scenario of ``family`` for ``seed``: valid (``check``) and a function of the seed."""
    try:
        gen = FAMILIES[family]
    except KeyError:
        raise ValueError(
            f"unknown scenario family {family!r}; families: {', '.join(FAMILIES)}"
        ) from None
    last = "no draw"
    for attempt in range(ATTEMPTS):
        rng = np.random.default_rng([seed & _MASK, zlib.crc32(family.encode()), attempt])
        try:
            layout = _symmetry(gen(rng), rng)
        except Retry as e:
            last = str(e)
            continue
        sf = _to_file(family, seed, layout)
        try:
            problems = check(loads(generate.dumps(sf, omit_defaults=True), sf.name))
        except ScenarioError as e:
            problems = str(e).splitlines()
        if not problems:
            return sf
        last = problems[0]
    raise RuntimeError(f"{family} seed {seed}: no valid draw in {ATTEMPTS} tries ({last})")


def text(family: str, seed: int) -> str:
    """TOML of ``scenario(family, seed)``, naming no planner and no robot settings."""
    return generate.dumps(scenario(family, seed), omit_defaults=True)


def _to_file(family: str, seed: int, lay: Layout) -> ScenarioFile:
    longest = max(math.dist(s[:2], g) for s, g in lay.robots)
    w, h = lay.size
    return ScenarioFile(
        name=f"{family}_s{seed}",
        description=f"suite family {family}, seed {seed}: {lay.note} (generated: "
        f"vtpc-scenario family {family} --seed {seed})",
        seed=seed,
        max_time=r4(3 * longest / SPEED + 60.0, 1),
        bounds=(0.0, 0.0, r4(w), r4(h)),
        robots=[
            RobotSpec(id=k, start=(r4(s[0]), r4(s[1]), r4(s[2])), goal=(r4(g[0]), r4(g[1])))
            for k, (s, g) in enumerate(lay.robots)
        ],
        rects=lay.rects,
        walls=lay.walls,
        circles=lay.circles,
        movers=lay.movers,
    )


# --- validity ------------------------------------------------------------------------------


def free_grid(sc: Scenario, cell: float = CELL) -> tuple[np.ndarray, np.ndarray]:
    """Cell-centre free mask (nx, ny) of the static map grown by the largest robot radius +
    ``INFLATE`` [m], and its 4-connected component labels (0 = blocked)."""
    x0, y0, x1, y1 = sc.bounds
    nx, ny = max(1, int((x1 - x0) / cell)), max(1, int((y1 - y0) / cell))
    gx, gy = np.meshgrid(
        x0 + (np.arange(nx) + 0.5) * cell, y0 + (np.arange(ny) + 0.5) * cell, indexing="ij"
    )
    centres = np.column_stack([gx.ravel(), gy.ravel()])
    grow = max(r.radius for r in sc.robots) + INFLATE
    free = (shapes.clearance(centres, grow, shapes.StaticMap.from_scenario(sc)) > 0).reshape(nx, ny)
    labels, _ = ndimage.label(free)
    return free, labels


def reachable(sc: Scenario, cell: float = CELL) -> list[bool]:
    """Per robot: its goal cell is joined to its start cell through free cells (``free_grid``)."""
    free, labels = free_grid(sc, cell)
    x0, y0 = sc.bounds[0], sc.bounds[1]
    nx, ny = free.shape

    def at(p: tuple[float, ...]) -> tuple[int, int]:
        i, j = int((p[0] - x0) / cell), int((p[1] - y0) / cell)
        return min(nx - 1, max(0, i)), min(ny - 1, max(0, j))

    out = []
    for r in sc.robots:
        s, g = at(r.start), at(r.goal)
        out.append(bool(free[s] and free[g] and labels[s] == labels[g]))
    return out


def check(sc: Scenario) -> list[str]:
    """Why ``sc`` is not a fair suite scenario, one line per problem; empty when it is."""
    out: list[str] = []
    smap = shapes.StaticMap.from_scenario(sc)
    radii = np.array([r.radius for r in sc.robots])
    movers = np.array([(*mv.start, mv.radius) for mv in sc.movers]).reshape(-1, 3)
    for what, pts in (
        ("start", np.array([r.start[:2] for r in sc.robots])),
        ("goal", np.array([r.goal for r in sc.robots])),
    ):
        gap = shapes.clearance(pts, radii, smap)
        for k, r in enumerate(sc.robots):
            if gap[k] < MARGIN:
                out.append(f"robot {r.id}: {what} {gap[k]:.2f} m from the static map")
            for j in range(k + 1, len(sc.robots)):
                d = math.dist(pts[k], pts[j]) - radii[k] - radii[j]
                if d < MARGIN:
                    out.append(f"robots {r.id}, {sc.robots[j].id}: {what}s {d:.2f} m apart")
            for j, (mx, my, mr) in enumerate(movers.tolist()):
                d = math.dist(pts[k], (mx, my)) - radii[k] - mr
                if d < MARGIN:
                    out.append(f"robot {r.id}: {what} {d:.2f} m from mover {j}'s start")
    for r, ok in zip(sc.robots, reachable(sc), strict=True):
        if not ok:
            out.append(f"robot {r.id}: goal not reachable from the start")
    return out


def _symmetry(lay: Layout, rng: np.random.Generator) -> Layout:
    """``lay`` under one of the rectangle's 8 symmetries (mirror x, mirror y, transpose)."""
    fx, fy, tr = (bool(b) for b in rng.integers(0, 2, 3))
    w, h = lay.size

    def p(q: Point) -> Point:
        x, y = (w - q[0] if fx else q[0]), (h - q[1] if fy else q[1])
        return (r4(y), r4(x)) if tr else (r4(x), r4(y))

    def ang(a: float) -> float:
        c, s = math.cos(a), math.sin(a)
        c, s = (-c if fx else c), (-s if fy else s)
        return r4(math.atan2(c, s) if tr else math.atan2(s, c))

    def area(a: tuple[float, float, float, float] | None) -> tuple[float, float, float, float]:
        assert a is not None
        (ax, ay), (bx, by) = p((a[0], a[1])), p((a[2], a[3]))
        return (min(ax, bx), min(ay, by), max(ax, bx), max(ay, by))

    return Layout(
        size=(h, w) if tr else (w, h),
        robots=[((*p(s[:2]), ang(s[2])), p(g)) for s, g in lay.robots],
        note=lay.note,
        rects=[replace(r, center=p(r.center), angle=ang(r.angle) % math.pi) for r in lay.rects],
        walls=[replace(wl, points=[p(q) for q in wl.points]) for wl in lay.walls],
        circles=[replace(c, center=p(c.center)) for c in lay.circles],
        movers=[
            replace(
                mv,
                start=p(mv.start),
                area=area(mv.area) if mv.area is not None else None,
                waypoints=[p(q) for q in mv.waypoints],
            )
            for mv in lay.movers
        ],
    )
