"""``beeline``: a tiny plug-in planner for vtpc — straight at the goal, waiting behind echoes.

It turns towards the goal and drives to it, slower as it nears (a proportional law on the
distance and the heading error), and stands still while one of the two sonars facing
forward (+-10 deg) reads an echo closer than ``STOP_M``. It knows what every vtpc planner
knows: its ``Task`` and, each pulse, its pose and 16 sonar ranges (docs/planners.md). It
does not plan around anything: on a map with obstacles between start and goal it waits
in front of them for ever.
"""

from __future__ import annotations

import math

import numpy as np

from vtpc.agents.planners import plain_result
from vtpc.agents.vtpc import PlanResult
from vtpc.protocol.messages import Task

STOP_M = 0.4  # [m] an echo this close ahead stops the robot
GAIN_V = 0.5  # [1/s] forward speed per metre to the goal
GAIN_W = 2.0  # [1/s] turn rate per radian of heading error
AHEAD_RAD = math.radians(15)  # sonars within this of the nose look ahead


class Beeline:
    name = "beeline"

    def __init__(self, task: Task) -> None:
        self.goal = np.array(task.goal, dtype=float)
        self.vmax = task.max_wheel_speed  # [m/s]
        self.half_base = task.wheel_base / 2  # [m]
        self.tol = task.goal_tolerance  # [m]
        headings = np.array([h for _, _, h in task.sonar_poses])  # [rad] body frame
        self.ahead = np.abs(headings) < AHEAD_RAD

    def step(self, pose: np.ndarray, ranges: np.ndarray) -> tuple[float, float, PlanResult]:
        """pose (3,) x [m], y [m], theta [rad]; ranges (16,) [m] -> wheel speeds [m/s]."""
        dx, dy = self.goal - pose[:2]
        dist = math.hypot(dx, dy)
        trace = plain_result(self.goal)  # the way-point is the goal itself
        if dist <= self.tol:
            return 0.0, 0.0, trace
        err = math.remainder(math.atan2(dy, dx) - pose[2], math.tau)  # [rad] in [-pi, pi]
        w = GAIN_W * err  # [rad/s]
        v = min(self.vmax, GAIN_V * dist) * max(0.0, math.cos(err))  # [m/s] only facing it
        if np.min(ranges[self.ahead]) < STOP_M:
            v = 0.0
        vr, vl = v + w * self.half_base, v - w * self.half_base
        scale = max(1.0, abs(vr) / self.vmax, abs(vl) / self.vmax)  # keep the turn's share
        return vr / scale, vl / scale, trace
