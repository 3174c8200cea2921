"""The one launcher: start a host's processes in order, wait for the run, stop them together.

``vtpc-run`` (one host: a manifest built in memory), ``vtpc-run --manifest FILE --host H``,
``vtpc-bench scale``, ``vtpc-bench soak`` and the tests' ``launcher`` fixture all run their
processes through a ``Fleet``::

    with Fleet(FleetSpec(logs, members)) as fleet:
        fleet.start()                          # in order; a ready line is waited for
        ended = fleet.wait(limit, stop, on_poll)   # "exited", "stopped", "limit" or "failed"
        code = fleet.end(grace)                # the leads' exit code
    # leaving the block stops every process started, all at once (``stop``)

Every process starts in its own session (``procs.Proc``) and is stopped through its process
group, so the launcher ends what it started and nothing else. The *leads* are the processes
whose end is the run's end: the world if the fleet has one, else its agents (a host of
agents only), else none (a host of routers runs until it is stopped).

Failing fast (``wait(fail_fast=True)``, what ``vtpc-run`` does): any other process that exits
with a non-zero code while the leads still run ends the wait at once ("failed"; ``failed``
is that process, ``explain`` its last log lines), so an agent that could not start is seen
in a second, not after the world's 30 s ``--agent-timeout``. A member marked ``optional``
(a viewer) may fail without ending the run: ``early_exits`` names it for the caller to say
so.
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Literal

from vtpc.tools.launch.procs import STOP_GRACE, Proc, program

Ended = Literal["exited", "stopped", "limit", "failed"]
TAIL_LINES = 8  # lines of a failed process's log that ``explain`` shows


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
    its ``vtpc-``. An ``optional`` member's exit never fails the fleet (see the module
    docstring), nor does its not getting ready."""

    name: str
    argv: tuple[str, ...]
    ready: str | None = None
    ready_s: float = 60.0
    role: str = ""
    optional: bool = False

    def __post_init__(self) -> None:
        if not self.role:
            object.__setattr__(self, "role", Path(self.argv[0]).name.removeprefix("vtpc-"))


@dataclass(frozen=True)
class FleetSpec:
    """The members in the order to start them, and the folder for their logs."""

    logs: Path
    members: tuple[Member, ...] = ()


def _tail(pr: Proc, lines: int = TAIL_LINES) -> str:
    """``:`` and the last ``lines`` lines of ``pr``'s log, one per line, indented; ``""``
    for an empty log."""
    tail = pr.tail(lines)
    return ":\n" + "\n".join(f"    {ln}" for ln in tail) if tail else ""


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM arriving while the block runs are noted, not acted on; once it
    is done the previous handlers come back and each noted signal is raised again, once,
    for them to act on (a ``KeyboardInterrupt``, a stop event set, the default exit).
    Outside the main thread (where Python runs signal handlers) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    sigs = (signal.SIGINT, signal.SIGTERM)
    old = {s: signal.signal(s, lambda signum, _frame: held.append(signum)) for s in sigs}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        for signum in dict.fromkeys(held):  # each signal once, in the order they came
            signal.raise_signal(signum)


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
        self._members: dict[Proc, Member] = {}
        self.failed: Proc | None = None  # what ended a fail-fast wait ("failed")

    def start(self) -> Fleet:
        """Start every member in order; raises ``NotReady`` if one with a ready line exits,
        sees a lead exit, or is not ready within its ``ready_s`` (``stop`` ends them all);
        an optional member that does so is left behind (``early_exits`` names it)."""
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
        self._members[pr] = m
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
                if m.optional and pr.poll() is not None:
                    return
                raise NotReady(f"{m.argv[0]} did not get ready; see {pr.log}{_tail(pr)}")
            time.sleep(0.05)

    def member(self, pr: Proc) -> Member:
        """The member process ``pr`` was started as."""
        return self._members[pr]

    def role(self, role: str) -> list[Proc]:
        """The processes started in ``role`` (see ``Member.role``), in order."""
        return [p for p in self.procs if self._members[p].role == role]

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
        fail_fast: bool = False,
    ) -> Ended:
        """Poll every ``every`` [s] until every lead has exited ("exited"), ``stop`` is set
        ("stopped"), ``limit`` [s] has passed ("limit") or, with ``fail_fast``, a member
        that is not optional exited early ("failed": ``self.failed``), calling ``on_poll``
        each time round (a benchmark's sampling, the soak's faults). Signals nothing: see
        ``end``."""
        t0 = time.monotonic()
        leads = self.leads()
        while not leads or any(p.poll() is None for p in leads):
            if stop is not None and stop.is_set():
                return "stopped"
            if limit is not None and time.monotonic() - t0 > limit:
                return "limit"
            if fail_fast:
                bad = [p for p in self.early_exits() if not self._members[p].optional]
                if bad:
                    self.failed = bad[0]
                    return "failed"
            if on_poll is not None:
                on_poll()
            time.sleep(every)
        return "exited"

    def early_exits(self) -> list[Proc]:
        """The processes, leads aside, that have exited with a non-zero code (or a signal)
        while a lead still runs, in the order they were started."""
        leads = self.leads()
        if leads and all(p.poll() is not None for p in leads):
            return []
        return [p for p in self.procs if p not in leads and p.poll() not in (None, 0)]

    def explain(self, pr: Proc, lines: int = TAIL_LINES) -> str:
        """``pr``'s exit and the last ``lines`` lines of its log, for a console:
        ``agent-0 exited with 2; see LOG:`` then those lines, indented."""
        code = pr.poll()
        state = "is still running" if code is None else f"exited with {code}"
        return f"{pr.name} {state}; see {pr.log}{_tail(pr, lines)}"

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

    def stop(self, grace: float = STOP_GRACE) -> None:
        """Stop every process started, all at once: SIGTERM to each group still running (the
        last started first), then one shared deadline ``grace`` [s] for all of them to exit,
        then SIGKILL to the groups of those that have not (``Proc.terminate``, ``Proc.reap``;
        once only per process). So a fleet stops in about its slowest member's time, not
        the sum of them all. A SIGINT or SIGTERM arriving meanwhile waits until every
        process is reaped (``_signals_held``), so a second Ctrl-C neither leaves a process
        behind nor shows a traceback from the middle of a stop."""
        with _signals_held():
            procs = list(reversed(self.procs))
            for p in procs:
                p.terminate()
            deadline = time.monotonic() + grace
            for p in procs:
                p.reap(deadline)

    def __enter__(self) -> Fleet:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
