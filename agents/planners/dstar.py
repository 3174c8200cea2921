"""`dstar`: D* Lite on an occupancy grid built online from the sonar echoes; fuzzy control on
its path (a baseline; Koenig & Likhachev, "D* Lite", AAAI 2002).

The grid, its inflation and window, and the search are agents/nav/grid.py, route.py and
dstar_lite.py (shared with `vtpc-nav`, where the route feeds VTPC's variable
target). This planner tracks the route's look-ahead point — `lookahead` = 0.6 m, the VTPC
way-point spacing — with the paper's Sugeno controller (agents/fuzzy.py); with no path the
robot stops and waits for cells to clear. The grid carves each beam as the scan model says:
the axis for ideal rays, the cone for a beam of width `task.beam_width`.

`PlanResult`: forces are zero; points are this scan's echoes, all `relevant` (every one
goes into the grid).
"""

from __future__ import annotations

import math

import numpy as np

from vtpc.agents import fuzzy, vtpc
from vtpc.agents.nav.route import SonarRoute
from vtpc.agents.planners import register
from vtpc.protocol.messages import Task


def beam_width(task: Task) -> float:
    """[rad] the cone a grid should carve per beam: 0 (the axis) for ideal rays."""
    return float(task.beam_width) if task.sonar_model == "cone" else 0.0


@register("dstar")
class DStarPlanner:
    """D* Lite path on the sonar grid + the Sugeno controller on a look-ahead point."""

    name = "dstar"

    def __init__(
        self,
        task: Task,
        resolution: float = 0.2,  # [m] cell size
        inflation: float = 0.2,  # [m] added to the robot radius
        margin: float = 4.0,  # [m] first search window around start and goal
        max_margin: float = 16.0,  # [m] the window stops growing here
        lookahead: float | None = None,  # [m] default: the task's (VTPC) look-ahead
    ) -> None:
        self.goal = np.array(task.goal, dtype=float)
        self.sonar_poses = np.array(task.sonar_poses, dtype=float).reshape(-1, 3)
        self.max_range = float(task.sonar_range)
        self.tol = float(task.goal_tolerance)
        self.lookahead = float(task.params.lookahead if lookahead is None else lookahead)
        self.controller = fuzzy.FuzzyController(task.max_wheel_speed)
        self.route = SonarRoute(
            task.start,
            task.goal,
            task.radius,
            self.sonar_poses,
            self.max_range,
            beam_width=beam_width(task),
            resolution=resolution,
            inflation=inflation,
            margin=margin,
            max_margin=max_margin,
        )

    def step(self, pose: np.ndarray, ranges: np.ndarray) -> tuple[float, float, vtpc.PlanResult]:
        pose = np.asarray(pose, dtype=float).reshape(3)
        pos = pose[:2]
        points = vtpc.echo_points(pose, ranges, self.sonar_poses, self.max_range)
        zeros = np.zeros(2)
        relevant = np.ones(points.shape[0], dtype=bool)
        self.route.update(pose, ranges)
        waypoint = self.route.waypoint(pos, self.lookahead)
        if waypoint is None or math.hypot(*(self.goal - pos)) <= self.tol:
            return 0.0, 0.0, vtpc.PlanResult(pos.copy(), zeros, zeros, zeros, points, relevant)
        vr, vl = self.controller.control(pose, waypoint)
        return vr, vl, vtpc.PlanResult(waypoint, zeros, zeros, zeros, points, relevant)
