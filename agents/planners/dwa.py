"""Dynamic Window Approach: the best admissible (v, ω) inside the dynamic window, every pulse.

Reference: Fox, Burgard & Thrun, "The Dynamic Window Approach to Collision Avoidance", IEEE
Robotics & Automation Magazine 4(1), 1997. Search space: circular arcs (v, ω); admissible
velocities Va, those from which the robot can still stop before the nearest obstacle on the
arc, v <= sqrt(2·dist(v, ω)·v̇b); the dynamic window Vd, the velocities reachable within the
acceleration interval t; the pick maximises G = a·heading + b·dist + c·velocity. The output is
the robot's wheel speeds: no way-point follower and no fuzzy controller.

What the reference leaves open (or fixes for its B21 robot), and what we chose:

- Acceleration limits: the P3-DX as MobileSim models it (``PioneerRobotModels.world.inc``,
  ``define pioneer position``: ``accel [0.3 0 1.74]``, ``decel [0.6 0 1.74]``; ARIA's
  ``p3dx.p`` does not list them): v̇ = 0.3 m/s² accelerating, and we brake at the same
  0.3 m/s² (MobileSim allows 0.6: a cautious v̇b), ω̇ = 100 °/s² = 1.745 rad/s². The window
  is [v0 ± v̇·t] x [ω0 ± ω̇·t] with the reference's interval t = 0.5 s, around the last
  command (v0, ω0), which the planner remembers (it has no velocity sensor). Each pulse's
  command is one dt = 0.05 s of acceleration towards the chosen (v, ω), so the commands
  themselves obey the limits. The world applies the same limits to every robot unless a
  scenario asks for the paper's pure kinematics (``dynamics = "kinematic"``, as Figs. 9-13
  and so Table IV do): there the world applies every command exactly, and DWA is the only
  planner that pays for inertia.
- Wheel-speed limits: a candidate is kept only if |v| + |ω|·L/2 <= max wheel speed (eqs. 3-4),
  so at top speed a straight line is the only arc (both wheels saturated). Forward arcs and
  turns on the spot only, v >= 0 (Fox et al.'s robot did not reverse either).
- Sampling: 7 x 15 (v, ω) evenly over the window.
- Obstacles: echo points in the world frame from this scan and the previous 9 (0.5 s of
  memory: 16 sparse beams lose a wall as soon as the robot turns from it), merged per 5 cm cell,
  plus points every 0.1 m between the echoes of neighbouring beams that lie closer together
  than the robot's diameter + 2 x 0.1 m (it cannot pass between them anyway; without this
  the blind sector between the ±10° beams makes a wall straight ahead look open until the
  robot is about 2 m from it). Only echoes within reach of a roll-out are checked.
- A "hit": the robot's centre within radius + 0.1 m of an echo. Admissibility rolls each arc
  out exactly (eq. 2 integrated) for 3 s at 0.2 s steps; dist is the arc length to the last
  sample before the first hit (conservative by one step), infinite if none.
- dist term: free length along the candidate's own curvature, sampled every 0.2 m up to 2 m,
  counted only until the arc has turned by π/2 (a tight circle is not open space) and no
  further than the goal; a turn on the spot (v = 0) is scored by the straight ray it faces after
  turning for 1 s. Divided by 2 m.
- heading: 1 - |Δθ|/π at the pose the arc reaches after 1 s, or halfway to the goal distance if
  that comes first (near the goal the bearing seen from a point past it is meaningless).
- velocity: v / min(top speed, the speed from which it can still stop at the goal).
- Weights a, b, c = 1.0, 1.0, 0.5; the reference's smoothing of the terms is not done.
- The goal: a velocity is also admissible only if the robot can stop at the goal from it,
  v <= sqrt(2·0.8·v̇·d_goal) (the reference drives to regions; we must stop within 0.01 m).
  The robot stops once it is within the goal tolerance.
- No admissible candidate (only when already too close at speed): brake as hard as the
  window allows, turning by the best score.

`PlanResult`: waypoint = where the chosen arc is after 1 s; forces are zero; points are the
remembered echoes (with the joins), `relevant` those within reach of a roll-out (the ones
checked).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from vtpc.agents import vtpc
from vtpc.agents.planners import register
from vtpc.protocol.messages import Task


@dataclass(frozen=True)
class DwaParams:
    """DWA knobs (module docstring)."""

    v_acc: float = 0.3  # [m/s²] translational acceleration = deceleration (MobileSim's P3-DX
    # accelerates at 0.3 and brakes at 0.6: we brake at 0.3, the cautious side)
    w_acc: float = math.radians(100.0)  # [rad/s²] rotational (MobileSim: 1.74)
    window_time: float = 0.5  # [s] Fox et al.'s t: accelerations applied this long
    n_v: int = 7  # [-] samples of v across the window
    n_w: int = 15  # [-] samples of ω across the window
    horizon: float = 3.0  # [s] roll-out length
    step: float = 0.2  # [s] roll-out sampling
    heading_time: float = 1.0  # [s] where the heading term is evaluated
    safety: float = 0.1  # [m] added to the robot radius for a hit
    free_cap: float = 2.0  # [m] free path length beyond this scores the same
    free_step: float = 0.2  # [m] sampling of the free path
    memory: int = 10  # [scans] echo memory, this scan included
    dedupe: float = 0.05  # [m] remembered echoes closer than this cell are merged
    w_heading: float = 1.0  # [-] a, heading weight
    w_dist: float = 1.0  # [-] b, free-path (dist) weight
    w_velocity: float = 0.5  # [-] c, velocity weight
    goal_brake: float = 0.8  # [-] fraction of v̇ used to be able to stop at the goal


def arcs(
    pose: np.ndarray, v: np.ndarray, w: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact arcs (eq. 2 integrated): x, y, θ [m, m, rad] reached from `pose` (3,) after `t`
    [s] at constant `v` [m/s] and `w` [rad/s]; `v`, `w`, `t` broadcast together (e.g. (C, 1)
    and (1, K) -> (C, K)). Straight lines for ω = 0, with no 0/0."""
    x0, y0, th0 = (float(c) for c in pose)
    half = 0.5 * w * t  # half the turned angle
    # chord = v·t·sinc(ωt/2) along the mean heading θ0 + ωt/2 (np.sinc(u) = sin(πu)/(πu))
    chord = v * t * np.sinc(half / math.pi)
    mid = th0 + half
    return x0 + chord * np.cos(mid), y0 + chord * np.sin(mid), th0 + 2.0 * half


@register("dwa")
class DwaPlanner:
    """Fox, Burgard & Thrun's DWA on sonar echoes; outputs wheel speeds directly."""

    name = "dwa"

    def __init__(self, task: Task, params: DwaParams = DwaParams()) -> None:
        self.p = params
        self.goal = np.array(task.goal, dtype=float)
        self.sonar_poses = np.array(task.sonar_poses, dtype=float).reshape(-1, 3)
        self.max_range = float(task.sonar_range)
        self.tol = float(task.goal_tolerance)
        self.radius = float(task.radius)  # [m]
        self.half_base = 0.5 * float(task.wheel_base)  # [m] L/2
        self.vmax = float(task.max_wheel_speed)  # [m/s] per wheel
        self.dt = float(task.dt)  # [s]
        self.v0 = 0.0  # [m/s] last commanded linear speed
        self.w0 = 0.0  # [rad/s] last commanded angular speed
        self.memory: deque[np.ndarray] = deque(maxlen=params.memory)
        k = round(params.horizon / params.step)
        self.times = params.step * np.arange(1, k + 1)  # (K,) [s]
        j = round(params.free_cap / params.free_step)
        self.s_free = params.free_step * np.arange(1, j + 1)  # (J,) [m]

    def step(self, pose: np.ndarray, ranges: np.ndarray) -> tuple[float, float, vtpc.PlanResult]:
        p = self.p
        pose = np.asarray(pose, dtype=float).reshape(3)
        pos = pose[:2]
        scan = vtpc.echo_points(pose, ranges, self.sonar_poses, self.max_range)
        gap = 2.0 * (self.radius + p.safety)  # [m] no way through between two echoes this close
        self.memory.appendleft(join_neighbours(scan, np.asarray(ranges) < self.max_range, gap))
        points = np.concatenate(list(self.memory))  # (M, 2), this scan first
        if p.dedupe > 0.0 and points.shape[0]:  # one point per dedupe cell, first seen kept
            _, keep = np.unique(np.floor(points / p.dedupe), axis=0, return_index=True)
            points = points[np.sort(keep)]
        d_goal = math.hypot(*(self.goal - pos))
        reach = max(self.vmax * p.horizon, p.free_cap) + self.radius + p.safety
        rel = ((points - pos) ** 2).sum(axis=1) <= reach * reach
        zeros = np.zeros(2)
        if d_goal <= self.tol:
            self.v0 = self.w0 = 0.0
            res = vtpc.PlanResult(self.goal.copy(), zeros, zeros, zeros, points, rel)
            return 0.0, 0.0, res

        # dynamic window (accelerations applied for window_time) ∩ wheel-speed limits, v >= 0
        dv, dw = p.v_acc * p.window_time, p.w_acc * p.window_time
        v_hi = min(self.v0 + dv, self.vmax)
        v_lo = max(self.v0 - dv, 0.0)
        w_lim = self.vmax / self.half_base
        vs = np.linspace(v_lo, max(v_lo, v_hi), p.n_v)
        ws = np.linspace(max(self.w0 - dw, -w_lim), min(self.w0 + dw, w_lim), p.n_w)
        v, w = (a.ravel() for a in np.meshgrid(vs, ws, indexing="ij"))
        wheel_ok = np.abs(v) + np.abs(w) * self.half_base <= self.vmax + 1e-12
        if not wheel_ok.any():  # the last command was itself outside (a lowered limit)
            wheel_ok[:] = True
        v, w = v[wheel_ok], w[wheel_ok]

        # Admissibility (Fox et al.): the arc held for the whole roll-out, braked in time.
        obs = points[rel]
        hit_r = self.radius + p.safety
        xs, ys, _ = arcs(pose, v[:, None], w[:, None], self.times[None, :])  # (C, K)
        first = _first_hit(xs, ys, obs, hit_r)
        # arc length to the last roll-out sample before the first hit (conservative by one step)
        t_safe = np.concatenate([[0.0], self.times])[np.maximum(first, 0)]
        dist = np.where(first >= 0, v * t_safe, np.inf)
        admissible = v <= np.sqrt(2.0 * dist * p.v_acc)
        v_goal = math.sqrt(2.0 * p.goal_brake * p.v_acc * d_goal)  # [m/s] can still stop there
        admissible &= v <= v_goal

        # dist term (Fox et al.'s dist(v, ω)): free length along the candidate's own curvature;
        # a turn on the spot (v = 0) is scored by the straight ray after turning for heading_time
        s_f = self.s_free[None, :]  # (1, J) [m]
        moving = (v > 0.0)[:, None]
        t = np.where(moving, s_f / np.maximum(v, 1e-12)[:, None], p.heading_time)  # (C, J) [s]
        px, py, pth = arcs(pose, v[:, None], w[:, None], t)
        extra = np.where(moving, 0.0, s_f)
        first = _first_hit(px + extra * np.cos(pth), py + extra * np.sin(pth), obs, hit_r)
        s0 = np.concatenate([[0.0], self.s_free])
        free = np.where(first >= 0, s0[np.maximum(first, 0)], p.free_cap)
        # a tight circle is not open space: count an arc only until it has turned by π/2
        quarter = np.where(moving[:, 0], 0.5 * math.pi * v / np.maximum(np.abs(w), 1e-12), np.inf)
        free = np.minimum(free, quarter)
        # and nothing beyond the goal matters
        cap = min(p.free_cap, d_goal)
        free = np.minimum(free, cap)

        # heading term, at the pose after heading_time or where the arc reaches the goal distance
        t_g = np.minimum(p.heading_time, 0.5 * d_goal / np.maximum(v, 1e-12))
        hx, hy, hth = arcs(pose, v, w, t_g)  # (C,)
        bearing = np.arctan2(self.goal[1] - hy, self.goal[0] - hx)
        err = np.abs((bearing - hth + math.pi) % (2.0 * math.pi) - math.pi)
        score = (
            p.w_heading * (1.0 - err / math.pi)
            + p.w_dist * free / p.free_cap
            + p.w_velocity * v / min(self.vmax, v_goal)
        )
        if admissible.any():
            score = np.where(admissible, score, -np.inf)
        else:  # emergency: brake as hard as the window allows
            score = np.where(v == v.min(), score, -np.inf)
        best = int(np.argmax(score))
        vb, wb = float(v[best]), float(w[best])
        # this pulse's command: one dt of acceleration towards the chosen velocity
        vc = self.v0 + min(max(vb - self.v0, -p.v_acc * self.dt), p.v_acc * self.dt)
        wc = self.w0 + min(max(wb - self.w0, -p.w_acc * self.dt), p.w_acc * self.dt)
        scale = min(1.0, self.vmax / max(abs(vc) + abs(wc) * self.half_base, 1e-12))
        vc, wc = vc * scale, wc * scale  # keep both wheels within their limit
        self.v0, self.w0 = vc, wc
        wx, wy, _ = arcs(pose, np.array(vb), np.array(wb), np.array(p.heading_time))
        res = vtpc.PlanResult(np.array([float(wx), float(wy)]), zeros, zeros, zeros, points, rel)
        return vc + wc * self.half_base, vc - wc * self.half_base, res


def join_neighbours(
    points: np.ndarray, hit: np.ndarray, gap: float, spacing: float = 0.1
) -> np.ndarray:
    """`points` (E, 2) [m] (the echoes of the beams where `hit` (S,) is True, in beam order)
    plus points every <= `spacing` [m] between the echoes of neighbouring beams (ring order,
    the last beam next to the first) that are less than `gap` [m] apart: a robot that
    cannot pass between two echoes may as well see the wall between them."""
    idx = np.flatnonzero(hit)
    if idx.size < 2:
        return points
    nxt = np.roll(np.arange(idx.size), -1)  # echo j and the echo of the next beam with one
    adjacent = (idx[nxt] - idx) % hit.size == 1
    a, b = points[adjacent], points[nxt[adjacent]]
    close = ((b - a) ** 2).sum(axis=1) < gap * gap
    a, b = a[close], b[close]
    if a.shape[0] == 0:
        return points
    n = math.ceil(gap / spacing)
    f = (np.arange(1, n) / n)[None, :, None]  # (1, n-1, 1) interior fractions
    fill = (a[:, None, :] * (1.0 - f) + b[:, None, :] * f).reshape(-1, 2)
    return np.concatenate([points, fill])


def _first_hit(xs: np.ndarray, ys: np.ndarray, obs: np.ndarray, hit_r: float) -> np.ndarray:
    """(C,) index of the first sample of each row of `xs`, `ys` (C, K) [m] within `hit_r` [m]
    of an echo in `obs` (M, 2) [m]; -1 where none is."""
    if obs.shape[0] == 0:
        return np.full(xs.shape[0], -1)
    dx = xs[:, :, None] - obs[None, None, :, 0]
    dy = ys[:, :, None] - obs[None, None, :, 1]
    hit = (dx * dx + dy * dy).min(axis=2) < hit_r * hit_r  # (C, K)
    return np.where(hit.any(axis=1), hit.argmax(axis=1), -1)
