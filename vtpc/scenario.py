"""Scenarios in code: load one, change it, write it back (``vtpc.scenario``).

    sc = vtpc.scenario.load("fig13_crossing")            # a built-in name or a TOML file
    sc = vtpc.scenario.loads(text)                       # TOML text
    wider = vtpc.scenario.replace(sc, bounds=(0.0, 0.0, 30.0, 20.0))
    boxed = vtpc.scenario.replace(sc, rects=[*sc.rects, Rect(center=(9.0, 9.0), size=(1.0, 1.0))])
    slow = vtpc.scenario.apply_overrides(sc, {"robot.max_wheel_speed": 0.3})
    text = vtpc.scenario.dumps(slow)                     # what vtpc-world --scenario reads

A scenario is a frozen msgspec Struct (world/scenario.py): every change makes a new one,
checked as a file's would be. The format, its units and defaults: DESIGN.md, "Scenario files".
"""

from __future__ import annotations

from typing import Any, TypeVar, cast

import msgspec

from vtpc.overrides import apply_overrides
from vtpc.world.scenario import ScenarioError, builtin_names, load, loads, validate
from vtpc.world.scenario_types import Circle, Mover, Rect, Robot, Scenario, Wall

__all__ = [
    "Circle",
    "Mover",
    "Rect",
    "Robot",
    "Scenario",
    "ScenarioError",
    "Wall",
    "apply_overrides",
    "dumps",
    "load",
    "loads",
    "names",
    "replace",
]

S = TypeVar("S", bound=msgspec.Struct)


def names() -> list[str]:
    """The built-in scenarios' names (``vtpc-scenario list``)."""
    return builtin_names()


def replace(obj: S, **changes: Any) -> S:
    """``obj`` (a Scenario, Robot, Rect, Wall, Circle or Mover) with ``changes``; a Scenario
    is checked as a file's would be (ScenarioError: one line per problem, with its field path)
    and loses its ``source``, the text it was read from, which no longer says what runs."""
    if not isinstance(obj, Scenario):
        return msgspec.structs.replace(obj, **changes)
    try:
        out = msgspec.convert(
            msgspec.to_builtins(msgspec.structs.replace(obj, **{**changes, "source": ""})),
            Scenario,
            strict=True,
        )
    except msgspec.ValidationError as e:
        raise ScenarioError(f"{obj.name}: replace: {e}") from None
    problems = validate(out)
    if problems:
        raise ScenarioError("\n".join(f"{obj.name}: replace: {p}" for p in problems))
    return cast(S, out)  # obj is a Scenario on this branch, so S is


def dumps(sc: Scenario) -> str:
    """The TOML text of ``sc``, which ``loads`` reads back to an equal scenario."""
    from vtpc.world import generate  # imports scipy: only when a scenario is written

    return generate.dumps(generate.to_file(sc))
