"""Wall-clock stamps of a running world's ticks, read from its ``trajectory.jsonl`` as it
grows (one line per tick, flushed as it goes; line 0 is tick 0, written once every agent is
up). ``vtpc-bench scale`` polls it while the run goes: ticks per second from outside the
world, to the resolution of the polling."""

from __future__ import annotations

import time
from pathlib import Path
from typing import IO

_STOPPED = (b'"status": "reached"', b'"status": "collided"', b'"status": "lost"')


class TickClock:
    def __init__(self, path: Path) -> None:
        self.path = path
        self._f: IO[bytes] | None = None
        self.stamps: list[float] = []  # [s] time.monotonic() when line k was first seen

    def poll(self) -> None:
        """Stamp the lines written since the last poll with the time now."""
        if self._f is None:
            if not self.path.exists():
                return
            self._f = self.path.open("rb")
        new = self._f.read().count(b"\n")
        self.stamps += [time.monotonic()] * new

    def close(self) -> None:
        if self._f is not None:
            self._f.close()

    def first_stop(self) -> int | None:
        """The first tick at which some robot no longer drives (reached, collided, lost)."""
        if not self.path.exists():
            return None
        with self.path.open("rb") as f:
            for k, line in enumerate(f):
                if any(s in line for s in _STOPPED):
                    return k
        return None

    def rate(self, ticks: int) -> float:
        """[1/s] ticks per second of wall time from tick 0 to tick ``ticks`` (0 if unseen)."""
        if ticks < 1 or len(self.stamps) <= ticks:
            return 0.0
        return round(ticks / max(self.stamps[ticks] - self.stamps[0], 1e-9), 1)
