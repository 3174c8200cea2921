"""Safety governor: never command a forward (or reverse) speed that cannot stop, under the
braking limit, before the nearest echo in the path the command sweeps (not in the paper).

It sits after any planner (agents/planners/__init__.py wraps every planner in it unless
the task switches it off) and changes only the linear part v = (vR + vL)/2 of the wheel
speeds; the turning part is kept, so a robot held by it still turns towards its way-point
(a disc turning in place sweeps no new ground).

The check, per pulse, from the robot's own echoes (world-frame points) only:

1. The command (v, ω) is followed as an arc from the robot's pose; sample it every
   `step` [m] out to the distance needed to stop from v plus `reach` [m].
2. The free length d is the arc length of the first sample whose disc of radius
   ``radius + margin`` holds an echo (∞ if none does). An echo the disc already holds
   blocks, if it lies ahead of the way the disc moves, at the last sample (1/5 `step`
   apart) before the disc comes within ``radius + squeeze`` of it, or nearer it than the
   robot is now if it already is; one behind it (a wall the robot backs away from, or
   drives away from) blocks only at a sample nearer to it than the robot is now. Else a
   robot that once came within the margin could never move again, only turn, and a robot
   wedged at a wall end whose way-point lies straight ahead never turns. And a robot in a
   neck 0.65-0.75 m wide (the suite's slaloms have them) has a wall echo within the margin
   on one side or the other at every pulse: blocked at once, it stood there, its way-point
   straight ahead, until the traffic rule backed it off.
3. v is capped (ω kept, and the tighter arc checked again) at the largest speed that can
   stop within d - `buffer`: a command holds for one pulse `dt` before the next one can
   brake, then the robot brakes at `decel`, so
   v·dt + v²/(2·decel) <= d - buffer, i.e. v <= decel·(√(dt² + 2·(d - buffer)/decel) - dt).
   With no braking limit (the paper's pure kinematics) the cap is (d - buffer)/dt.

It brakes for echoes where they are: something coming at the robot is the moving-echo
layer's to avoid (agents/nav/avoid.py).

A reverse command (v < 0) is checked the same way behind the robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from vtpc.agents.vtpc import PlanResult, echo_points

if TYPE_CHECKING:
    from vtpc.agents.planners import Planner


@dataclass(frozen=True)
class GovernorParams:
    margin: float = 0.05  # [m] kept between the disc and an echo when stopped
    squeeze: float = 0.02  # [m] ... or, from an echo already within it ahead, this
    buffer: float = 0.02  # [m] distance left over after stopping
    step: float = 0.05  # [m] arc sampling step
    reach: float = 0.3  # [m] looked beyond the stopping distance


def stop_speed(free: float, decel: float, dt: float) -> float:
    """[m/s] the largest v >= 0 with v·dt + v²/(2·decel) <= free [m] (0 when free <= 0);
    `decel` <= 0 or ∞ means no braking limit: free/dt."""
    if free <= 0.0:
        return 0.0
    if not (0.0 < decel < math.inf):
        return free / dt
    return decel * (math.sqrt(dt * dt + 2.0 * free / decel) - dt)


def free_length(
    pose: npt.ArrayLike,
    v: float,
    omega: float,
    points: npt.ArrayLike,
    clearance: float,
    length: float,
    step: float,
    contact: float | None = None,
) -> float:
    """[m] arc length the disc can travel along the arc (sign of `v` picks forward or back,
    curvature omega/v) from `pose` (3,) before an echo of `points` (E, 2) comes within
    `clearance` [m] of its centre, looking `length` [m] ahead; ∞ if none does. An echo
    already within `clearance` and ahead of the way the disc moves counts from `contact`
    [m] instead (or from where it is, if nearer), up to the last sample clear of that; at
    once when `contact` is None."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if pts.shape[0] == 0 or length <= 0.0:
        return math.inf
    x, y, th = np.asarray(pose, dtype=float).reshape(3).tolist()
    # no sample lies farther from the pose than the last arc length (< length + step):
    # echoes beyond that plus `clearance` (and 1 mm for rounding) cannot be met
    pts = pts[np.hypot(pts[:, 0] - x, pts[:, 1] - y) <= length + step + clearance + 1e-3]
    if pts.shape[0] == 0:
        return math.inf
    s = np.arange(0.0, length + step, step)  # (T,) arc lengths [m]
    px, py = _arc(x, y, th, v, omega, s)
    d2 = (px[:, None] - pts[None, :, 0]) ** 2 + (py[:, None] - pts[None, :, 1]) ** 2  # (T, E)
    # an echo already within `clearance` but behind the way the disc moves (a wall it
    # backs away from) blocks only where the disc would come nearer it than it is now
    c2 = clearance * clearance
    sign = 1.0 if v >= 0.0 else -1.0
    inside = d2[0] < c2
    behind = inside & (
        sign * ((pts[:, 0] - x) * math.cos(th) + (pts[:, 1] - y) * math.sin(th)) <= 0.0
    )
    squeezed = inside & ~behind & (contact is not None)
    hit = (d2[:, ~squeezed] < np.where(behind, d2[0], c2)[~squeezed]).any(axis=1)
    k = int(hit.argmax())  # the first sample that meets an echo, if any does
    free = float(s[k]) if hit[k] else math.inf
    if squeezed.any():
        # ahead and inside: up to the sample before the first that comes within `contact`
        # (or nearer than now, if it already is), on samples a fifth of `step` apart, so
        # stopping there never gets that near
        fine = np.arange(0.0, min(length, free) + step, 0.2 * step)
        fx, fy = _arc(x, y, th, v, omega, fine)
        sq = pts[squeezed]
        f2 = (fx[:, None] - sq[None, :, 0]) ** 2 + (fy[:, None] - sq[None, :, 1]) ** 2
        cut = (f2 < np.minimum(f2[0], (contact or 0.0) ** 2)).any(axis=1)
        k = int(cut.argmax())  # >= 1: no echo is nearer than itself at the first sample
        if cut[k]:
            free = min(free, float(fine[k - 1]))
    return free


def _arc(
    x: float, y: float, th: float, v: float, omega: float, s: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """[m] the points at arc lengths `s` (T,) [m] along the arc from (x, y, th) that the
    command (v, omega) drives (backwards for v < 0)."""
    sign = 1.0 if v >= 0.0 else -1.0
    kappa = omega / v if v != 0.0 else 0.0  # [1/m] curvature of the path travelled
    if abs(kappa) > 1e-9:
        # x = x0 + sign·∫cos(th + sign·κ·s') ds' = x0 + (sin(th + dth) - sin th)/κ: the
        # signs cancel, backwards too (over sign·κ the arc came out mirrored ahead)
        dth = sign * kappa * s  # heading change along the arc
        return (
            x + (np.sin(th + dth) - math.sin(th)) / kappa,
            y - (np.cos(th + dth) - math.cos(th)) / kappa,
        )
    return x + sign * s * math.cos(th), y + sign * s * math.sin(th)


def govern(
    pose: npt.ArrayLike,
    v_right: float,
    v_left: float,
    points: npt.ArrayLike,
    radius: float,
    wheel_base: float,
    decel: float,
    dt: float,
    params: GovernorParams = GovernorParams(),
) -> tuple[float, float]:
    """(v_right, v_left) [m/s] with the linear part capped so the robot can stop before the
    nearest echo of `points` (E, 2) [m] in its swept path (module docstring)."""
    v = 0.5 * (v_right + v_left)
    if v == 0.0:
        return v_right, v_left
    omega = (v_right - v_left) / wheel_base
    turn = 0.5 * (v_right - v_left)
    capped = False
    # A slower v on the same ω is a tighter arc: check it again (three rounds converge
    # in practice: each cap only shortens the stopping distance).
    for _ in range(3):
        av = abs(v)
        t_stop = dt + (av / decel if 0.0 < decel < math.inf else 0.0)
        need = av * t_stop + params.reach
        free = free_length(
            pose,
            v,
            omega,
            points,
            radius + params.margin,
            need,
            params.step,
            radius + params.squeeze,
        )
        if not math.isfinite(free):
            break
        cap = stop_speed(free - params.buffer, decel, dt)
        if av <= cap:
            break
        v, capped = math.copysign(cap, v), True
        if cap == 0.0:
            break
    if not capped:
        return v_right, v_left
    return v + turn, v - turn


class Governed:
    """Any planner with the governor after it: the planner's wheel speeds, capped, from the
    same scan's echo points (beam axes, world frame)."""

    def __init__(
        self,
        planner: Planner,
        radius: float,
        wheel_base: float,
        decel: float,
        dt: float,
        sonar_poses: npt.ArrayLike,
        max_range: float,
        params: GovernorParams = GovernorParams(),
    ) -> None:
        self.planner = planner
        self.name = planner.name
        self.radius, self.wheel_base, self.decel, self.dt = radius, wheel_base, decel, dt
        self.sonar_poses = np.asarray(sonar_poses, dtype=float).reshape(-1, 3)
        self.max_range = float(max_range)
        self.params = params
        self.holds = 0  # pulses at which the governor capped the planner (diagnostics)

    def step(self, pose: np.ndarray, ranges: np.ndarray) -> tuple[float, float, PlanResult]:
        vr, vl, res = self.planner.step(pose, ranges)
        points = echo_points(pose, ranges, self.sonar_poses, self.max_range)
        gr, gl = govern(
            pose, vr, vl, points, self.radius, self.wheel_base, self.decel, self.dt, self.params
        )
        if (gr, gl) != (vr, vl):
            self.holds += 1
        return gr, gl, res
