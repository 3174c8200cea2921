"""Resident set sizes of a run's processes, sampled while it runs (``vtpc-bench scale`` and
``soak``): one series [MB] per process name, from psutil."""

from __future__ import annotations

import math
import time
from collections.abc import Iterable

import psutil  # type: ignore[import-untyped]  # psutil ships no type stubs

from vtpc.tools.launch.procs import Proc


class RssSampler:
    """``sample`` reads every running process's RSS at most every ``every`` [s], and each
    process only once it is ``settle`` [s] old (past its imports and its session's opening,
    so that growth shows as last >> first)."""

    def __init__(self, every: float = 0.0, settle: float = 0.0) -> None:
        self.every = every
        self.settle = settle
        self.series: dict[str, list[float]] = {}  # process name -> samples [MB]
        self._handles: dict[int, psutil.Process] = {}  # pid -> its handle, made once
        self._next = -math.inf  # [s] time.monotonic() of the next sample

    def sample(self, procs: Iterable[Proc]) -> None:
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.every
        for pr in procs:
            if pr.poll() is not None or now - pr.started < self.settle:
                continue
            mb = self._rss_mb(pr.pid)
            if mb:
                self.series.setdefault(pr.name, []).append(mb)

    def _rss_mb(self, pid: int) -> float:
        try:
            h = self._handles.get(pid) or self._handles.setdefault(pid, psutil.Process(pid))
            return float(h.memory_info().rss) / 2**20
        except psutil.Error:
            return 0.0

    def peak(self, name: str) -> float:
        """[MB] the largest sample of ``name`` (0 if none)."""
        return max(self.series.get(name, [0.0]))

    def first(self, name: str) -> float:
        """[MB] the first sample of ``name`` (0 if none)."""
        return self.series.get(name, [0.0])[0]

    def last(self, name: str) -> float:
        """[MB] the last sample of ``name`` (0 if none)."""
        return self.series.get(name, [0.0])[-1]
