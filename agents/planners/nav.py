"""`vtpc-nav`, the default navigation stack: VTPC as the reactive layer of a full stack.

The paper's VTPC (agents/vtpc.py) steers; what it lacks as a purely reactive planner comes
from layers around it, each from the robot's own task and scans only (other robots are
echoes, nothing is shared):

1. **Memory and a route** (agents/nav/route.py): an occupancy grid from the robot's sonar
   and a D* Lite route on it. The route's way-point `route_lookahead` ahead becomes VTPC's
   variable target, so the paper's force model (eqs. 6-9) still picks the way-point the
   fuzzy controller drives to, but towards a target that leads out of traps, through doors
   and along slaloms. With no route (every way blocked, e.g. by robots standing in a door)
   VTPC heads for the goal itself, as in the paper.
2. **The fleet traffic rule** (agents/traffic.py): lane governor, randomised back-off and
   pass-on-the-right, so robots meeting robots give way instead of pushing.
3. **The safety governor** (agents/nav/governor.py), wrapped around every planner by the
   registry: no forward speed that cannot stop before the nearest echo in the swept path.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from agents import fuzzy, traffic, vtpc
from agents.nav.route import SonarRoute
from agents.planners import register
from agents.planners.dstar import beam_width
from protocol.messages import Task


@register("vtpc-nav")
class NavPlanner:
    """Route way-point -> VTPC -> Sugeno wheel speeds -> traffic rule (module docstring)."""

    name = "vtpc-nav"
    route_lookahead = 1.2  # [m] how far along the route VTPC's variable target lies

    def __init__(self, task: Task) -> None:
        p = task.params
        self.goal = np.array(task.goal, dtype=float)
        self.sonar_poses = np.array(task.sonar_poses, dtype=float).reshape(-1, 3)
        self.max_range = float(task.sonar_range)
        self.tol = float(task.goal_tolerance)
        self.params = vtpc.VtpcParams(
            perception_radius=p.perception_radius,
            k_attr=p.k_attr,
            lookahead=p.lookahead,
            mode=p.mode,
        )
        tp = traffic.TrafficParams()
        self.yield_params = dataclasses.replace(
            self.params,
            vortex=tp.vortex,
            vortex_ahead=task.radius + tp.vortex_ahead,
            vortex_half_width=task.radius + tp.vortex_margin,
        )
        self.controller = fuzzy.FuzzyController(task.max_wheel_speed)
        self.traffic = traffic.TrafficRule(
            task.radius, task.max_wheel_speed, task.dt, p.traffic_seed, task.robot, tp
        )
        self.route = SonarRoute(
            task.start,
            task.goal,
            task.radius,
            self.sonar_poses,
            self.max_range,
            beam_width=beam_width(task),
        )

    def step(self, pose: np.ndarray, ranges: np.ndarray) -> tuple[float, float, vtpc.PlanResult]:
        pose = np.asarray(pose, dtype=float).reshape(3)
        pos = pose[:2]
        self.route.update(pose, ranges)
        target = self.route.waypoint(pos, self.route_lookahead)
        if target is None:
            target = self.goal
        rule = self.traffic
        params = self.yield_params if rule.yielding else self.params
        res = vtpc.plan(pose, target, ranges, self.sonar_poses, self.max_range, params)
        if math.hypot(*(self.goal - pos)) <= self.tol:
            return 0.0, 0.0, res
        vr, vl = self.controller.control(pose, res.waypoint)
        vr, vl = rule.apply(pose, res.points, vr, vl)
        return vr, vl, res
