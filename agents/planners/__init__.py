"""Planner registry: every planner an agent can run, by name (``vtpc-agent --planner NAME``).

A planner sees only what the agent knows — its ``Task`` (start, goal, robot and sonar
parameters) and each ``Scan`` — and returns wheel speeds plus a ``PlanResult`` for the
trace. ``register`` refuses duplicate names (the registry is the only module-level
mutable state, as in ir-sim's behaviour registry).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Protocol

import numpy as np

from vtpc.agents import fuzzy, traffic, vtpc
from vtpc.agents.nav import governor
from vtpc.protocol.messages import Task


class Planner(Protocol):
    name: str

    def step(self, pose: np.ndarray, ranges: np.ndarray) -> tuple[float, float, vtpc.PlanResult]:
        """pose (3,) x y theta; ranges (S,) [m] -> (v_right [m/s], v_left [m/s], trace)."""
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


def make(name: str, task: Task) -> Planner:
    """The planner `name` for `task`, behind the safety governor (agents/nav/governor.py)
    unless the task switches it off."""
    try:
        factory = REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"unknown planner {name!r}; known planners: {', '.join(sorted(REGISTRY))}"
        ) from None
    planner = factory(task)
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
