"""Planner registry: every planner an agent can run, by name (``vtpc-agent --planner NAME``).

A planner sees only what the agent knows — its ``Task`` (start, goal, robot and sonar
parameters) and each ``Scan`` — and returns wheel speeds plus a ``PlanResult`` for the
trace (the protocol: docs/planners.md). ``register`` refuses duplicate names (the registry
is the only module-level mutable state, as in ir-sim's behaviour registry).

A name is looked up in three places, in this order (``resolve``): the registry (the
built-ins, and any ``@register`` of code already imported); ``package.module:Class``,
imported; the entry points of group ``vtpc.planners`` (a plug-in package's pyproject.toml:
``[project.entry-points."vtpc.planners"] NAME = "package.module:Class"``). So
``--planner`` of ``vtpc-agent`` and ``vtpc-run``, a scenario's ``planner``,
``vtpc.run(planner=...)`` and ``vtpc-bench suite`` take any of them.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Protocol, cast

import numpy as np

from vtpc.agents import fuzzy, traffic, vtpc
from vtpc.agents.nav import governor
from vtpc.protocol.messages import Task


class Planner(Protocol):
    """One robot's planner, built from its ``Task`` by its factory (the class itself) and
    stepped once a control pulse (``task.dt`` [s]); docs/planners.md says it all."""

    name: str  # in traces and logs

    def step(self, pose: np.ndarray, ranges: np.ndarray) -> tuple[float, float, vtpc.PlanResult]:
        """pose (3,) x [m], y [m], theta [rad] in the world frame; ranges (S,) [m], one per
        ``task.sonar_poses``, ``task.sonar_range`` meaning no echo -> (v_right [m/s], v_left
        [m/s], the pulse's trace)."""
        ...


Factory = Callable[[Task], Planner]
REGISTRY: dict[str, Factory] = {}


def register(name: str) -> Callable[[Factory], Factory]:
    def deco(factory: Factory) -> Factory:
        if name in REGISTRY:
            raise ValueError(f"planner {name!r} is already registered")
        REGISTRY[name] = factory
        return factory

    return deco


GROUP = "vtpc.planners"  # the entry-point group of plug-in planners


def names() -> list[str]:
    """Every planner name ``resolve`` knows without an import path: the registered ones and
    the installed plug-ins' entry points."""
    return sorted(set(REGISTRY) | {ep.name for ep in entry_points(group=GROUP)})


def _unknown(name: str) -> ValueError:
    return ValueError(
        f"unknown planner {name!r}; known planners: {', '.join(names())} (or package.module:Class)"
    )


def _load(name: str, target: str, load: Callable[[], object]) -> Factory:
    """The factory ``load()`` imports for planner ``name`` (``target``: what it imports)."""
    try:
        obj = load()
    # a plug-in's module is user code: whatever its import raises is one line here
    except Exception as e:
        raise ValueError(
            f"planner {name!r}: cannot import {target}: {type(e).__name__}: {e}"
        ) from None
    if not callable(obj):
        raise ValueError(f"planner {name!r}: {target} is not a class or a factory of a Task")
    return cast(Factory, obj)  # called with a Task; ``make`` checks what it builds


def _import(spec: str) -> object:
    """``package.module:Class`` (or ``:Outer.Inner``) imported."""
    module, _, attr = spec.partition(":")
    obj: object = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def resolve(name: str) -> Factory:
    """The factory of planner ``name``: registered, ``package.module:Class`` or an entry
    point of group ``vtpc.planners`` (the module docstring). ValueError, one line, if there
    is none or it cannot be imported: the unknown name and the known ones."""
    if name in REGISTRY:
        return REGISTRY[name]
    if ":" in name:
        module, _, attr = name.partition(":")
        if not (module and attr):
            raise _unknown(name)
        return _load(name, name, lambda: _import(name))
    for ep in entry_points(group=GROUP, name=name):
        return _load(name, f"{ep.value} (entry point {GROUP})", ep.load)
    raise _unknown(name)


def known(name: str) -> bool:
    """Whether ``resolve(name)`` finds a planner (a scenario's check: a plug-in counts)."""
    try:
        resolve(name)
    except ValueError:
        return False
    return True


def make(name: str, task: Task) -> Planner:
    """The planner `name` (``resolve``) for `task`, behind the safety governor
    (agents/nav/governor.py) unless the task or the planner (``governed = False``) switches
    it off."""
    planner = resolve(name)(task)
    missing = [a for a in ("name", "step") if not hasattr(planner, a)]
    if missing:
        raise ValueError(
            f"planner {name!r} has no {' and no '.join(missing)}: see docs/planners.md"
        )
    if not (getattr(planner, "governed", True) and task.params.governor):
        return planner
    return governor.Governed(
        planner,
        task.radius,
        task.wheel_base,
        math.inf if task.dynamics == "kinematic" else task.max_decel,
        task.dt,
        task.sonar_poses,
        task.sonar_range,
    )


def plain_result(waypoint: np.ndarray, points: np.ndarray | None = None) -> vtpc.PlanResult:
    """The trace of a planner without VTPC's forces: its way-point (2,) [m] and, if given,
    the echo points (E, 2) [m] it saw (world frame); forces zero, no echo marked relevant."""
    pts = np.zeros((0, 2)) if points is None else np.asarray(points, dtype=float).reshape(-1, 2)
    zero = np.zeros(2)
    wp = np.asarray(waypoint, dtype=float).reshape(2)
    return vtpc.PlanResult(wp, zero, zero, zero, pts, np.zeros(len(pts), dtype=bool))


def vtpc_params(task: Task, target_circle: bool = True) -> vtpc.VtpcParams:
    """VTPC's parameters from the task (`target_circle` False: the `apf` ablation)."""
    p = task.params
    return vtpc.VtpcParams(
        perception_radius=p.perception_radius,
        k_attr=p.k_attr,
        lookahead=p.lookahead,
        mode=p.mode,
        target_circle=target_circle,
    )


def traffic_rule(
    task: Task, params: vtpc.VtpcParams
) -> tuple[traffic.TrafficRule, vtpc.VtpcParams]:
    """The fleet traffic rule for this robot, and `params` with its pass-on-the-right share
    (what VTPC plans with while the rule yields)."""
    tp = traffic.TrafficParams()
    rule = traffic.TrafficRule(
        task.radius, task.max_wheel_speed, task.dt, task.params.traffic_seed, task.robot, tp
    )
    yielding = dataclasses.replace(
        params,
        vortex=tp.vortex,
        vortex_ahead=task.radius + tp.vortex_ahead,
        vortex_half_width=task.radius + tp.vortex_margin,
    )
    return rule, yielding


# [m] with `replan = "waypoint"`, how near the robot must come to its way-point before VTPC
# plans the next one: a small fraction of the 0.6 m spacing (the controller slows inside 0.3 m)
WAYPOINT_REACHED = 0.05
# [s] ... or once it has been driven to this long without reaching it (a way-point the
# robot cannot reach — behind a corner, or circled by the controller — would hold it for
# ever; Algorithm 1 does not say what then)
WAYPOINT_PATIENCE = 3.0


@register("vtpc")
class VtpcPlanner:
    """The paper's two levels: VTPC way-point (agents/vtpc.py) + Sugeno wheel speeds
    (agents/fuzzy.py), re-planned every pulse or, with ``task.params.replan ==
    "waypoint"``, when the way-point is reached (Algorithm 1); with ``task.params.traffic``
    the fleet traffic rule
    (agents/traffic.py) on the wheel speeds and, while it yields, on the way-point."""

    name = "vtpc"
    target_circle = True  # the paper's obstacle reduction (Fig. 8); `apf` turns it off

    def __init__(self, task: Task) -> None:
        p = task.params
        self.goal = np.array(task.goal, dtype=float)
        self.sonar_poses = np.array(task.sonar_poses, dtype=float).reshape(-1, 3)
        self.max_range = float(task.sonar_range)
        self.tol = float(task.goal_tolerance)
        self.params = vtpc_params(task, self.target_circle)
        self.controller = fuzzy.FuzzyController(task.max_wheel_speed)
        self.replan_at_waypoint = p.replan == "waypoint"
        self._held: vtpc.PlanResult | None = None  # the way-point being driven to
        self._held_s = 0.0  # [s] since it was planned
        self.dt = task.dt
        self.plans = 0  # VTPC iterations so far (Table III's CT / PT)
        self.traffic: traffic.TrafficRule | None = None
        self.yield_params = self.params
        if p.traffic:
            self.traffic, self.yield_params = traffic_rule(task, self.params)

    def step(self, pose: np.ndarray, ranges: np.ndarray) -> tuple[float, float, vtpc.PlanResult]:
        rule = self.traffic
        params = self.yield_params if rule is not None and rule.yielding else self.params
        held = self._held
        self._held_s += self.dt
        if (
            held is not None
            and np.hypot(*(held.waypoint - pose[:2])) > WAYPOINT_REACHED
            and self._held_s < WAYPOINT_PATIENCE
        ):
            res = held  # Algorithm 1: drive on to the way-point not yet reached
        else:
            self._held_s = 0.0
            res = vtpc.plan(pose, self.goal, ranges, self.sonar_poses, self.max_range, params)
            self.plans += 1
            if self.replan_at_waypoint:
                self._held = res
        if np.hypot(*(self.goal - pose[:2])) <= self.tol:
            return 0.0, 0.0, res
        vr, vl = self.controller.control(pose, res.waypoint)
        if rule is not None:
            vr, vl = rule.apply(pose, res.points, vr, vl)
        return vr, vl, res


from vtpc.agents.planners import apf, dstar, dwa, nav, pso  # noqa: E402,F401  # register the baselines
