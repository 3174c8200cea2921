"""The checks a scenario passes before it runs, beyond what its types say (world/scenario.py
decodes the types): every value in range, every start and goal in the room and clear.

``validate(sc)`` returns one line per problem, each starting with its field path:
``$.circles[0].radius: must be > 0, got -1``; the loader puts the file name in front. The
numbers are checked first (finite, signs, the room's extent); only a scenario whose numbers
are all sane has its geometry built (``StaticMap``) for the checks that need it — a start
inside an obstacle, a mover that cannot move as written (``movers.check``) — so no value,
however wrong, reaches the geometry code and fails there with a traceback.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence

import numpy as np

from vtpc.world import shapes
from vtpc.world.movers import check as check_movers
from vtpc.world.scenario_types import Robot, Scenario

_NAME = re.compile(r"[A-Za-z0-9_-]+")
MAX_EXTENT = 10_000.0  # [m] largest room side (a room, not a continent: grids stay finite)
MAX_SPEED = 100.0  # [m/s] fastest robot wheel or mover (faster than any ground robot)
MAX_DT = 10.0  # [s] longest control pulse
MAX_ID = 2**31 - 1  # largest robot id (ids travel as msgpack ints and in key expressions)
SEED_RANGE = (-(2**63), 2**63 - 1)  # a seed is a 64-bit integer (it travels in each Task)


def num(v: float) -> str:
    """A number as a message shows it: ``-1`` for -1.0, ``0.25``, ``nan``, ``inf``."""
    if isinstance(v, float) and math.isfinite(v) and v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return repr(v)


def _finite(*xs: float) -> bool:
    return all(math.isfinite(x) for x in xs)


def positive(at: str, v: float, most: float = math.inf) -> list[str]:
    """``v`` at path ``at`` must be a finite number > 0 (and at most ``most``)."""
    if not (v > 0 and _finite(v)):
        return [f"{at}: must be > 0, got {num(v)}"]
    return [] if v <= most else [f"{at}: must be at most {num(most)}, got {num(v)}"]


def non_negative(at: str, v: float, most: float = math.inf) -> list[str]:
    """``v`` at path ``at`` must be a finite number >= 0 (and at most ``most``)."""
    if not (v >= 0 and _finite(v)):
        return [f"{at}: must be >= 0, got {num(v)}"]
    return [] if v <= most else [f"{at}: must be at most {num(most)}, got {num(v)}"]


def finite(at: str, xs: Iterable[float]) -> list[str]:
    """Every coordinate at path ``at`` (a point, a pose, a box) must be a finite number."""
    vals = list(xs)
    if _finite(*vals):
        return []
    return [f"{at}: must be finite numbers, got [{', '.join(num(x) for x in vals)}]"]


def validate(sc: Scenario) -> list[str]:
    """Semantic checks the type system cannot express; each message starts with its path."""
    out = _top(sc)
    if any(p.startswith("$.bounds") for p in out):
        return out  # nothing can be placed in a room that is not one
    static = _static(sc)
    out += _robots(sc) + static + _movers(sc)
    if static:
        return out  # the map cannot be built from these numbers
    smap = shapes.StaticMap.from_scenario(sc)
    out += _starts_clear(sc, smap)
    if not out:
        out += check_movers(sc.movers, smap)
    return out


def _sane(r: Robot) -> bool:
    """Robot ``r``'s disc can be placed: a finite start and a radius in range."""
    return _finite(*r.start) and 0 < r.radius <= MAX_EXTENT


def _top(sc: Scenario) -> list[str]:
    out: list[str] = []
    if not _NAME.fullmatch(sc.name):
        out.append(f"$.name: {sc.name!r} must match [A-Za-z0-9_-]+")
    if not (sc.dt > 0 and _finite(sc.dt)):
        out.append(f"$.dt: must be a positive number of seconds, got {num(sc.dt)}")
    elif sc.dt > MAX_DT:
        out.append(f"$.dt: must be at most {num(MAX_DT)} s, got {num(sc.dt)}")
    if not (sc.max_time > 0 and _finite(sc.max_time)):
        out.append(f"$.max_time: must be positive, got {num(sc.max_time)}")
    if not SEED_RANGE[0] <= sc.seed <= SEED_RANGE[1]:
        out.append(f"$.seed: must be a 64-bit integer, got {sc.seed}")
    x0, y0, x1, y1 = sc.bounds
    if not (_finite(x0, y0, x1, y1) and x1 > x0 and y1 > y0):
        out.append(f"$.bounds: need xmin < xmax and ymin < ymax, got {list(sc.bounds)}")
    elif max(abs(x0), abs(y0), abs(x1), abs(y1)) > MAX_EXTENT:
        out.append(f"$.bounds: every coordinate must be within +-{num(MAX_EXTENT)} m")
    if not sc.robots:
        out.append("$.robots: a scenario needs at least one robot")
    return out


def _robots(sc: Scenario) -> list[str]:
    out: list[str] = []
    seen: dict[int, int] = {}
    for i, r in enumerate(sc.robots):
        at = f"$.robots[{i}]"
        if not 0 <= r.id <= MAX_ID:
            out.append(f"{at}.id: must be in 0..{MAX_ID}, got {r.id}")
        if r.id in seen:
            out.append(f"{at}.id: id {r.id} is already used by $.robots[{seen[r.id]}]")
        seen.setdefault(r.id, i)
        for field in ("radius", "wheel_base", "max_wheel_speed", "sonar_range", "goal_tolerance"):
            v = getattr(r, field)
            if not (v > 0 and _finite(v)):
                out.append(f"{at}.{field}: must be positive, got {num(v)}")
            elif v > (limit := MAX_SPEED if field == "max_wheel_speed" else MAX_EXTENT):
                out.append(f"{at}.{field}: must be at most {num(limit)}, got {num(v)}")
        out += _models(r, at)
        if not r.planner:
            out.append(f"{at}.planner: must name a planner")
        if not _finite(*r.start, *r.goal):
            out.append(f"{at}: start and goal must be finite numbers")
            continue
        for field, p in (("start", r.start[:2]), ("goal", r.goal)):
            out += _inside(f"{at}.{field}", p, sc.bounds)
    return out


def _models(r: Robot, at: str) -> list[str]:
    """The dynamics and sonar fields of robot ``r`` at path ``at``."""
    out: list[str] = []
    for field in ("max_accel", "max_decel", "max_rot_accel"):
        v = getattr(r, field)
        if not (v > 0 and _finite(v)):
            out.append(f"{at}.{field}: must be a positive acceleration, got {num(v)}")
    if r.sonar_model == "cone" and not (0 < r.beam_width < math.pi):
        out.append(
            f"{at}.beam_width: a cone needs 0 < beam_width < pi rad (0.5236 = 30 deg), "
            f"got {num(r.beam_width)}"
        )
    if r.sonar_model == "ray" and not (r.beam_width >= 0 and _finite(r.beam_width)):
        out.append(f"{at}.beam_width: must be >= 0 (a ray ignores it), got {num(r.beam_width)}")
    if not (r.range_noise >= 0 and _finite(r.range_noise)):
        out.append(f"{at}.range_noise: must be a std >= 0 m, got {num(r.range_noise)}")
    if not 0 <= r.miss_prob <= 1:
        out.append(f"{at}.miss_prob: must be a probability in [0, 1], got {num(r.miss_prob)}")
    return out


def _inside(at: str, p: Sequence[float], bounds: Sequence[float]) -> list[str]:
    x0, y0, x1, y1 = bounds
    px, py = p[0], p[1]
    if x0 < px < x1 and y0 < py < y1:
        return []
    return [f"{at}: ({num(px)}, {num(py)}) is outside the bounds {list(bounds)}"]


def _static(sc: Scenario) -> list[str]:
    """Rectangles, walls and circles: finite coordinates, sizes of the right sign."""
    out: list[str] = []
    for i, rect in enumerate(sc.rects):
        at = f"$.rects[{i}]"
        out += finite(f"{at}.center", rect.center)
        for k, v in enumerate(rect.size):
            out += positive(f"{at}.size[{k}]", v, 2 * MAX_EXTENT)
        if not _finite(rect.angle):
            out.append(f"{at}.angle: must be a finite number of radians, got {num(rect.angle)}")
    for i, w in enumerate(sc.walls):
        at = f"$.walls[{i}]"
        if len(w.points) < 2:
            out.append(f"{at}.points: a wall needs at least two points")
        for k, p in enumerate(w.points):
            out += finite(f"{at}.points[{k}]", p)
        out += non_negative(f"{at}.thickness", w.thickness, MAX_EXTENT)
    for i, c in enumerate(sc.circles):
        at = f"$.circles[{i}]"
        out += finite(f"{at}.center", c.center)
        out += positive(f"{at}.radius", c.radius, MAX_EXTENT)
    centres = [(f"$.rects[{i}]", r.center) for i, r in enumerate(sc.rects)]
    centres += [(f"$.circles[{i}]", c.center) for i, c in enumerate(sc.circles)]
    for at, centre in centres:
        if _finite(*centre) and max(map(abs, centre)) > MAX_EXTENT * 2:
            out.append(f"{at}.center: must be within +-{num(MAX_EXTENT * 2)} m")
    for i, w in enumerate(sc.walls):
        if any(_finite(*p) and max(map(abs, p)) > MAX_EXTENT * 2 for p in w.points):
            out.append(f"$.walls[{i}].points: must be within +-{num(MAX_EXTENT * 2)} m")
    return out


def _movers(sc: Scenario) -> list[str]:
    """Each mover's numbers: radius and speed, and start, area and way-points in the room
    (a way-point far outside would make its leg endless to sample)."""
    out: list[str] = []
    for i, mv in enumerate(sc.movers):
        at = f"$.movers[{i}]"
        out += positive(f"{at}.radius", mv.radius, MAX_EXTENT)
        out += non_negative(f"{at}.max_speed", mv.max_speed, MAX_SPEED)
        bad = finite(f"{at}.start", mv.start)
        out += bad or _inside(f"{at}.start", mv.start, sc.bounds)
        if mv.motion == "random" and mv.area is None:
            out.append(f"{at}.area: required when motion = 'random'")
        if mv.area is not None:
            ax0, ay0, ax1, ay1 = mv.area
            if not (_finite(ax0, ay0, ax1, ay1) and ax1 > ax0 and ay1 > ay0):
                out.append(f"{at}.area: need xmin < xmax and ymin < ymax, got {list(mv.area)}")
        if mv.motion == "waypoints" and len(mv.waypoints) < 1:
            out.append(f"{at}.waypoints: required when motion = 'waypoints'")
        for k, p in enumerate(mv.waypoints):
            bad = finite(f"{at}.waypoints[{k}]", p)
            out += bad or _inside(f"{at}.waypoints[{k}]", p, sc.bounds)
    return out


def _starts_clear(sc: Scenario, smap: shapes.StaticMap) -> list[str]:
    """No robot starts inside an obstacle or overlapping another robot."""
    out: list[str] = []
    for i, r in enumerate(sc.robots):
        if not _sane(r):
            continue
        gap = shapes.clearance(
            np.array([r.start[:2]]),
            np.array([r.radius]),
            smap,
            np.zeros((0, 3)),
            np.zeros(0, dtype=int),
        )[0]
        if gap < 0:
            out.append(
                f"$.robots[{i}].start: the robot starts inside an obstacle (overlap {-gap:.3f} m)"
            )
    placed = [(i, r) for i, r in enumerate(sc.robots) if _sane(r)]
    for k, (_, ri) in enumerate(placed):
        for j, rj in placed[k + 1 :]:
            if math.dist(ri.start[:2], rj.start[:2]) < ri.radius + rj.radius:
                out.append(f"$.robots[{j}].start: overlaps robot {ri.id} at the start")
    return out
