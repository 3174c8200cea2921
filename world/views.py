"""What the world shows each party of its ground truth, as wire messages: robot K its own
scan (tagged under K's binding), the viewer and the record every robot's state.

No I/O: the server sends what these return. The sonar cast happens once per tick however
often a scan is sent (a seeded noise model draws once per tick), and is timed: its wall
time is part of the tick's world step in metrics.json.
"""

from __future__ import annotations

import time

import numpy as np

from vtpc.protocol import auth
from vtpc.protocol import messages as msg
from vtpc.world.sim import DRIVING, STATUS_NAMES, World


class WorldViews:
    """Views of ``world``; ``alive``: the robot indices whose agent is live (read, never
    changed here) — a driving robot without one shows as ``lost``."""

    def __init__(self, world: World, alive: set[int]) -> None:
        self.world = world
        self.alive = alive
        self.cast_s = 0.0  # [s] wall time of this tick's sonar cast
        self._ranges: tuple[int, np.ndarray] | None = None  # (tick, its sonar ranges)

    def ranges(self) -> np.ndarray:
        """This tick's sonar ranges of every robot, (N, 16) [m]."""
        w = self.world
        if self._ranges is None or self._ranges[0] != w.tick:
            t0 = time.perf_counter()
            self._ranges = (w.tick, w.scans())
            self.cast_s = time.perf_counter() - t0
        return self._ranges[1]

    def scan(self, i: int, mac: auth.BindingMac) -> msg.Scan:
        """Robot ``i``'s scan of this tick, tagged with ``mac`` (its binding's)."""
        w = self.world
        p = w.poses[i]
        pose = (float(p[0]), float(p[1]), float(p[2]))
        return mac.sign_scan(w.tick, w.t, pose, self.ranges()[i].tolist())

    def robot_states(self) -> list[msg.RobotState]:
        """Every robot's pose, speeds and status, in index order."""
        w = self.world
        return [
            msg.RobotState(
                rid,
                (float(w.poses[i, 0]), float(w.poses[i, 1]), float(w.poses[i, 2])),
                float(w.v[i]),
                float(w.omega[i]),
                STATUS_NAMES[w.status[i]]
                if (i in self.alive or w.status[i] != DRIVING)
                else "lost",
            )
            for i, rid in enumerate(w.ids)
        ]

    def world_state(self, states: list[msg.RobotState]) -> msg.WorldState:
        """The ``state`` key's message: ``states`` (``robot_states``) and every mover."""
        w = self.world
        movers = [(float(x), float(y)) for x, y, _ in w.movers.positions.tolist()]
        return msg.WorldState(w.tick, w.t, states, movers)
