"""Scenario files (DESIGN.md, "Scenario files"): TOML decoded into the msgspec Structs of
``scenario_types.py``, filled in and validated.

Every error names the file, the field path and the problem, e.g.
``fig13.toml: $.robots[1].goal: Object missing required field `goal```. Decoding uses
``forbid_unknown_fields`` so a typo (``goall = ...``) fails loudly instead of being ignored.
Units: metres, radians, seconds.
"""

from __future__ import annotations

import importlib.resources
import math
import re
import tomllib
from pathlib import Path

import msgspec
import numpy as np

from vtpc.protocol import messages as msg
from vtpc.world import shapes
from vtpc.world.movers import check as check_movers
from vtpc.world.scenario_types import (
    ROBOT_FIELDS,
    Robot,
    RobotDefaults,
    Scenario,
    ScenarioFile,
)
from vtpc.world.sonar import P3DX_SONAR

_NAME = re.compile(r"[A-Za-z0-9_-]+")


class ScenarioError(ValueError):
    """A scenario that cannot run; the message is one line per problem, each naming
    the file and the field path."""


def builtin_dir() -> Path:
    return Path(str(importlib.resources.files("vtpc.world.scenarios")))


def builtin_names() -> list[str]:
    return sorted(p.stem for p in builtin_dir().glob("*.toml"))


def resolve(name_or_file: str) -> Path:
    """A built-in scenario name or a path to a TOML file."""
    p = Path(name_or_file)
    if p.suffix == ".toml" or p.exists():
        return p
    cand = builtin_dir() / f"{name_or_file}.toml"
    if cand.exists():
        return cand
    raise ScenarioError(
        f"{name_or_file}: no such scenario file or built-in (built-ins: "
        f"{', '.join(builtin_names())})"
    )


def load(name_or_file: str) -> Scenario:
    path = resolve(name_or_file)
    try:
        text = path.read_text()
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{path}: cannot read: not UTF-8 text ({e.reason})") from None
    return loads(text, str(path))


def loads(text: str, filename: str = "<string>") -> Scenario:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{filename}: not valid TOML: {e}") from None
    try:
        spec = msgspec.convert(raw, ScenarioFile, strict=True)
    except msgspec.ValidationError as e:
        raise ScenarioError(f"{filename}: {path_first(str(e))}") from None
    sc = _fill(spec, text)
    problems = validate(sc)
    if problems:
        raise ScenarioError("\n".join(f"{filename}: {p}" for p in problems))
    return sc


def path_first(message: str) -> str:
    """A msgspec ValidationError message with its field path first: "Expected `float`, got
    `str` - at `$.robots[0].start[1]`" -> "$.robots[0].start[1]: Expected `float`, ..."."""
    head, sep, where = message.rpartition(" - at ")
    if sep:
        return f"{where.strip('`')}: {head}"
    return f"$: {message}"


def _fill(spec: ScenarioFile, text: str) -> Scenario:
    d = spec.robot
    robots = [
        Robot(
            id=r.id,
            start=r.start,
            goal=r.goal,
            **{f: getattr(d, f) if (v := getattr(r, f)) is None else v for f in ROBOT_FIELDS},
        )
        for r in spec.robots
    ]
    return Scenario(
        name=spec.name,
        description=spec.description,
        dt=spec.dt,
        max_time=spec.max_time,
        seed=spec.seed,
        bounds=spec.bounds,
        robots=robots,
        rects=spec.rects,
        walls=spec.walls,
        circles=spec.circles,
        movers=spec.movers,
        source=text,
    )


def with_robot_fields(sc: Scenario, name: str | None = None, **values: object) -> Scenario:
    """``sc`` with ``values`` (``[robot]`` keys: ``sonar_model = "ray"``, ``replan``, ...) set
    on every robot and, if given, a new ``name``; checked as a file's would be (types, then
    ``validate``). ``source`` is emptied: the text it was read from no longer says what runs
    (``generate.dumps(generate.to_file(...))`` writes the new one)."""
    try:
        filled = msgspec.convert(
            {**msgspec.to_builtins(RobotDefaults()), **values}, RobotDefaults, strict=True
        )
    except msgspec.ValidationError as e:
        raise ScenarioError(f"{sc.name}: override {path_first(str(e))}") from None
    fields = {k: getattr(filled, k) for k in values}
    robots = [msgspec.structs.replace(r, **fields) for r in sc.robots]
    out = msgspec.structs.replace(sc, robots=robots, name=name or sc.name, source="")
    problems = validate(out)
    if problems:
        raise ScenarioError("\n".join(f"{sc.name}: override {p}" for p in problems))
    return out


def _finite(*xs: float) -> bool:
    return all(math.isfinite(x) for x in xs)


def validate(sc: Scenario) -> list[str]:
    """Semantic checks the type system cannot express; each message starts with its path."""
    out: list[str] = []
    if not _NAME.fullmatch(sc.name):
        out.append(f"$.name: {sc.name!r} must match [A-Za-z0-9_-]+")
    if not (sc.dt > 0 and _finite(sc.dt)):
        out.append(f"$.dt: must be a positive number of seconds, got {sc.dt}")
    if not (sc.max_time > 0 and _finite(sc.max_time)):
        out.append(f"$.max_time: must be positive, got {sc.max_time}")
    x0, y0, x1, y1 = sc.bounds
    if not (_finite(x0, y0, x1, y1) and x1 > x0 and y1 > y0):
        out.append(f"$.bounds: need xmin < xmax and ymin < ymax, got {list(sc.bounds)}")
        return out
    if not sc.robots:
        out.append("$.robots: a scenario needs at least one robot")
    seen: dict[int, int] = {}
    smap = shapes.StaticMap.from_scenario(sc)
    for i, r in enumerate(sc.robots):
        at = f"$.robots[{i}]"
        if r.id < 0:
            out.append(f"{at}.id: must be >= 0, got {r.id}")
        if r.id in seen:
            out.append(f"{at}.id: id {r.id} is already used by $.robots[{seen[r.id]}]")
        seen.setdefault(r.id, i)
        for field, val in (
            ("radius", r.radius),
            ("wheel_base", r.wheel_base),
            ("max_wheel_speed", r.max_wheel_speed),
            ("sonar_range", r.sonar_range),
            ("goal_tolerance", r.goal_tolerance),
        ):
            if not (val > 0 and _finite(val)):
                out.append(f"{at}.{field}: must be positive, got {val}")
        out.extend(_check_models(r, at))
        if not _finite(*r.start, *r.goal):
            out.append(f"{at}: start and goal must be finite numbers")
            continue
        for field, (px, py) in (("start", r.start[:2]), ("goal", r.goal)):
            if not (x0 < px < x1 and y0 < py < y1):
                out.append(f"{at}.{field}: ({px}, {py}) is outside the bounds {list(sc.bounds)}")
        if r.radius > 0:
            gap = shapes.clearance(
                np.array([r.start[:2]]),
                np.array([r.radius]),
                smap,
                np.zeros((0, 3)),
                np.zeros(0, dtype=int),
            )[0]
            if gap < 0:
                out.append(
                    f"{at}.start: the robot starts inside an obstacle (overlap {-gap:.3f} m)"
                )
    for i, ri in enumerate(sc.robots):
        for j in range(i + 1, len(sc.robots)):
            rj = sc.robots[j]
            d = math.dist(ri.start[:2], rj.start[:2])
            if d < ri.radius + rj.radius:
                out.append(f"$.robots[{j}].start: overlaps robot {ri.id} at the start")
    for i, mv in enumerate(sc.movers):
        at = f"$.movers[{i}]"
        if not (mv.radius > 0 and mv.max_speed >= 0):
            out.append(f"{at}: radius must be > 0 and max_speed >= 0")
        if mv.motion == "random" and mv.area is None:
            out.append(f"{at}.area: required when motion = 'random'")
        if mv.motion == "waypoints" and len(mv.waypoints) < 1:
            out.append(f"{at}.waypoints: required when motion = 'waypoints'")
    for i, w in enumerate(sc.walls):
        if len(w.points) < 2:
            out.append(f"$.walls[{i}].points: a wall needs at least two points")
    if not out:
        out.extend(check_movers(sc.movers, smap))
    return out


def _check_models(r: Robot, at: str) -> list[str]:
    """The dynamics and sonar fields of robot ``r`` at path ``at``."""
    out: list[str] = []
    for field, val in (
        ("max_accel", r.max_accel),
        ("max_decel", r.max_decel),
        ("max_rot_accel", r.max_rot_accel),
    ):
        if not (val > 0 and _finite(val)):
            out.append(f"{at}.{field}: must be a positive acceleration, got {val}")
    if r.sonar_model == "cone" and not (0 < r.beam_width < math.pi):
        out.append(
            f"{at}.beam_width: a cone needs 0 < beam_width < pi rad (0.5236 = 30 deg), "
            f"got {r.beam_width}"
        )
    if r.sonar_model == "ray" and not (r.beam_width >= 0 and _finite(r.beam_width)):
        out.append(f"{at}.beam_width: must be >= 0 (a ray ignores it), got {r.beam_width}")
    if not (r.range_noise >= 0 and _finite(r.range_noise)):
        out.append(f"{at}.range_noise: must be a std >= 0 m, got {r.range_noise}")
    if not 0 <= r.miss_prob <= 1:
        out.append(f"{at}.miss_prob: must be a probability in [0, 1], got {r.miss_prob}")
    return out


def task_for(sc: Scenario, i: int, planner: str | None = None) -> msg.Task:
    """The ``Task`` for robot index ``i``: everything its agent may know (DESIGN.md), the
    world's answer on ``srv/task/K`` (the world adds the binding key). ``planner`` overrides the
    scenario's."""
    r = sc.robots[i]
    return msg.Task(
        robot=r.id,
        start=r.start,
        goal=r.goal,
        radius=r.radius,
        wheel_base=r.wheel_base,
        max_wheel_speed=r.max_wheel_speed,
        sonar_poses=[(p[0], p[1], p[2]) for p in P3DX_SONAR.tolist()],
        sonar_range=r.sonar_range,
        dt=sc.dt,
        goal_tolerance=r.goal_tolerance,
        scenario=sc.name,
        planner=planner or r.planner,
        params=msg.PlannerParams(
            perception_radius=r.sonar_range,
            traffic=r.traffic,
            traffic_seed=sc.seed,
            replan=r.replan,
            governor=r.governor,
        ),
        dynamics=r.dynamics,
        max_accel=r.max_accel,
        max_decel=r.max_decel,
        max_rot_accel=r.max_rot_accel,
        sonar_model=r.sonar_model,
        beam_width=r.beam_width,
        bounds=sc.bounds,
    )
