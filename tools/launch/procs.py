"""Child processes in their own session, stopped by process group (zenoh-python's
examples_check.py pattern). ``fleet.Fleet`` starts and stops them for ``vtpc-run``, the
benchmarks and the tests."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO

from vtpc.protocol.cli import Stop, stop_on


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def script(name: str) -> str:
    """The console script ``name`` installed beside this interpreter (the venv's bin/)."""
    cand = Path(sys.executable).with_name(name)
    if cand.exists():
        return str(cand)
    raise FileNotFoundError(f"{name} is not installed next to {sys.executable}")


def program(name: str) -> list[str]:
    """The argv prefix that runs ``name`` in this environment: ``vtpc-router`` through
    ``router.command()`` (which falls back to ``python -m``), any other bare name as the
    console script beside this interpreter (``script``), a path as it is."""
    if name == "vtpc-router":
        from vtpc.tools.launch import router  # imports zenoh: only when a router is started

        return router.command()
    return [name] if "/" in name else [script(name)]


TAIL_BYTES = 16_384  # ``Proc.tail`` reads at most this much of the end of a log
STOP_GRACE = 3.0  # [s] ``Proc.stop`` waits this long after SIGTERM before SIGKILL


class Proc:
    """A started command; ``stop`` sends SIGTERM to its group, then SIGKILL after ``grace``."""

    def __init__(self, name: str, argv: Sequence[str], log: Path | None = None) -> None:
        self.name = name
        self.argv = list(argv)
        self.log = log  # its stdout and stderr, or None: discarded
        self._log: IO[bytes] | None = log.open("wb") if log is not None else None
        self._stopped: int | None = None  # the exit code once ``stop`` has ended it
        self.started = time.monotonic()  # [s]
        self.p = subprocess.Popen(
            self.argv,
            start_new_session=True,
            stdin=subprocess.DEVNULL,
            stdout=self._log if self._log is not None else subprocess.DEVNULL,
            stderr=subprocess.STDOUT if self._log is not None else subprocess.DEVNULL,
        )

    @property
    def pid(self) -> int:
        return self.p.pid

    def poll(self) -> int | None:
        return self.p.poll()

    def tail(self, lines: int = 10) -> list[str]:
        """The last ``lines`` lines of its log (empty without one), each without its end."""
        if self.log is None or not self.log.exists():
            return []
        with self.log.open("rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - TAIL_BYTES))
            text = f.read().decode(errors="replace")
        return [ln.rstrip() for ln in text.splitlines() if ln.strip()][-lines:]

    def wait(self, timeout: float | None = None) -> int:
        return self.p.wait(timeout)

    def signal(self, sig: int) -> None:
        if self.p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.p.pid, sig)

    def stop(self, grace: float = STOP_GRACE) -> int:
        """End the process group (SIGTERM, then SIGKILL after ``grace``); the exit code.
        Once only: a second call returns the code and signals nothing (by then the group's
        id may belong to someone else)."""
        self.terminate()
        return self.reap(time.monotonic() + grace)

    def terminate(self) -> None:
        """The first half of ``stop``: SIGTERM to the group if it still runs (and ``stop``
        has not ended it already); returns at once."""
        if self._stopped is None:
            self.signal(signal.SIGTERM)

    def reap(self, deadline: float) -> int:
        """The second half of ``stop``: wait until ``deadline`` (``time.monotonic``) for the
        process to exit, SIGKILL its group if it has not, then SIGKILL what is left of the
        group (children of ours); the exit code. Once only, as ``stop``."""
        if self._stopped is not None:
            return self._stopped
        try:
            try:
                self._stopped = self.p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.signal(signal.SIGKILL)
                self._stopped = self.p.wait(5)
            return self._stopped
        finally:
            # the group may hold children of ours even after the leader exited
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.p.pid, signal.SIGKILL)
            if self._log is not None:
                self._log.close()


def wait_all(procs: Sequence[Proc], timeout: float) -> bool:
    """True if every process exited within ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    for pr in procs:
        left = deadline - time.monotonic()
        try:
            pr.wait(max(0.0, left))
        except subprocess.TimeoutExpired:
            return False
    return True


@contextlib.contextmanager
def signals_stop() -> Iterator[Stop]:
    """An event set by SIGINT/SIGTERM while the block runs (a benchmark ends its current run
    cleanly and starts no other; ``stop.exit_code()`` is then its exit code, 130 or 143);
    the previous handlers come back afterwards."""
    stop = Stop()
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    stop_on(stop)
    try:
        yield stop
    finally:
        for s, h in old.items():
            if h is not None:  # None: a handler not set from Python, nothing to put back
                signal.signal(s, h)
