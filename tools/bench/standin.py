"""A stand-in controller for timing the world alone (``vtpc-bench scale --world-only``).

It drives each robot straight at its goal and stops it in front of an echo, vectorised over
every robot: the world gets commands to integrate at almost no cost, so the timing is the
simulator's. Not a planner, and not a baseline: nothing here plans around anything.
"""

from __future__ import annotations

import numpy as np

from vtpc.world.kinematics import wrap_angle
from vtpc.world.sim import World

STANDIN_STOP = 0.6  # [m] stop when a front sonar reads less
STANDIN_GAIN = 2.0  # [1/s] turn rate per radian of heading error
FRONT_SONARS = (2, 3, 4, 5)  # P3-DX front ring, +-30 and +-10 degrees


def standin_commands(w: World, ranges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Wheel speeds (N,) [m/s] that drive each robot straight at its goal at full speed,
    turning on the spot while it faces away, and zero when a front sonar reads less than
    ``STANDIN_STOP``. Not a planner: it only gives the world something to integrate."""
    to_goal = w.goals - w.poses[:, :2]
    err = wrap_angle(np.arctan2(to_goal[:, 1], to_goal[:, 0]) - w.poses[:, 2])
    v = w.vmax * np.clip(np.cos(err), 0.0, 1.0)
    omega = np.clip(STANDIN_GAIN * err, -2 * w.vmax / w.wheel_base, 2 * w.vmax / w.wheel_base)
    blocked = ranges[:, list(FRONT_SONARS)].min(axis=1) < STANDIN_STOP
    vr = np.where(blocked, 0.0, v + 0.5 * omega * w.wheel_base)
    vl = np.where(blocked, 0.0, v - 0.5 * omega * w.wheel_base)
    return vr, vl
