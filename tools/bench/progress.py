"""The progress of a batch of runs (``vtpc-bench suite``, ``sweep``): done/total, the time
elapsed and the ETA. On a terminal a live tqdm bar with the last run's outcome beside it; in
a log (stderr not a terminal) one line per finished run, ``LABEL: 3/12 WHAT [00:05<00:15]``
(elapsed < remaining), so a CI log still shows how far a sweep got.

The ETA is the mean wall time of the runs finished in this call times the runs left; runs
finished before (a resumed sweep's ``initial``) count as done but not in the rate.
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import Any, TextIO

from tqdm import tqdm  # type: ignore[import-untyped]  # tqdm ships no type stubs


class Progress:
    """``advance(what)`` once per finished run; use as a context manager (the bar closes)."""

    def __init__(self, label: str, total: int, initial: int = 0, stream: TextIO | None = None):
        self.label, self.total, self.initial = label, total, initial
        self.done = initial
        self.stream = stream if stream is not None else sys.stderr
        self.t0 = time.monotonic()
        self.bar: Any = None  # a tqdm bar on a terminal
        if self.stream.isatty():
            self.bar = tqdm(
                total=total,
                initial=initial,
                desc=label,
                unit="run",
                file=self.stream,
                dynamic_ncols=True,
                smoothing=0.1,
            )

    def eta_s(self) -> float | None:
        """[s] left at this call's rate; None before the first run of this call finishes."""
        ran = self.done - self.initial
        if ran <= 0:
            return None
        return (time.monotonic() - self.t0) / ran * (self.total - self.done)

    def advance(self, what: str) -> None:
        """One more run finished; ``what``: its outcome in a few words."""
        self.done += 1
        if self.bar is not None:
            self.bar.set_postfix_str(what, refresh=False)
            self.bar.update(1)
            return
        eta = self.eta_s()
        clock = (
            tqdm.format_interval(time.monotonic() - self.t0)
            + "<"
            + (tqdm.format_interval(eta) if eta is not None else "?")
        )
        print(
            f"{self.label}: {self.done}/{self.total} {what} [{clock}]",
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
