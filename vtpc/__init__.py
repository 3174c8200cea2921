"""vtpc's Python API: run a scenario and get its per-robot results back.

    import vtpc

    result = vtpc.run("fig13_crossing", planner="vtpc")        # in-process lockstep, ~1 s
    result = vtpc.run("fig13_crossing", distributed=True)       # world + agent processes
    result = vtpc.run(sc, seed=3, **{"robot.max_wheel_speed": 0.3})
    result.all_reached, result.rows(), result.to_pandas()

``run`` (vtpc/api.py) returns a ``RunResult`` (vtpc/result.py); ``vtpc.scenario`` loads,
changes and writes scenarios; ``apply_overrides`` (vtpc/overrides.py) changes one by dotted
paths, the form ``vtpc-bench sweep --set robot.max_wheel_speed=0.3`` uses.

This package is also the namespace of the installed folders (``vtpc.world``, ``vtpc.agents``,
``vtpc.protocol``, ``vtpc.tools``: see pyproject.toml), so every world and agent process
imports this file first: it imports nothing until a name is asked for (PEP 562).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vtpc import scenario
    from vtpc.api import run
    from vtpc.overrides import apply_overrides
    from vtpc.result import Collision, Event, Reached, RobotRow, RunResult
    from vtpc.world.scenario import ScenarioError
    from vtpc.world.scenario_types import Scenario

__all__ = [
    "Collision",
    "Event",
    "Reached",
    "RobotRow",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "apply_overrides",
    "run",
    "scenario",
]

# public name -> the module that defines it
_HOME = {
    "run": "vtpc.api",
    "apply_overrides": "vtpc.overrides",
    "Collision": "vtpc.result",
    "Event": "vtpc.result",
    "Reached": "vtpc.result",
    "RobotRow": "vtpc.result",
    "RunResult": "vtpc.result",
    "Scenario": "vtpc.world.scenario",
    "ScenarioError": "vtpc.world.scenario",
}


def __getattr__(name: str) -> Any:
    if name == "scenario":
        return importlib.import_module("vtpc.scenario")
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'vtpc' has no attribute {name!r}")
    return getattr(importlib.import_module(home), name)


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
