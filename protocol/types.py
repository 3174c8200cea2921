"""The value types every part of vtpc shares: numpy array aliases, poses, and the closed
sets of strings a setting, a robot's status or a run's end may take.

Defined once here so the world, the agents and the tools agree on them; the wire structs
(``messages.py``) and the scenario structs (``world/scenario_types.py``) are typed with them.
Array aliases give the dtype only: shapes and units are in each function's docstring.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
BoolArray = npt.NDArray[np.bool_]

Pose = tuple[float, float, float]  # x [m], y [m], theta [rad]
Point = tuple[float, float]  # x [m], y [m]

# How the world moves a robot: "p3dx" limits its accelerations (MobileSim's P3-DX),
# "kinematic" applies the wheel speeds at once (the paper's eq. (2)-(4)).
Dynamics = Literal["p3dx", "kinematic"]
# What a sonar reads: "cone", the nearest echo inside its beam; "ray", one exact ray.
SonarModel = Literal["cone", "ray"]
# When VTPC plans its next way-point: every pulse, or once the last one is reached
# (Algorithm 1, lines 13-17); read by `vtpc` and `apf` (agents/planners/__init__.py).
Replan = Literal["pulse", "waypoint"]
# VTPC's repulsion: summed over the relevant echoes, or from the closest one only.
RepulsionMode = Literal["sum", "closest"]

# A robot in ``WorldState`` and ``trajectory.jsonl``: ``driving`` until it reaches its goal
# or collides (both final); ``lost`` while a driving robot has no live agent.
RobotStatus = Literal["driving", "reached", "collided", "lost"]

# Why a run ended (``Finished.reason``, ``metrics.json`` ``finish_reason``): every robot
# reached or stopped for good, ``max_time`` ran out, the world was told to stop, not every
# agent came up within ``--agent-timeout`` before tick 0, or (lockstep) every driving robot's
# agent was lost and none came back within it.
FinishReason = Literal["all_done", "max_time", "interrupted", "agents_missing", "agents_lost"]
