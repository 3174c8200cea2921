"""Scenario files (DESIGN.md, "Scenario files"): TOML decoded into the msgspec Structs of
``scenario_types.py``, filled in and validated.

Every error names the file, the field path and the problem, e.g.
``fig13.toml: $.robots[1].goal: Object missing required field `goal```. Decoding uses
``forbid_unknown_fields`` so a typo (``goall = ...``) fails loudly instead of being ignored;
the checks beyond the types are ``scenario_checks.validate``. Units: metres, radians,
seconds. The format, field by field: docs/scenarios.md.
"""

from __future__ import annotations

import importlib.resources
import tomllib
from pathlib import Path

import msgspec

from vtpc.protocol import messages as msg
from vtpc.world import generate
from vtpc.world.scenario_checks import validate as validate  # its old home: callers import it
from vtpc.world.scenario_types import (
    ROBOT_FIELDS,
    Robot,
    RobotDefaults,
    Scenario,
    ScenarioFile,
)
from vtpc.world.sonar import P3DX_SONAR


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


def with_run_fields(
    sc: Scenario, *, seed: int | None = None, max_time: float | None = None
) -> Scenario:
    """``sc`` with its top-level ``seed`` and ``max_time`` [s] replaced where given (the
    world's ``--seed`` and ``--max-time``), checked as a file's would be. ``source`` is the
    TOML of the result (``generate.dumps``), so the record's scenario.toml and the
    ``srv/scenario`` answer say what runs; with neither given, ``sc`` itself."""
    changes = {k: v for k, v in (("seed", seed), ("max_time", max_time)) if v is not None}
    if not changes:
        return sc
    out = msgspec.structs.replace(sc, **changes)
    problems = validate(out)
    if problems:
        raise ScenarioError("\n".join(f"{sc.name}: override {p}" for p in problems))
    return msgspec.structs.replace(out, source=generate.dumps(generate.to_file(out)))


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
