"""Particle-swarm way-point planner: each pulse a swarm picks the next way-point; fuzzy drives.

References: Kennedy & Eberhart, "Particle Swarm Optimization", ICNN 1995 (global-best
swarm); Clerc & Kennedy, "The Particle Swarm — Explosion, Stability, and Convergence in a
Multidimensional Complex Space", IEEE TEC 6(1), 2002 (constriction χ = 0.7298,
c1 = c2 = 1.49618). The VTPC paper compares against an unnamed "PSO based" planner (its
ref. [26], not given); this is the common reactive form: minimise distance-to-goal plus an
obstacle penalty over the sonar echoes, move to the best way-point, repeat. The Sugeno
controller (agents/fuzzy.py) tracks the way-point, as it tracks VTPC's.

What the reference leaves open, and what we chose:

- Decision variable: the bearing φ of the way-point w = p + rho·(cos φ, sin φ), at the VTPC
  spacing rho = min(lookahead, distance to goal), lookahead = 0.6 m. A fixed step keeps the
  robot moving (a free 2-D way-point settles on the robot itself at the first wall across
  its way, the potential-field local minimum); bearings wrap, so the swarm lives on a circle
  and every difference is wrapped to [-π, π).
- Cost J(φ) = |w - goal| + λ_obs·Σ_echoes max(0, (d_safe - d)/d_safe)² + λ_turn·(Δφ/π)²,
  where d is an echo's distance to the segment p -> w (the straight move must be clear),
  d_safe = robot radius + 0.4 m, λ_obs = 10 (one echo 0.1 m from the disc costs more than the
  largest possible gain in goal distance, 2rho), Δφ = φ - the previous pulse's choice and
  λ_turn = 0.3: a smoothness term so a swarm that chose to pass a wall on one side keeps that
  side (otherwise the goal term flips it back at every pulse in front of a symmetric wall).
- Echoes: this scan's and the previous 9 scans' (0.5 s of memory, world frame): with 16 sparse
  beams a wall beside the robot drops out of a single scan as soon as the robot turns, and the
  swarm then steers straight back into it.
- Swarm: 12 particles, 10 iterations a pulse; particle 0 starts at the previous choice,
  particle 1 at the goal bearing, the others uniform on the circle; initial velocities
  uniform in ±π/4 rad, clamped to ±π/2 rad per iteration.
- Randomness: one numpy Generator per robot, seeded with (0x50534F, robot id) — the Task
  carries no run seed — so the same task and scans give the same way-points in any process.
- Goal: within the look-ahead and with the straight segment to it clear, the way-point is the
  goal itself (as VTPC), so the controller converges; the robot stops at the goal tolerance.

`PlanResult`: forces are zero; points are the remembered echoes (this scan's first);
`relevant` marks those within rho + d_safe of the robot, the only ones that can enter the cost
(the others are dropped before the swarm runs).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from vtpc.agents import fuzzy, vtpc
from vtpc.agents.planners import register
from vtpc.protocol.messages import Task

_SEED = 0x50534F  # "PSO"
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class PsoParams:
    """Swarm and cost knobs (module docstring)."""

    particles: int = 12
    iterations: int = 10
    chi: float = 0.7298  # [-] Clerc-Kennedy constriction
    c1: float = 1.49618  # [-] cognitive
    c2: float = 1.49618  # [-] social
    v_max: float = 0.5 * math.pi  # [rad] per iteration
    safe_margin: float = 0.4  # [m] d_safe = radius + this
    w_obs: float = 10.0  # [-] λ_obs
    w_turn: float = 0.3  # [m] λ_turn
    memory: int = 10  # [scans] echoes remembered, this scan included


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + math.pi) % _TWO_PI - math.pi


def segment_distances(p: np.ndarray, w: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(N, E) distance [m] of each echo `pts` (E, 2) to each segment p -> w[n], `p` (2,) and
    `w` (N, 2) [m]."""
    d = w - p  # (N, 2)
    ap = pts[None, :, :] - p  # (1, E, 2)
    len2 = (d * d).sum(axis=1)[:, None]  # (N, 1)
    t = np.clip((ap * d[:, None, :]).sum(axis=2) / np.maximum(len2, 1e-12), 0.0, 1.0)
    q = ap - t[:, :, None] * d[:, None, :]
    dist: np.ndarray = np.sqrt((q * q).sum(axis=2))
    return dist


@register("pso")
class PsoPlanner:
    """A swarm over way-point bearings each pulse + the Sugeno controller."""

    name = "pso"

    def __init__(self, task: Task, params: PsoParams = PsoParams()) -> None:
        self.p = params
        self.goal = np.array(task.goal, dtype=float)
        self.sonar_poses = np.array(task.sonar_poses, dtype=float).reshape(-1, 3)
        self.max_range = float(task.sonar_range)
        self.tol = float(task.goal_tolerance)
        self.lookahead = float(task.params.lookahead)  # [m]
        self.d_safe = float(task.radius) + params.safe_margin  # [m]
        self.controller = fuzzy.FuzzyController(task.max_wheel_speed)
        self.rng = np.random.default_rng([_SEED, int(task.robot)])
        self.memory: deque[np.ndarray] = deque(maxlen=params.memory)
        sx, sy = task.start[0], task.start[1]
        self.prev = math.atan2(self.goal[1] - sy, self.goal[0] - sx)  # [rad] last choice

    def cost(self, phi: np.ndarray, pos: np.ndarray, rho: float, pts: np.ndarray) -> np.ndarray:
        """J (N,) of bearings `phi` (N,) [rad] for the robot at `pos` (2,) [m], step `rho`
        [m], echoes `pts` (E, 2) [m]."""
        p = self.p
        w = pos + rho * np.column_stack([np.cos(phi), np.sin(phi)])
        j = np.hypot(*(w - self.goal).T)
        if pts.shape[0]:
            d = segment_distances(pos, w, pts)
            over = np.maximum(0.0, (self.d_safe - d) / self.d_safe)
            j = j + p.w_obs * (over * over).sum(axis=1)
        turn = _wrap(phi - self.prev) / math.pi
        result: np.ndarray = j + p.w_turn * turn * turn
        return result

    def step(self, pose: np.ndarray, ranges: np.ndarray) -> tuple[float, float, vtpc.PlanResult]:
        pose = np.asarray(pose, dtype=float).reshape(3)
        pos = pose[:2]
        self.memory.appendleft(vtpc.echo_points(pose, ranges, self.sonar_poses, self.max_range))
        points = np.concatenate(list(self.memory))  # (E, 2) this scan first, then older ones
        zeros = np.zeros(2)
        to_goal = self.goal - pos
        ra = math.hypot(to_goal[0], to_goal[1])
        rho = min(self.lookahead, ra)
        # only echoes within d_safe of some segment of length rho from the robot can cost
        near = ((points - pos) ** 2).sum(axis=1) < (rho + self.d_safe) ** 2
        pts = points[near]
        if ra <= self.tol:
            return 0.0, 0.0, vtpc.PlanResult(self.goal.copy(), zeros, zeros, zeros, points, near)
        bearing = math.atan2(to_goal[1], to_goal[0])
        if ra <= self.lookahead and (
            pts.shape[0] == 0
            or segment_distances(pos, self.goal[None, :], pts).min() >= self.d_safe
        ):
            waypoint = self.goal.copy()
            self.prev = bearing
        else:
            phi = self._swarm(pos, rho, pts, bearing)
            self.prev = phi
            waypoint = pos + rho * np.array([math.cos(phi), math.sin(phi)])
        vr, vl = self.controller.control(pose, waypoint)
        return vr, vl, vtpc.PlanResult(waypoint, zeros, zeros, zeros, points, near)

    def _swarm(self, pos: np.ndarray, rho: float, pts: np.ndarray, bearing: float) -> float:
        """Best bearing [rad] after the swarm's iterations (global-best PSO on the circle)."""
        p, rng = self.p, self.rng
        x = rng.uniform(-math.pi, math.pi, p.particles)
        x[0], x[1] = self.prev, bearing
        x = _wrap(x)
        vel = rng.uniform(-0.25 * math.pi, 0.25 * math.pi, p.particles)
        best_x = x.copy()
        best_j = self.cost(x, pos, rho, pts)
        g = int(np.argmin(best_j))
        for _ in range(p.iterations):
            r1 = rng.random(p.particles)
            r2 = rng.random(p.particles)
            vel = p.chi * (vel + p.c1 * r1 * _wrap(best_x - x) + p.c2 * r2 * _wrap(best_x[g] - x))
            vel = np.clip(vel, -p.v_max, p.v_max)
            x = _wrap(x + vel)
            j = self.cost(x, pos, rho, pts)
            better = j < best_j
            best_x[better], best_j[better] = x[better], j[better]
            g = int(np.argmin(best_j))
        return float(best_x[g])
