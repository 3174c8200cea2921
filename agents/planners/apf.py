"""Plain artificial potential field: VTPC's forces over every echo, no target circle (ablation).

Reference: Khatib, "Real-Time Obstacle Avoidance for Manipulators and Mobile Robots", IJRR
5(1), 1986, in the form the VTPC paper uses (Osmic, Velagic & Tahirovic, §IV, eqs. 6-9):
the goal attracts with eq. (7), every obstacle point repels with 1/Rob² (eqs. 8-9), and the
next way-point lies along F = Fa + Fr. This planner is exactly `agents/vtpc.py` with the
variable target circle removed, so a VTPC-vs-APF comparison isolates what the paper's
obstacle reduction (Fig. 8) buys: the same attraction, the same repulsion law, the same
way-point rule, the same Sugeno controller (agents/fuzzy.py) tracking the way-point.

What the ablation leaves open, and what we chose:

- Which echoes count. Every echo inside the robot perception circle Rf (= the sonar range,
  4 m, measured from the robot centre, so almost every echo of the scan: one from a sensor on
  the far side of the body can land just beyond it, about 5 % of them on Fig. 13) repels,
  including those behind the robot and beside it; VTPC keeps only those that are also inside
  the circle on the robot-goal segment.
  `PlanResult.relevant` marks the echoes that were summed, so a trace (or the Table IV
  replay in tools/bench_table4.py) counts the obstacle points considered per pulse.
- Khatib's influence distance rho0 (repulsion only within rho0 of an obstacle) is not used:
  it is the perception circle, so the two planners differ in the target-circle filter alone.
- Way-point rule, F = 0 rule, goal rule and the stop at the goal tolerance are VTPC's (see
  agents/vtpc.py), copied here because `vtpc.plan` has no hook for another mask.

Not done here: no local-minimum escape beyond VTPC's F = 0 sideways step, no memory.
"""

from __future__ import annotations

import math

import numpy as np

from agents import fuzzy, vtpc
from agents.planners import register
from protocol.messages import Task

_EPS_FORCE = 1e-12  # [-] |F| below this fraction of |Fa| + |Fr| counts as F = 0 (VTPC's)


def plan_apf(
    pose: np.ndarray,
    goal: np.ndarray,
    ranges: np.ndarray,
    sonar_poses: np.ndarray,
    max_range: float,
    params: vtpc.VtpcParams,
) -> vtpc.PlanResult:
    """One APF pulse: `pose` (3,) x y θ [m, m, rad], `goal` (2,) [m], `ranges` (S,) [m] from
    `sonar_poses` (S, 3) [m, m, rad]; every echo within `params.perception_radius` repels."""
    p = np.asarray(pose, dtype=float).reshape(3)[:2]
    g = np.asarray(goal, dtype=float).reshape(2)
    points = vtpc.echo_points(pose, ranges, sonar_poses, max_range)
    d = points - p
    relevant = (d * d).sum(axis=1) <= params.perception_radius**2
    f_att = vtpc.attractive(p, g, params.k_attr)
    f_rep = vtpc.repulsive(points[relevant], p, params.mode)
    f_total = f_att + f_rep
    (px, py), (gx, gy) = p.tolist(), g.tolist()
    ra = math.hypot(gx - px, gy - py)
    if ra == 0.0 or (ra <= params.lookahead and not relevant.any()):
        waypoint = np.array([gx, gy])
    else:
        (fx, fy), (ax, ay), (rx, ry) = f_total.tolist(), f_att.tolist(), f_rep.tolist()
        norm = math.hypot(fx, fy)
        if norm <= _EPS_FORCE * (math.hypot(ax, ay) + math.hypot(rx, ry)):
            fx, fy, norm = -ay, ax, math.hypot(ax, ay)  # F = 0: Fa turned 90° left (VTPC's)
        step = min(params.lookahead, ra) / norm
        waypoint = np.array([px + step * fx, py + step * fy])
    return vtpc.PlanResult(
        waypoint=waypoint,
        f_att=f_att,
        f_rep=f_rep,
        f_total=f_total,
        points=points,
        relevant=relevant,
    )


@register("apf")
class ApfPlanner:
    """VTPC without the target circle + the same Sugeno controller."""

    name = "apf"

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
        self.controller = fuzzy.FuzzyController(task.max_wheel_speed)

    def step(self, pose: np.ndarray, ranges: np.ndarray) -> tuple[float, float, vtpc.PlanResult]:
        res = plan_apf(pose, self.goal, ranges, self.sonar_poses, self.max_range, self.params)
        if math.hypot(*(self.goal - pose[:2])) <= self.tol:
            return 0.0, 0.0, res
        vr, vl = self.controller.control(pose, res.waypoint)
        return vr, vl, res
