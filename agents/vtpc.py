"""VTPC reactive planner: the next way-point from sonar echoes (the paper's §IV, Algorithm 1).

Osmic, Velagic & Tahirovic, "Mobile Robot Motion Planning Based on a Concept of Attractive
and Repulsive Forces and Variable Target and Robot Perception Circles". Every control pulse:
the sonar echoes are turned into world points; only those inside both the robot perception
circle (radius Rf around the robot) and the variable target circle (the circle whose diameter
is the robot-target segment, Fig. 8) are relevant; each relevant point pushes the robot away
with 1/Rob² (eqs. 8-9), the final target pulls it with eq. (7) on Ra (eq. 6); the sum
F = Fa + Fr points to the new intermediate target (way-point), which the fuzzy controller
(agents/fuzzy.py) then drives to.

What the paper leaves unspecified, and what we chose:

- How far along F the way-point lies, and when to plan the next. Algorithm 1 re-plans
  only when a way-point is reached (lines 13-17); Table III's computational time / pulse
  time gives the number of planner iterations: 0.317 s / 8.241 ms = 38 for the 22.0 m of
  Fig. 9, 0.4354 s / 12.293 ms = 35 for 32.4 m (Fig. 10), 30 for 16.1 m, 25 for 11.2 m,
  i.e. 25-38 iterations per run, way-points 0.45-0.9 m apart. We put the way-point
  `lookahead` = 0.6 m along F, that spacing, never farther than the goal (min(lookahead,
  Ra)). 0.6 m also exceeds the fuzzy controller's slow-down radius (0.3 m), so the robot
  cruises while it re-plans every pulse, our default (DESIGN.md); `replan = "waypoint"`
  (a scenario's robot field, `PlannerParams.replan`) follows Algorithm 1's schedule
  instead: the next way-point once the robot is within 0.05 m of the last, or after 3 s
  (agents/planners/__init__.py `VtpcPlanner`; `vtpc-bench table3` prints both). With no
  relevant echo and the goal within the look-ahead, the way-point is exactly the goal, so
  the fuzzy controller converges on it.
- "Sum" or "closest". §IV says both: "the currently closest relevant obstacle is
  considered" and, for Fig. 8 and Algorithm 1 (line 9), the repulsive forces of all relevant
  obstacles are summed. Both are available (`mode`); the default is "sum" (Algorithm 1).
  Each sonar echo is one obstacle point (§V: "each of them can detect one point").
- Perception radius Rf = 4 m, the sonar range of §IV; k = 5 (eq. 7).
- Eq. (7) at exactly Ra = 1 m (the paper has < 1 and > 1): we use Fa = Ra there.
- The target circle includes its boundary, (x - p)·(x - t) <= 0 (Thales: the points that
  see the robot-target segment at >= 90°), and the perception circle includes its rim.
- Degenerate sums. An echo at the robot centre (Rob = 0, no direction) is ignored; a sonar
  sits on the body, so a real echo never lands there. If F vanishes (repulsion cancels
  attraction exactly, a symmetric trap) the way-point is a sideways step, Fa turned 90°
  to the left: stopping there would repeat the same F forever in a static world, while the
  step breaks the symmetry deterministically. At the goal itself (Ra = 0) the way-point is
  the goal.

Not done here: no memory of past echoes or map building (the planner is purely reactive, as
in the paper), no local-minimum escape beyond the F = 0 rule, no robot-radius inflation
(repulsion grows as 1/Rob² near obstacles instead).

One addition, off unless asked (``vortex`` > 0, "sum" mode only): the pass-on-the-right share
of the fleet traffic rule (agents/traffic.py), which is not in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vtpc.protocol.types import BoolArray, FloatArray, RepulsionMode

_EPS_FORCE = 1e-12  # [-] |F| below this fraction of |Fa| + |Fr| counts as F = 0


@dataclass(frozen=True)
class VtpcParams:
    """Planner parameters (see the module docstring for where each comes from)."""

    perception_radius: float = 4.0  # [m] Rf, the robot perception circle (sonar range)
    k_attr: float = 5.0  # [-] k of eq. (7), gain of Fa when Ra < 1 m
    lookahead: float = 0.6  # [m] way-point distance along F
    mode: RepulsionMode = "sum"  # "sum" over relevant echoes, or only the "closest"
    target_circle: bool = True  # False: every echo in Rf repels (the `apf` ablation)
    # Pass on the right (agents/traffic.py, not in the paper): an echo in the lane ahead,
    # body frame 0 < x < vortex_ahead and |y| < vortex_half_width, also pushes the robot to
    # its right with `vortex` times its repulsion. 0 = the paper.
    vortex: float = 0.0  # [-]
    vortex_ahead: float = 1.05  # [m]
    vortex_half_width: float = 0.35  # [m]

    def __post_init__(self) -> None:
        if not self.perception_radius > 0.0:
            raise ValueError(f"perception_radius must be > 0 m, got {self.perception_radius}")
        if not self.k_attr > 0.0:
            raise ValueError(f"k_attr must be > 0, got {self.k_attr}")
        if not self.lookahead > 0.0:
            raise ValueError(f"lookahead must be > 0 m, got {self.lookahead}")
        if not (self.vortex >= 0.0 and self.vortex_ahead > 0.0 and self.vortex_half_width > 0.0):
            raise ValueError(
                "need vortex >= 0, vortex_ahead > 0 m and vortex_half_width > 0 m, got "
                f"{self.vortex}, {self.vortex_ahead}, {self.vortex_half_width}"
            )
        if self.mode not in ("sum", "closest"):
            raise ValueError(f"mode must be 'sum' or 'closest', got {self.mode!r}")


@dataclass(frozen=True, eq=False)  # eq=False: fields are arrays, == would be ambiguous
class PlanResult:
    """One planning pulse, everything the Rerun bridge draws (world frame, [m])."""

    waypoint: FloatArray  # (2,) the new intermediate target
    f_att: FloatArray  # (2,) Fa, eq. (7)
    f_rep: FloatArray  # (2,) Fr, sum (or closest) of eq. (8) over relevant points
    f_total: FloatArray  # (2,) F = Fa + Fr
    points: FloatArray  # (E, 2) every echo point of this scan
    relevant: BoolArray  # (E,) which points are inside both circles


# (the inputs, the points) of the last `echo_points` call
_last: tuple[tuple[object, ...], FloatArray] | None = None


def echo_points(
    pose: npt.ArrayLike,
    ranges: npt.ArrayLike,
    sonar_poses: npt.ArrayLike,
    max_range: float,
) -> FloatArray:
    """(E, 2) world-frame echo points [m] of the beams that returned an echo.

    pose: (3,) robot x y θ [m, m, rad]; ranges: (S,) [m], a range >= `max_range` [m] (or
    NaN) means no echo; sonar_poses: (S, 3) body-frame x y heading [m, m, rad] of each sonar.
    Points come out in beam order.

    The last call's answer is kept (`_last`): a planner behind the governor asks for the
    same scan's points twice a pulse (its own, then the governor's), and the second time
    gets a copy of the first.
    """
    global _last
    p = np.asarray(pose, dtype=float).reshape(3)
    r = np.asarray(ranges, dtype=float)
    sonars = np.asarray(sonar_poses, dtype=float)
    key = (p.tobytes(), r.shape, r.tobytes(), sonars.shape, sonars.tobytes(), float(max_range))
    last = _last
    if last is not None and last[0] == key:
        return last[1].copy()
    x, y, theta = p.tolist()
    hit = r < max_range
    r, sonars = r[hit], sonars[hit]
    c, s = math.cos(theta), math.sin(theta)
    # sensor position + range along the sensor heading, both rotated by θ in one matmul
    local = np.empty((r.shape[0], 2))
    local[:, 0] = sonars[:, 0] + r * np.cos(sonars[:, 2])
    local[:, 1] = sonars[:, 1] + r * np.sin(sonars[:, 2])
    out: FloatArray = local @ np.array([[c, s], [-s, c]])
    out += (x, y)
    _last = (key, out.copy())
    return out


def relevant_mask(
    points: npt.ArrayLike,
    pos: npt.ArrayLike,
    target: npt.ArrayLike,
    perception_radius: float,
) -> BoolArray:
    """(E,) True for `points` (E, 2) [m] inside the VTPC intersection (Fig. 8).

    Inside the robot perception circle, |x - p| <= `perception_radius` [m], and inside the
    variable target circle with diameter p-t, (x - p)·(x - t) <= 0; both rims included.
    pos: (2,) robot position p [m]; target: (2,) final target t [m].
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    p = np.asarray(pos, dtype=float).reshape(2)
    t = np.asarray(target, dtype=float).reshape(2)
    to_p = pts - p
    to_t = pts - t
    in_perception = (to_p * to_p).sum(axis=1) <= perception_radius * perception_radius
    in_target = (to_p * to_t).sum(axis=1) <= 0.0
    mask: BoolArray = in_perception & in_target
    return mask


def attractive(pos: npt.ArrayLike, target: npt.ArrayLike, k: float = 5.0) -> FloatArray:
    """(2,) Fa: from `pos` (2,) [m] towards `target` (2,) [m], magnitude eq. (7) on Ra (eq. 6):
    k·Ra if Ra < 1 m, else Ra ([m], as in the paper). Zero at the target."""
    p = np.asarray(pos, dtype=float).reshape(2)
    d = np.asarray(target, dtype=float).reshape(2) - p
    ra = math.hypot(d[0], d[1])
    if ra == 0.0:
        return np.zeros(2)
    magnitude = k * ra if ra < 1.0 else ra
    result: FloatArray = d * (magnitude / ra)
    return result


def repulsive(points: npt.ArrayLike, pos: npt.ArrayLike, mode: RepulsionMode = "sum") -> FloatArray:
    """(2,) Fr of `points` (E, 2) [m] on the robot at `pos` (2,) [m], eqs. (8)-(9).

    Each point pushes along point -> robot with magnitude 1/Rob² [1/m²], Rob the distance from
    the robot centre; "sum" adds all points, "closest" keeps only the nearest. Points at the
    robot centre (no direction) are ignored; no points -> zero.
    """
    if mode not in ("sum", "closest"):
        raise ValueError(f"mode must be 'sum' or 'closest', got {mode!r}")
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    away = np.asarray(pos, dtype=float).reshape(2) - pts  # (E, 2) point -> robot
    dist2 = (away * away).sum(axis=1)  # Rob², eq. (9)
    # Per point |unit(away)| / Rob² = 1 / Rob³ (eq. 8); a point at the centre weighs 0.
    weight = np.divide(1.0, dist2 * np.sqrt(dist2), out=np.zeros_like(dist2), where=dist2 > 0.0)
    if mode == "closest" and weight.size:
        i = int(np.argmax(weight))  # the nearest point has the largest weight
        closest: FloatArray = away[i] * weight[i]
        return closest
    summed: FloatArray = weight @ away  # (E,) @ (E, 2); zero when E = 0
    return summed


def plan(
    pose: npt.ArrayLike,
    goal: npt.ArrayLike,
    ranges: npt.ArrayLike,
    sonar_poses: npt.ArrayLike,
    max_range: float,
    params: VtpcParams = VtpcParams(),
) -> PlanResult:
    """One pulse of Algorithm 1: the way-point for the robot at `pose` (3,) x y θ [m, m, rad]
    heading for `goal` (2,) [m], given this pulse's sonar `ranges` (S,) [m] from
    `sonar_poses` (S, 3) body-frame x y heading [m, m, rad], `max_range` [m] = no echo.

    The same arithmetic as `echo_points`, `relevant_mask`, `attractive` and `repulsive`
    (tests/test_vtpc.py proves them equal), written as one scalar loop over the 16 echoes:
    at this size numpy's per-call overhead is most of the cost, and a pulse that touches
    less code is also faster when it runs cold, once every 50 ms.
    """
    x, y, theta = (float(v) for v in np.asarray(pose, dtype=float).reshape(3))
    gx, gy = (float(v) for v in np.asarray(goal, dtype=float).reshape(2))
    sonars: list[list[float]] = np.asarray(sonar_poses, dtype=float).reshape(-1, 3).tolist()
    rs: list[float] = np.asarray(ranges, dtype=float).reshape(-1).tolist()
    c, s = math.cos(theta), math.sin(theta)
    rf2 = params.perception_radius * params.perception_radius
    closest = params.mode == "closest"
    tc = params.target_circle
    vk = params.vortex
    v_ahead, v_half = params.vortex_ahead, params.vortex_half_width
    points: list[tuple[float, float]] = []
    relevant: list[bool] = []
    rx = ry = 0.0
    best = -1.0
    for (bx, by, heading), r in zip(sonars, rs, strict=True):
        if not r < max_range:  # no echo (or NaN)
            continue
        lx, ly = bx + r * math.cos(heading), by + r * math.sin(heading)
        ex, ey = x + c * lx - s * ly, y + s * lx + c * ly  # echo point, world frame
        points.append((ex, ey))
        dx, dy = ex - x, ey - y  # x - p
        d2 = dx * dx + dy * dy  # Rob², eq. (9)
        inside = d2 <= rf2 and (not tc or dx * (ex - gx) + dy * (ey - gy) <= 0.0)  # Fig. 8
        relevant.append(inside)
        if inside and d2 > 0.0:
            w = 1.0 / (d2 * math.sqrt(d2))  # |unit(p - x)| / Rob², eq. (8)
            if not closest:
                rx -= dx * w
                ry -= dy * w
                if vk and 0.0 < lx < v_ahead and -v_half < ly < v_half:
                    rx += dy * w * vk  # in the lane ahead: (p - x) turned +90°, to the right
                    ry -= dx * w * vk
            elif w > best:
                best, rx, ry = w, -dx * w, -dy * w
    ax, ay = gx - x, gy - y
    ra = math.hypot(ax, ay)  # eq. (6)
    if ra > 0.0:
        gain = params.k_attr if ra < 1.0 else 1.0  # eq. (7): k·Ra below 1 m, else Ra
        ax, ay = ax * gain, ay * gain
    fx, fy = ax + rx, ay + ry
    if ra == 0.0 or (ra <= params.lookahead and not any(relevant)):
        wx, wy = gx, gy
    else:
        ux, uy, norm = fx, fy, math.hypot(fx, fy)  # the way-point direction
        if norm <= _EPS_FORCE * (math.hypot(ax, ay) + math.hypot(rx, ry)):
            ux, uy, norm = -ay, ax, math.hypot(ax, ay)  # F = 0: Fa turned 90° left
        step = min(params.lookahead, ra) / norm
        wx, wy = x + step * ux, y + step * uy
    return PlanResult(
        waypoint=np.array((wx, wy)),
        f_att=np.array((ax, ay)),
        f_rep=np.array((rx, ry)),
        f_total=np.array((fx, fy)),
        points=np.array(points, dtype=float).reshape(-1, 2),
        relevant=np.array(relevant, dtype=bool),
    )
