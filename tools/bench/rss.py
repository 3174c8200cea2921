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
    so that growth shows as last >> first). A process that ends younger than that is
    measured by its last look before (``first``, ``last`` and ``peak`` fall back to it):
    a short run is still measured."""

    def __init__(self, every: float = 0.0, settle: float = 0.0) -> None:
        self.every = every
        self.settle = settle
        self.series: dict[str, list[float]] = {}  # process name -> samples [MB]
        self.early: dict[str, float] = {}  # process name -> its last sample before `settle`
        self._handles: dict[int, psutil.Process] = {}  # pid -> its handle, made once
        self._next = -math.inf  # [s] time.monotonic() of the next sample

    def sample(self, procs: Iterable[Proc]) -> None:
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.every
        for pr in procs:
            if pr.poll() is not None:
                continue
            mb = self._rss_mb(pr.pid)
            if not mb:
                continue
            if now - pr.started < self.settle:
                self.early[pr.name] = mb
            else:
                self.series.setdefault(pr.name, []).append(mb)

    def _rss_mb(self, pid: int) -> float:
        try:
            h = self._handles.get(pid) or self._handles.setdefault(pid, psutil.Process(pid))
            return float(h.memory_info().rss) / 2**20
        except psutil.Error:
            return 0.0

    def names(self) -> list[str]:
        """Every process name measured, settled or not."""
        return sorted(set(self.series) | set(self.early))

    def _samples(self, name: str) -> list[float]:
        """The settled samples of ``name``, else its last early one, else [0.0]."""
        return self.series.get(name) or [self.early.get(name, 0.0)]

    def peak(self, name: str) -> float:
        """[MB] the largest sample of ``name`` (0 if none)."""
        return max(self._samples(name))

    def first(self, name: str) -> float:
        """[MB] the first sample of ``name`` (0 if none)."""
        return self._samples(name)[0]

    def last(self, name: str) -> float:
        """[MB] the last sample of ``name`` (0 if none)."""
        return self._samples(name)[-1]
