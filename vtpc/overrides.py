"""Scenario overrides by dotted path: the one form the API and the sweeps share.

``{"robot.max_wheel_speed": 0.3}`` sets a ``[robot]`` key on every robot (per-robot values
in ``[[robots]]`` included); ``{"max_time": 60}`` sets a top-level key (``dt``, ``max_time``,
``seed``, ``bounds``, ...). The same paths as ``vtpc-bench sweep --set
robot.max_wheel_speed=0.3,0.5`` and ``vtpc.run(sc, **{"robot.max_wheel_speed": 0.3})``; as a
Python keyword a double underscore stands for the dot (``robot__max_wheel_speed=0.3``).

A value may be given as text, as it comes from a command line (``"0.3"``, ``"true"``,
``"ray"``): it is converted to the field's type, and the result is checked as a file's
would be. Every error is a ``ScenarioError`` naming the scenario and the path.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import msgspec

from vtpc.world.scenario import ScenarioError, validate, with_robot_fields
from vtpc.world.scenario_types import RobotDefaults, Scenario, ScenarioFile

_ROBOT = {f.name: f.type for f in msgspec.structs.fields(RobotDefaults)}
_TOP = {
    f.name: f.type
    for f in msgspec.structs.fields(ScenarioFile)
    if f.name not in ("robot", "robots")  # robot.KEY here; robots: build a Scenario in code
}


def path_of(key: str) -> str:
    """The dotted path a Python keyword spells: ``robot__max_wheel_speed`` ->
    ``robot.max_wheel_speed``."""
    return key.replace("__", ".")


def known_paths() -> list[str]:
    """Every path an override may set."""
    return [*_TOP, *(f"robot.{k}" for k in _ROBOT)]


def _convert(sc: Scenario, path: str, value: object, typ: Any) -> Any:
    try:
        return msgspec.convert(value, typ, strict=False)  # lax: "0.3" -> 0.3 from a CLI
    except msgspec.ValidationError as e:
        raise ScenarioError(f"{sc.name}: override {path}: {e}") from None


def apply_overrides(sc: Scenario, overrides: Mapping[str, object]) -> Scenario:
    """``sc`` with each ``path: value`` of ``overrides`` set (see the module docstring);
    ``sc`` itself when there is none. ScenarioError for an unknown path, a value of the wrong
    type, or a scenario the values make invalid (a robot starting outside new bounds)."""
    top: dict[str, Any] = {}
    robot: dict[str, Any] = {}
    for key, value in overrides.items():
        path = path_of(key)
        head, dot, field = path.partition(".")
        if dot and head == "robot" and field in _ROBOT:
            robot[field] = _convert(sc, path, value, _ROBOT[field])
        elif not dot and head in _TOP:
            top[head] = _convert(sc, path, value, _TOP[head])
        else:
            raise ScenarioError(
                f"{sc.name}: override {key!r}: no such setting; known: {', '.join(known_paths())}"
            )
    out = with_robot_fields(sc, **robot) if robot else sc
    if top:
        out = msgspec.structs.replace(out, **top, source="")
        problems = validate(out)
        if problems:
            raise ScenarioError("\n".join(f"{sc.name}: override {p}" for p in problems))
    return out
