"""Moving obstacles of "unknown dynamics" (paper §V): discs the agents see only as echoes.

Two motions, both deterministic for a given seed:
- ``random``: a seeded smooth random walk inside ``area`` at up to ``max_speed``: the
  heading turns by a bounded random rate each tick and the speed relaxes toward a random
  target; a disc that would leave its area or touch a static obstacle turns back instead
  (it never passes through walls or rectangles).
- ``waypoints``: straight legs at ``max_speed`` through the listed points, looping if asked.

Not modelled: movers do not avoid robots or each other (the paper's obstacles are
indifferent to the robot), and there is no acceleration limit beyond the smoothing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from world import shapes
from world.scenario import Mover


class Movers:
    """State of every mover; ``positions`` is (K,3) x y r, updated in place by ``step``."""

    def __init__(self, specs: Sequence[Mover], static_map: shapes.StaticMap, seed: int) -> None:
        self.specs = list(specs)
        self.map = static_map
        self.rng = np.random.default_rng(seed)
        k = len(self.specs)
        self.positions = np.zeros((k, 3))
        self.heading = np.zeros(k)
        self.speed = np.zeros(k)
        self.leg = np.zeros(k, dtype=int)
        self.done = np.zeros(k, dtype=bool)
        for i, m in enumerate(self.specs):
            self.positions[i] = (m.start[0], m.start[1], m.radius)
            self.heading[i] = self.rng.uniform(-math.pi, math.pi)
            self.speed[i] = m.max_speed * 0.5

    def __len__(self) -> int:
        return len(self.specs)

    def get_state(self) -> dict[str, list[float] | list[int] | list[bool] | dict[str, object]]:
        return {
            "positions": self.positions.tolist(),
            "heading": self.heading.tolist(),
            "speed": self.speed.tolist(),
            "leg": self.leg.tolist(),
            "done": self.done.tolist(),
            "rng": self.rng.bit_generator.state,
        }

    def set_state(self, st: dict[str, object]) -> None:
        self.positions = np.array(st["positions"], dtype=float).reshape(-1, 3)
        self.heading = np.array(st["heading"], dtype=float)
        self.speed = np.array(st["speed"], dtype=float)
        self.leg = np.array(st["leg"], dtype=int)
        self.done = np.array(st["done"], dtype=bool)
        self.rng.bit_generator.state = st["rng"]

    def step(self, dt: float) -> None:
        """Advance every mover by ``dt`` [s]."""
        for i, m in enumerate(self.specs):
            if m.motion == "waypoints":
                self._step_waypoints(i, m, dt)
            else:
                self._step_random(i, m, dt)

    def _free(self, x: float, y: float, r: float, area: tuple[float, ...] | None) -> bool:
        if area is not None and not (
            area[0] + r <= x <= area[2] - r and area[1] + r <= y <= area[3] - r
        ):
            return False
        gap = shapes.clearance(
            np.array([[x, y]]), np.array([r]), self.map, np.zeros((0, 3)), np.zeros(0, dtype=int)
        )[0]
        return bool(gap > 0.02)

    def _step_random(self, i: int, m: Mover, dt: float) -> None:
        x, y, r = self.positions[i]
        self.heading[i] += self.rng.normal(0.0, 1.5) * dt  # [rad/s] bounded-variance turning
        target_speed = self.rng.uniform(0.3, 1.0) * m.max_speed
        self.speed[i] += (target_speed - self.speed[i]) * min(1.0, 0.5 * dt)
        for attempt in range(8):
            h = self.heading[i] + (0.0 if attempt == 0 else self.rng.uniform(-math.pi, math.pi))
            nx = x + self.speed[i] * math.cos(h) * dt
            ny = y + self.speed[i] * math.sin(h) * dt
            if self._free(nx, ny, r, m.area):
                self.heading[i] = math.remainder(h, math.tau)
                self.positions[i, :2] = (nx, ny)
                return
        # boxed in this tick: stay put and try a new heading next tick

    def _step_waypoints(self, i: int, m: Mover, dt: float) -> None:
        if self.done[i] or not m.waypoints:
            return
        budget = m.max_speed * dt
        x, y = self.positions[i, :2]
        while budget > 1e-12:
            tx, ty = m.waypoints[self.leg[i]]
            d = math.hypot(tx - x, ty - y)
            if d > budget:
                x += (tx - x) / d * budget
                y += (ty - y) / d * budget
                budget = 0.0
            else:
                x, y = tx, ty
                budget -= d
                if self.leg[i] + 1 < len(m.waypoints):
                    self.leg[i] += 1
                elif m.loop:
                    self.leg[i] = 0
                else:
                    self.done[i] = True
                    break
        self.positions[i, :2] = (x, y)
