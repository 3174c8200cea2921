"""The pure world: every robot, the static map and the movers, stepped one ``dt`` at a time.

No I/O and no clock: ``server.py`` decides *when* to step and with which commands; this
module decides *what happens*. Vectorised over robots (kinematics, sonar, clearance).
A robot's status goes ``driving`` -> ``reached`` (within its goal tolerance) or
``collided`` (its disc overlapped anything); both are final, and the robot stays where it
stopped, an obstacle for the others.

Per robot, from its scenario fields: ``dynamics = "p3dx"`` limits the body accelerations
(``kinematics.limit_acceleration``, MobileSim's P3-DX values by default) and ``"kinematic"``
applies the clipped wheel speeds at once (the paper's eq. (2)-(4)); ``sonar_model = "cone"``
reads the nearest echo inside a ``beam_width`` cone and ``"ray"`` one exact ray
(world/sonar.py); ``range_noise`` and ``miss_prob`` corrupt the readings from a stream seeded
by the scenario seed and the tick (``beam.noise_rng``), so a lockstep run stays
deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from vtpc.protocol.types import RobotStatus
from vtpc.world import beam, kinematics, shapes, sonar
from vtpc.world.movers import Movers
from vtpc.world.scenario_types import Scenario

DRIVING, REACHED, COLLIDED = 0, 1, 2
STATUS_NAMES: tuple[RobotStatus, ...] = ("driving", "reached", "collided")  # by status code


AT_FAULT_SPEED = 1e-3  # [m/s] closing speed above which a robot was driving into the contact


@dataclass(frozen=True)
class Collision:
    """One robot's collision: ``other`` is ``"robot K"`` (scenario id), ``"mover J"`` or
    ``"static"``; ``at_fault`` when the robot's own velocity had a component of more than
    ``AT_FAULT_SPEED`` toward the contact (a robot standing or turning in place that is hit
    is not at fault)."""

    index: int  # robot index (0..N-1)
    other: str
    at_fault: bool
    t: float  # [s] sim time of the tick at which the overlap was found


@dataclass(frozen=True)
class StepEvents:
    reached: list[int]  # robot indices that reached this step
    collided: list[Collision]


def _nan_to_zero(v: np.ndarray) -> np.ndarray:
    """Wheel speeds as floats with NaN read as 0 (``np.nan_to_num`` without its Python
    overhead; its mapping of +-inf to +-max float makes no difference after the clip)."""
    a = np.asarray(v, dtype=float)
    return np.where(np.isnan(a), 0.0, a)


class World:
    """Ground truth. Robots are addressed by *index* (0..N-1); ``ids`` maps to scenario ids."""

    def __init__(self, sc: Scenario) -> None:
        self.scenario = sc
        self.dt = sc.dt
        self.ids = [r.id for r in sc.robots]
        self.index = {rid: i for i, rid in enumerate(self.ids)}
        self.poses = np.array([r.start for r in sc.robots], dtype=float).reshape(-1, 3)
        self.goals = np.array([r.goal for r in sc.robots], dtype=float).reshape(-1, 2)
        self.radii = np.array([r.radius for r in sc.robots], dtype=float)
        self.wheel_base = np.array([r.wheel_base for r in sc.robots], dtype=float)
        self.vmax = np.array([r.max_wheel_speed for r in sc.robots], dtype=float)
        self.tol = np.array([r.goal_tolerance for r in sc.robots], dtype=float)
        self.sonar_range = np.array([r.sonar_range for r in sc.robots], dtype=float)
        self.sonar_poses = sonar.P3DX_SONAR
        rs = sc.robots
        self.beam_width = np.array([r.beam_width if r.sonar_model == "cone" else 0.0 for r in rs])
        self.range_noise = np.array([r.range_noise for r in rs], dtype=float)
        self.miss_prob = np.array([r.miss_prob for r in rs], dtype=float)
        self.kinematic = np.array([r.dynamics == "kinematic" for r in rs], dtype=bool)
        self.max_accel = np.array([r.max_accel for r in rs], dtype=float)
        self.max_decel = np.array([r.max_decel for r in rs], dtype=float)
        self.max_rot_accel = np.array([r.max_rot_accel for r in rs], dtype=float)
        self.status = np.full(len(self.ids), DRIVING, dtype=np.int8)
        self.v = np.zeros(len(self.ids))
        self.omega = np.zeros(len(self.ids))
        self.map = shapes.StaticMap.from_scenario(sc)
        self.movers = Movers(sc.movers, self.map, sc.seed)
        self.tick = 0
        self._owner = np.concatenate(
            [np.arange(len(self.ids)), np.full(len(self.movers), -1)]
        ).astype(int)
        self.last_clearance = self.clearance()

    @property
    def t(self) -> float:
        """[s] sim time of the current tick."""
        return self.tick * self.dt

    @property
    def n(self) -> int:
        return len(self.ids)

    def discs(self) -> np.ndarray:
        """(N+K, 3) x y r: every robot then every mover."""
        robots = np.column_stack([self.poses[:, :2], self.radii])
        return np.vstack([robots, self.movers.positions]) if len(self.movers) else robots

    def scans(self) -> np.ndarray:
        """(N, S) ranges [m] for every robot at the current tick."""
        ranges = sonar.scan(
            self.poses,
            self.radii,
            self.sonar_poses,
            self.map,
            self.movers.positions,
            float(self.sonar_range.max()),
            beam_width=self.beam_width,
        )
        ranges = np.minimum(ranges, self.sonar_range[:, None])
        if np.any(self.range_noise > 0) or np.any(self.miss_prob > 0):
            rng = beam.noise_rng(self.scenario.seed, self.tick)
            ranges = beam.noisy(ranges, self.sonar_range, self.range_noise, self.miss_prob, rng)
        return ranges

    def clearance(self) -> np.ndarray:
        """(N,) smallest gap [m] between each robot's disc and anything else."""
        return shapes.clearance(self.poses[:, :2], self.radii, self.map, self.discs(), self._owner)

    def step(self, v_right: np.ndarray, v_left: np.ndarray) -> StepEvents:
        """Integrate one ``dt`` with the given wheel speeds (N,) [m/s]; clamps to each robot's
        limit, limits the accelerations of robots with P3-DX dynamics, ignores robots that
        are no longer driving (they stop at once), moves the movers."""
        vr = np.clip(_nan_to_zero(v_right), -self.vmax, self.vmax)
        vl = np.clip(_nan_to_zero(v_left), -self.vmax, self.vmax)
        if not self.kinematic.all():
            vr, vl = self._limited(vr, vl)
        frozen = self.status != DRIVING
        vr = np.where(frozen, 0.0, vr)
        vl = np.where(frozen, 0.0, vl)
        self.v, self.omega = kinematics.wheel_to_body(vr, vl, self.wheel_base)
        self.poses = kinematics.step(self.poses, vr, vl, self.wheel_base, self.dt)
        self.movers.step(self.dt)
        self.tick += 1
        gap = self.clearance()
        self.last_clearance = gap
        driving = self.status == DRIVING
        collided_now = np.flatnonzero(driving & (gap < 0))
        dist = np.hypot(*(self.goals - self.poses[:, :2]).T)
        reached_now = np.flatnonzero(driving & (gap >= 0) & (dist <= self.tol))
        self.status[collided_now] = COLLIDED
        self.status[reached_now] = REACHED
        return StepEvents(
            reached=reached_now.tolist(),
            collided=[self._collision(int(i)) for i in collided_now],
        )

    def _limited(self, vr: np.ndarray, vl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Commanded wheel speeds (N,) [m/s], already clipped, as the P3-DX robots can follow
        them this step: v and omega within their acceleration limits of the last applied
        ones, then back to wheels, each saturating at its max speed (in the rare turn where
        the limited v and omega together ask one wheel for more). Kinematic robots keep
        their commands bit for bit."""
        v_cmd, w_cmd = kinematics.wheel_to_body(vr, vl, self.wheel_base)
        v, w = kinematics.limit_acceleration(
            self.v,
            self.omega,
            v_cmd,
            w_cmd,
            self.dt,
            self.max_accel,
            self.max_decel,
            self.max_rot_accel,
        )
        lr, ll = kinematics.body_to_wheel(v, w, self.wheel_base)
        lr = np.clip(lr, -self.vmax, self.vmax)
        ll = np.clip(ll, -self.vmax, self.vmax)
        return np.where(self.kinematic, vr, lr), np.where(self.kinematic, vl, ll)

    def _collision(self, i: int) -> Collision:
        """What robot ``i`` hit and whether it was driving into it: the direction to the
        contact is toward the overlapping disc's centre, or (static) toward the nearest
        point of the map."""
        x, y, th = self.poses[i]
        heading = np.array([np.cos(th), np.sin(th)])
        discs = self.discs()
        d = np.hypot(*(discs[:, :2] - self.poses[i, :2]).T) - discs[:, 2] - self.radii[i]
        d[i] = np.inf
        if d.size and d.min() < 0:
            j = int(np.argmin(d))
            other = f"robot {self.ids[j]}" if j < self.n else f"mover {j - self.n}"
            toward = discs[j, :2] - self.poses[i, :2]
        else:
            other = "static"
            toward = shapes.nearest_point(self.map, float(x), float(y)) - self.poses[i, :2]
        norm = float(np.hypot(*toward))
        closing = float(self.v[i]) * float(heading @ toward) / norm if norm > 0 else 0.0
        return Collision(i, other, closing > AT_FAULT_SPEED, round(self.t, 9))

    def done(self) -> bool:
        return bool(np.all(self.status != DRIVING))

    def get_state(self) -> dict[str, Any]:
        """Everything ``step`` depends on, JSON-able (the world's checkpoint)."""
        return {
            "tick": self.tick,
            "poses": self.poses.tolist(),
            "status": self.status.tolist(),
            "v": self.v.tolist(),
            "omega": self.omega.tolist(),
            "movers": self.movers.get_state(),
        }

    def set_state(self, st: dict[str, Any]) -> None:
        """Restore a ``get_state`` snapshot of the same scenario."""
        poses = np.array(st["poses"], dtype=float).reshape(-1, 3)
        if poses.shape[0] != self.n:
            raise ValueError(f"checkpoint has {poses.shape[0]} robots, scenario has {self.n}")
        self.tick = int(st["tick"])
        self.poses = poses
        self.status = np.array(st["status"], dtype=np.int8)
        self.v = np.array(st["v"], dtype=float)
        self.omega = np.array(st["omega"], dtype=float)
        self.movers.set_state(st["movers"])
        self.last_clearance = self.clearance()
