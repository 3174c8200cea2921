"""The live status line of a long run on a terminal: sim time, robots reached, ticks/s.

It reads the newest complete line of the run's ``trajectory.jsonl`` (the world flushes one
per tick), so it needs no Zenoh session and cannot slow the world down: the launcher calls
it while it waits (``Fleet.wait``'s ``on_poll``), and it redraws at most every ``every``
seconds. Off the terminal (a pipe, a log file, CI) it writes nothing.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import TextIO

WINDOW = 65_536  # [bytes] first look at this much of the file's end (a tick of ~300 robots)
MAX_WINDOW = 8 << 20  # [bytes] and at most this much


def last_line(path: Path) -> str | None:
    """The last complete line (ending in a newline) of ``path``; None if it has none yet."""
    try:
        with path.open("rb") as f:
            size = f.seek(0, os.SEEK_END)
            window = WINDOW
            while True:
                f.seek(max(0, size - window))
                lines = f.read().split(b"\n")[:-1]  # the part after the last newline is torn
                whole = lines[1:] if window < size else lines  # the first may be cut
                if whole or window >= min(size, MAX_WINDOW):
                    return whole[-1].decode(errors="replace") if whole else None
                window *= 4
    except OSError:
        return None


def status(line: str) -> tuple[int, float, int, int] | None:
    """(tick, sim time [s], robots reached, robots) of one trajectory line; None if it is
    not one."""
    try:
        rec = json.loads(line)
        robots = rec["robots"]
        reached = sum(1 for r in robots if r.get("status") == "reached")
        return int(rec["tick"]), float(rec["t"]), reached, len(robots)
    except (ValueError, KeyError, TypeError):
        return None


def text(t: float, max_time: float, reached: int, n: int, rate: float | None) -> str:
    """``sim 12.3 / 120 s  robots reached 1/2  812 ticks/s`` (the rate once it is known)."""
    speed = f"  {rate:.0f} ticks/s" if rate is not None else ""
    return f"sim {t:.1f} / {max_time:g} s  robots reached {reached}/{n}{speed}"


class Progress:
    """The status line of the run recording ``trajectory`` on ``stream`` (stderr), if that
    is a terminal; call it to redraw (at most every ``every`` [s]), ``close`` to clear."""

    def __init__(
        self, trajectory: Path, max_time: float, stream: TextIO, every: float = 0.5
    ) -> None:
        self.trajectory = trajectory
        self.max_time = max_time  # [s]
        self.stream = stream
        self.every = every  # [s]
        self.on = stream.isatty()
        self._next = 0.0  # [s] monotonic time of the next redraw
        self._seen: tuple[int, float] | None = None  # (tick, monotonic s) at the last redraw
        self._width = 0  # characters of the line now shown

    def __call__(self, *_: object) -> None:
        now = time.monotonic()
        if not self.on or now < self._next:
            return
        self._next = now + self.every
        line = last_line(self.trajectory)
        st = status(line) if line is not None else None
        if st is None:
            return
        tick, t, reached, n = st
        rate = None
        if self._seen is not None and now > self._seen[1]:
            rate = (tick - self._seen[0]) / (now - self._seen[1])
        self._seen = (tick, now)
        self._show(text(t, self.max_time, reached, n, rate))

    def _show(self, line: str) -> None:
        pad = " " * max(0, self._width - len(line))
        self.stream.write(f"\r{line}{pad}")
        self.stream.flush()
        self._width = len(line)

    def close(self) -> None:
        """Clear the line (before the table is printed)."""
        if self.on and self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self.stream.flush()
            self._width = 0
