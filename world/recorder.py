"""The run record (DESIGN.md, "Run record and metrics"): the files of ``--record DIR``.

DIR gets ``scenario.toml`` (what ran), ``trajectory.jsonl`` (one line per tick, flushed as
it goes: a crash keeps every tick before it), ``checkpoint.json`` (the full world state and
the metrics' accumulators, atomically replaced; ``--resume DIR`` continues from it) and, at
the end, ``metrics.json``. A ``Recorder`` without a folder records nothing, so the server
calls it the same way either way.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import IO, Any

import msgspec

from vtpc.protocol import messages as msg
from vtpc.world.metrics import RunMetrics, from_state, to_state
from vtpc.world.scenario_types import Scenario
from vtpc.world.sim import World

CHECKPOINT = "checkpoint.json"
TRAJECTORY = "trajectory.jsonl"
_JSON = msgspec.json.Encoder()  # trajectory.jsonl lines: ~10x json.dumps


class Recorder:
    """Writes the record of one run of ``sc`` into ``out`` (None: nowhere)."""

    def __init__(self, out: Path | None, sc: Scenario) -> None:
        self.out = out
        self.sc = sc
        self.resumed = False  # resume() cut the trajectory: append to it, keep scenario.toml
        self._traj: IO[str] | None = None

    def resume(self, world: World) -> RunMetrics:
        """Continue from ``out/checkpoint.json``: restore ``world``, return the metrics as
        they were, and cut ``trajectory.jsonl`` back to the checkpoint's tick (no gap, no
        duplicate tick). Raises OSError, ValueError or KeyError for a folder it cannot
        continue (a checkpoint of another scenario among them)."""
        if self.out is None:
            raise ValueError("nothing to resume: no record folder")
        st = json.loads((self.out / CHECKPOINT).read_text())
        if st.get("scenario") != self.sc.name:
            raise ValueError(
                f"{self.out}: checkpoint is of {st.get('scenario')!r}, not {self.sc.name!r}"
            )
        world.set_state(st["world"])
        metrics = from_state(st["metrics"])
        tick = int(st["tick"])
        traj = self.out / TRAJECTORY
        kept = []
        with traj.open() as f:
            for line in f:
                try:
                    if json.loads(line)["tick"] <= tick:
                        kept.append(line)
                except (ValueError, KeyError):
                    break  # a torn last line from the crash
        traj.write_text("".join(kept))
        self.resumed = True
        return metrics

    def open(self) -> None:
        """Create the folder and start (or, resumed, continue) the trajectory."""
        if self.out is None:
            return
        self.out.mkdir(parents=True, exist_ok=True)
        if not self.resumed:
            (self.out / "scenario.toml").write_text(self.sc.source)
        self._traj = (self.out / TRAJECTORY).open("a" if self.resumed else "w")

    def tick(
        self, w: World, states: list[msg.RobotState], cmds: dict[int, msg.Command] | None = None
    ) -> None:
        """Append ``w``'s current tick: every robot's pose and status (``states``, in index
        order) and the command it was stepped with (``cmds`` by index; none at the start)."""
        if self._traj is None:
            return
        line = {
            "tick": w.tick,
            "t": round(w.t, 9),
            "robots": [
                {
                    "id": s.id,
                    "pose": list(s.pose),
                    "status": s.status,
                    "cmd": [cmds[i].v_right, cmds[i].v_left] if cmds and i in cmds else None,
                    "waypoint": list(cmds[i].waypoint) if cmds and i in cmds else None,
                }
                for i, s in enumerate(states)
            ],
            "movers": w.movers.positions[:, :2].tolist(),
        }
        self._traj.write(_JSON.encode(line).decode() + "\n")
        self._traj.flush()

    def checkpoint(self, w: World, metrics: RunMetrics) -> None:
        """Atomically replace the checkpoint with the full state at this tick (the trajectory
        already holds this tick: it is written first)."""
        if self.out is None:
            return
        st = {
            "version": 1,
            "scenario": self.sc.name,
            "tick": w.tick,
            "world": w.get_state(),
            "metrics": to_state(metrics),
        }
        tmp = self.out / (CHECKPOINT + ".tmp")
        tmp.write_text(json.dumps(st))
        os.replace(tmp, self.out / CHECKPOINT)

    def close(self) -> None:
        if self._traj is not None:
            self._traj.close()

    def finish(self, md: dict[str, Any]) -> None:
        """Write ``metrics.json`` (``RunMetrics.as_dict``)."""
        if self.out is not None:
            (self.out / "metrics.json").write_text(json.dumps(md, indent=1) + "\n")
