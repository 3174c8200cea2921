"""Fleet traffic rule: what one reactive robot does among many (not in the paper).

The paper's VTPC (agents/vtpc.py) is a single-robot planner. Its repulsion, 1/Rob², only
outweighs the attraction, Ra, when an echo is closer than 1/sqrt(Ra) — 0.5 m with the goal
4 m away, 0.25 m (the body's radius: contact) only once it is 16 m away — so among other
robots it does not slow down and, in a symmetric meeting, has no side to choose. Measured
with ``vtpc-bench scale``: antipodal circle swaps of 8 robots collide. This module is the
smallest rule we found that makes circle swaps succeed without collision, switched on per
scenario (``traffic = true`` in ``[robot]``; the generated circle swaps set it, the paper's
figures do not):

1. **Speed governor.** The forward part of the wheel speeds, v = (vR + vL)/2, is scaled by
   k in [0, 1]: linear in the gap to the nearest echo in the robot's lane (body-frame
   |y| < radius, ahead of the centre), 1 at ``slow_gap`` and beyond, 0 at ``stop_gap``; and
   likewise for echoes beside and ahead of it (x > 0) on ``side_slow``..``side_stop``, which
   catches robots converging side by side (the caller may give this test other echoes
   than the lane's: ``vtpc-nav`` gives it its moving ones only, since a wall beside the
   robot does not converge). The turning part (vR - vL)/2 is kept, so a stopped robot
   still turns in place towards its way-point.
2. **Randomised back-off.** A robot that has been held (k < ``blocked_k``, or by
   something after this rule, when the caller says it was ``stalled``) for its
   *patience* reverses straight back, at ``backoff_speed`` of its top speed scaled like
   the governor by the gaps in its rear lane and behind-beside it, for a random
   ``backoff_s``, then draws a new patience. Identical rules in a
   symmetric crowd wait identically for ever; different random patiences let one robot
   give way first (Ethernet's answer to the same problem). Each robot draws from its own
   generator seeded with (scenario seed, robot id): lockstep runs stay deterministic.
3. **Pass on the right.** For ``yield_s`` after a back-off the planner adds a tangential
   share (``vortex``) to the repulsion of echoes in its lane ahead (``vtpc.VtpcParams``),
   so two robots that backed off from each other pass left shoulder to left shoulder
   instead of meeting again.

Everything here reads only the agent's own sonar echoes and pose: other robots are still
only echoes. It is a pure core: no I/O, no clock, state advanced once per pulse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class TrafficParams:
    """Knobs of the rule [m, s, -]; the defaults are the ones ``vtpc-bench scale`` measured."""

    slow_gap: float = 0.5  # [m] lane gap from which the robot slows
    stop_gap: float = 0.05  # [m] lane gap at which it stops going forward
    side_slow: float = 0.16  # [m] side-ahead gap from which it slows
    side_stop: float = 0.06  # [m] side-ahead gap at which it stops going forward
    blocked_k: float = 0.3  # [-] speed factor below which the robot counts as held
    patience: tuple[float, float] = (0.5, 3.0)  # [s] uniform range of the wait before backing off
    backoff_s: tuple[float, float] = (2.0, 6.0)  # [s] uniform range of a back-off
    backoff_speed: float = 0.5  # [-] share of the top wheel speed when reversing
    yield_s: float = 10.0  # [s] pass-on-the-right after a back-off
    vortex: float = 1.0  # [-] tangential share of a lane echo's repulsion while yielding
    vortex_ahead: float = 0.8  # [m] lane reach beyond the body for the tangential share
    vortex_margin: float = 0.1  # [m] lane half-width beyond the body for the tangential share

    def __post_init__(self) -> None:
        if not 0.0 <= self.stop_gap < self.slow_gap:
            raise ValueError(f"need 0 <= stop_gap < slow_gap, got {self.stop_gap}, {self.slow_gap}")
        if not 0.0 <= self.side_stop < self.side_slow:
            raise ValueError(
                f"need 0 <= side_stop < side_slow, got {self.side_stop}, {self.side_slow}"
            )
        for name in ("patience", "backoff_s"):
            lo, hi = getattr(self, name)
            if not 0.0 < lo <= hi:
                raise ValueError(f"{name} must be 0 < low <= high [s], got {(lo, hi)}")


@dataclass(frozen=True)
class Gaps:
    """[m] Gaps from the robot's disc to the nearest echo: in its lane ahead and behind, and
    beside it ahead of its centre and behind it; ``inf`` when there is none."""

    front: float
    rear: float
    side: float
    rear_side: float


def gaps(pose: npt.ArrayLike, points: npt.ArrayLike, radius: float) -> Gaps:
    """Lane and side gaps [m] of the robot at `pose` (3,) x y θ [m, m, rad] with disc
    `radius` [m], from its echo `points` (E, 2) [m] in the world frame."""
    x, y, theta = np.asarray(pose, dtype=float).reshape(3).tolist()
    pts: list[list[float]] = np.asarray(points, dtype=float).reshape(-1, 2).tolist()
    c, s = math.cos(theta), math.sin(theta)
    front = rear = side = rear_side = math.inf
    for px, py in pts:  # a scalar loop: 16 echoes at most, numpy's per-call cost dominates
        dx, dy = px - x, py - y
        bx, by = c * dx + s * dy, c * dy - s * dx  # body frame: x ahead, y to the left
        if -radius < by < radius:
            if bx > 0.0:
                if bx - radius < front:
                    front = bx - radius
            elif bx < 0.0 and -bx - radius < rear:
                rear = -bx - radius
        elif bx != 0.0:
            g = math.hypot(bx, by) - radius
            if bx > 0.0:
                if g < side:
                    side = g
            elif g < rear_side:
                rear_side = g
    return Gaps(front, rear, side, rear_side)


def _ramp(gap: float, stop: float, slow: float) -> float:
    """0 at or below `stop`, 1 at or above `slow`, linear between."""
    return min(max((gap - stop) / (slow - stop), 0.0), 1.0)


class TrafficRule:
    """One robot's rule and state. ``apply`` takes the controller's wheel speeds for this
    pulse and returns the ones to send; ``yielding`` says whether the planner should add
    the pass-on-the-right share this pulse."""

    def __init__(
        self,
        radius: float,
        max_wheel_speed: float,
        dt: float,
        seed: int,
        robot: int,
        params: TrafficParams = TrafficParams(),
    ) -> None:
        if not (radius > 0.0 and max_wheel_speed > 0.0 and dt > 0.0):
            raise ValueError(
                f"need radius, max_wheel_speed, dt > 0, got {radius}, {max_wheel_speed}, {dt}"
            )
        self.radius, self.vmax, self.dt, self.p = radius, max_wheel_speed, dt, params
        self._rng = np.random.default_rng([abs(int(seed)), abs(int(robot))])
        self._patience = self._draw(params.patience)
        self._held = 0.0  # [s] held so far
        self._backoff = 0.0  # [s] of back-off left
        self._yield = 0.0  # [s] of pass-on-the-right left
        self.backoffs = 0  # how many back-offs so far (diagnostics, tests)

    def _draw(self, span: tuple[float, float]) -> float:
        return float(self._rng.uniform(span[0], span[1]))

    @property
    def yielding(self) -> bool:
        return self._yield > 0.0

    def apply(
        self,
        pose: npt.ArrayLike,
        points: npt.ArrayLike,
        v_right: float,
        v_left: float,
        side_points: npt.ArrayLike | None = None,
        stalled: bool = False,
    ) -> tuple[float, float]:
        """(v_right, v_left) [m/s] to send, given the controller's for this pulse, the pose
        (3,) and this pulse's echo points (E, 2) [m]; the side-ahead test reads
        `side_points` (F, 2) [m] instead when given, and a pulse `stalled` (something after
        this rule held the robot) counts as held. Advances the rule's state by one dt."""
        p = self.p
        g = gaps(pose, points, self.radius)
        if side_points is not None:
            g = Gaps(g.front, g.rear, gaps(pose, side_points, self.radius).side, g.rear_side)
        if self._backoff > 0.0:
            self._backoff -= self.dt
            k_back = min(
                _ramp(g.rear, p.stop_gap, p.slow_gap),
                _ramp(g.rear_side, p.side_stop, p.side_slow),
            )
            if g.rear > p.stop_gap + 0.1 and k_back > 0.0:
                v = -p.backoff_speed * self.vmax * k_back
                return v, v
            self._backoff = 0.0  # something behind: give up this back-off
        self._yield = max(0.0, self._yield - self.dt)
        k = min(_ramp(g.front, p.stop_gap, p.slow_gap), _ramp(g.side, p.side_stop, p.side_slow))
        if k < p.blocked_k or stalled:
            self._held += self.dt
            if self._held >= self._patience:
                self._held = 0.0
                self._backoff = self._draw(p.backoff_s)
                self._patience = self._draw(p.patience)
                self._yield = p.yield_s
                self.backoffs += 1
        else:
            self._held = 0.0
        if k >= 1.0:
            return v_right, v_left
        v, turn = 0.5 * (v_right + v_left) * k, 0.5 * (v_right - v_left)
        return v + turn, v - turn
