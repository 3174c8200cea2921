"""The one launcher: start a host's processes in order, wait for the run, stop them in reverse.

``vtpc-run`` (one host: a manifest built in memory), ``vtpc-run --manifest FILE --host H``,
``vtpc-bench scale``, ``vtpc-bench soak`` and the tests' ``launcher`` fixture all run their
processes through a ``Fleet``::

    with Fleet(FleetSpec(logs, members)) as fleet:
        fleet.start()                          # in order; a ready line is waited for
        ended = fleet.wait(limit, stop, on_poll)   # "exited", "stopped" or "limit"
        code = fleet.end(grace)                # the leads' exit code
    # leaving the block stops every process started, the last started first

Every process starts in its own session (``procs.Proc``) and is stopped through its process
group, so the launcher ends what it started and nothing else. The *leads* are the processes
whose end is the run's end: the world if the fleet has one, else its agents (a host of
agents only), else none (a host of routers runs until it is stopped).
"""

from __future__ import annotations

import signal
import subprocess
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Literal

from vtpc.tools.launch.procs import Proc, program

Ended = Literal["exited", "stopped", "limit"]


def agent_name(ids: Sequence[int]) -> str:
    """The name of the agent process hosting ``ids`` (also its log file's stem):
    ``agent-3``, or ``agent-FIRST-LAST`` for several robots."""
    return f"agent-{ids[0]}" if len(ids) == 1 else f"agent-{ids[0]}-{ids[-1]}"


@dataclass(frozen=True)
class Member:
    """One process of a fleet: its name (its log is LOGS/NAME.log), its command as a host
    runs it (``vtpc-world --scenario ...``; the program is resolved here when it starts, see
    ``procs.program``), and optionally a line its log prints once it is up, which ``start``
    waits for (``ready_s`` [s] at most) before it starts the next member. ``role`` (world,
    agent, router, viz: see the module docstring) defaults to the program's name without
    its ``vtpc-``."""

    name: str
    argv: tuple[str, ...]
    ready: str | None = None
    ready_s: float = 60.0
    role: str = ""

    def __post_init__(self) -> None:
        if not self.role:
            object.__setattr__(self, "role", Path(self.argv[0]).name.removeprefix("vtpc-"))


@dataclass(frozen=True)
class FleetSpec:
    """The members in the order to start them, and the folder for their logs."""

    logs: Path
    members: tuple[Member, ...] = ()


class NotReady(RuntimeError):
    """A member exited, or the world did, or its ready line did not come in time."""


class Fleet:
    def __init__(
        self, spec: FleetSpec, on_start: Callable[[Member, Proc], None] | None = None
    ) -> None:
        """``on_start(member, proc)`` is called as each process starts (a launcher that
        prints what it runs)."""
        self.spec = spec
        self.on_start = on_start
        self.procs: list[Proc] = []  # every process started, in order (restarts included)
        self._roles: dict[Proc, str] = {}

    def start(self) -> Fleet:
        """Start every member in order; raises ``NotReady`` if one with a ready line exits,
        sees a lead exit, or is not ready within its ``ready_s`` (``stop`` ends them all)."""
        for m in self.spec.members:
            pr = self.launch(m)
            if m.ready is not None:
                self._wait_ready(m, pr)
        return self

    def launch(self, m: Member) -> Proc:
        """Start one process now (a member of the spec, a restart, a test's extra)."""
        self.spec.logs.mkdir(parents=True, exist_ok=True)
        pr = Proc(m.name, [*program(m.argv[0]), *m.argv[1:]], self.spec.logs / f"{m.name}.log")
        self.procs.append(pr)
        self._roles[pr] = m.role
        if self.on_start is not None:
            self.on_start(m, pr)
        return pr

    def _wait_ready(self, m: Member, pr: Proc) -> None:
        assert m.ready is not None and pr.log is not None
        deadline = time.monotonic() + m.ready_s
        leads = self.leads()
        while m.ready not in pr.log.read_text(errors="replace"):
            gone = pr.poll() is not None or any(p.poll() is not None for p in leads)
            if gone or time.monotonic() > deadline:
                raise NotReady(f"{m.argv[0]} did not get ready; see {pr.log}")
            time.sleep(0.05)

    def role(self, role: str) -> list[Proc]:
        """The processes started in ``role`` (see ``Member.role``), in order."""
        return [p for p in self.procs if self._roles.get(p) == role]

    def leads(self) -> list[Proc]:
        """The world if there is one, else the agents (see the module docstring)."""
        return self.role("world") or self.role("agent")

    def __getitem__(self, name: str) -> Proc:
        """The last process started under ``name``."""
        for p in reversed(self.procs):
            if p.name == name:
                return p
        raise KeyError(name)

    def wait(
        self,
        limit: float | None = None,
        stop: threading.Event | None = None,
        on_poll: Callable[[], None] | None = None,
        every: float = 0.05,
    ) -> Ended:
        """Poll every ``every`` [s] until every lead has exited ("exited"), ``stop`` is set
        ("stopped") or ``limit`` [s] has passed ("limit"), calling ``on_poll`` each time
        round (a benchmark's sampling, the soak's faults). Signals nothing: see ``end``."""
        t0 = time.monotonic()
        leads = self.leads()
        while not leads or any(p.poll() is None for p in leads):
            if stop is not None and stop.is_set():
                return "stopped"
            if limit is not None and time.monotonic() - t0 > limit:
                return "limit"
            if on_poll is not None:
                on_poll()
            time.sleep(every)
        return "exited"

    def end(self, grace: float) -> int:
        """The leads' exit code (the highest; 0 without leads). Leads still running (an
        interrupted run) get SIGTERM first, so the world ends its run and writes its record;
        ``subprocess.TimeoutExpired`` if one has not exited ``grace`` [s] later."""
        leads = self.leads()
        for p in leads:
            if p.poll() is None:
                p.signal(signal.SIGTERM)
        return max((p.wait(grace) for p in leads), default=0)

    def drain(self, role: str, timeout: float) -> list[Proc]:
        """Give the processes of ``role`` ``timeout`` [s] in all to exit by themselves (agents
        after the world's Finished); those still running."""
        deadline = time.monotonic() + timeout
        left = []
        for p in self.role(role):
            try:
                p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                left.append(p)
        return left

    def stop(self) -> None:
        """Stop every process started, the last started first (``Proc.stop``: SIGTERM to its
        group, SIGKILL after a grace; once only)."""
        for p in reversed(self.procs):
            p.stop()

    def __enter__(self) -> Fleet:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
