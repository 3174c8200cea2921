"""The world's two clocks (DESIGN.md, "Clocks"): with which commands a tick is stepped.

``Lockstep`` (deterministic): scan k is out to every driving robot; wait for cmd k from
every live agent, up to ``step_timeout``, re-sending a scan whose command is late; with no
live agent for any driving robot, hold the clock (up to ``agent_timeout``) until one is.
``Realtime``: ticks on the wall clock, drift-free (``next_t += period``), each driving
robot stepped with its newest command unless that is older than ``watchdog``.

A clock only waits and decides. Draining the inbox, sending a scan and announcing a lost
agent are the shell's (``Shell``: the world server); the shell tells the clock of each
command it admits (``accepted``) and of each agent it loses (``forget``).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from vtpc.protocol import messages as msg
from vtpc.protocol.ids import format_ids
from vtpc.world.bindings import Bindings
from vtpc.world.metrics import RunMetrics

log = logging.getLogger("vtpc.world")

RESEND_S = 0.1  # [s] lockstep: re-send a scan whose command has not come back this long


class Shell(Protocol):
    """What a clock needs of the world server."""

    stop: threading.Event

    def drain(self, timeout_s: float, cmds: dict[int, msg.Command]) -> None:
        """Handle inbox items for up to ``timeout_s``; admitted commands land in ``cmds``."""

    def send_scan(self, i: int) -> None:
        """Send robot ``i`` (index) this tick's scan, if it has a binding."""

    def lost(self, i: int, why: str) -> None:
        """Announce that robot ``i``'s agent is lost: its robot stops."""


class AgentsLost(Exception):
    """Lockstep: no agent of a driving robot came back within ``agent_timeout``."""


def wait_for_agents(
    shell: Shell,
    bindings: Bindings,
    need: set[int],
    timeout_s: float,
    ids: Sequence[int],
    cmds: dict[int, msg.Command],
) -> bool:
    """Before tick 0 (or the resumed tick): wait until the binding of every robot in
    ``need`` (indices) is live, up to ``timeout_s``. A binding becomes live with its first
    valid command, so this tick's scan goes to every bound robot not live yet (again every
    RESEND_S); the commands that make them live answer this tick and are kept in ``cmds``.
    False if the time ran out (the missing ids are logged) or ``shell.stop`` was set."""
    alive = bindings.live
    deadline = time.monotonic() + timeout_s
    next_send = 0.0
    while not need <= alive:
        if shell.stop.is_set():
            return False
        now = time.monotonic()
        left = deadline - now
        if left <= 0:
            missing = [ids[i] for i in sorted(need - alive)]
            log.error(
                "agents missing after %.1f s (--agent-timeout): ids %s",
                timeout_s,
                format_ids(missing),
            )
            return False
        if now >= next_send:
            for i in bindings.bound(sorted(need - alive)):
                shell.send_scan(i)
            next_send = now + RESEND_S
        shell.drain(min(left, next_send - now), cmds)
    return True


class Lockstep:
    """Every live agent's command k, or the step timeout, before step k."""

    lockstep = True

    def __init__(
        self,
        shell: Shell,
        bindings: Bindings,
        metrics: RunMetrics,
        ids: Sequence[int],
        step_timeout_s: float,
        agent_timeout_s: float,
    ) -> None:
        self.shell = shell
        self.bindings = bindings
        self.metrics = metrics
        self.ids = ids
        self.step_timeout_s = step_timeout_s
        self.agent_timeout_s = agent_timeout_s
        self.newest: dict[int, msg.Command] = {}  # stays empty: no command outlives its tick

    def start(self) -> None:
        pass

    def accepted(self, i: int, cmd: msg.Command, t_recv: float) -> None:
        pass

    def forget(self, i: int) -> None:
        pass

    def collect(
        self, driving: np.ndarray, cmds: dict[int, msg.Command], t_pub: float
    ) -> dict[int, msg.Command] | None:
        """This tick's commands, by index, once every live driving robot's is in (or the
        step timeout passed since the scans went out at ``t_pub``, perf_counter seconds).
        None: no step (a signal came while the clock was held). Raises ``AgentsLost``."""
        # lockstep time only advances with agents: with none live, hold until one is
        if not any(i in self.bindings.live for i in driving):
            if not self._hold(driving, cmds):
                raise AgentsLost(f"no agent came back within {self.agent_timeout_s} s")
            if self.shell.stop.is_set():
                return None
        self._wait(driving, cmds, t_pub)
        return cmds

    def _hold(self, driving: np.ndarray, cmds: dict[int, msg.Command]) -> bool:
        """No live agent for any driving robot: wait up to agent_timeout for one, sending
        this tick's scan to every bound one (a restarted agent's first valid command makes
        it live, and answers this tick)."""
        log.warning(
            "no agent alive for the driving robots %s: holding the clock",
            format_ids([self.ids[i] for i in driving]),
        )
        deadline = time.monotonic() + self.agent_timeout_s
        next_send = time.monotonic() + RESEND_S
        while not self.shell.stop.is_set():
            if any(i in self.bindings.live for i in driving):
                return True
            now = time.monotonic()
            if now >= deadline:
                return False
            if now >= next_send:
                for i in self.bindings.bound(driving.tolist()):
                    if i not in cmds:
                        self.shell.send_scan(i)
                next_send = now + RESEND_S
            self.shell.drain(min(deadline, next_send) - now, cmds)
        return True

    def _wait(self, driving: np.ndarray, cmds: dict[int, msg.Command], t_pub: float) -> None:
        """Wait for cmd k from every live agent of a driving robot, up to step_timeout. A
        live robot that lets the lease pass without a valid command is lost (a token
        proves nothing): the fleet waits for it at most step_timeout a tick, and only until
        then."""
        deadline = t_pub + self.step_timeout_s
        next_resend = t_pub + RESEND_S
        expected = set(driving.tolist())
        while not self.shell.stop.is_set():
            # set algebra in C: at 256 robots a Python scan of `driving` per inbox batch
            # cost ~6 ms a tick
            waiting = sorted((expected & self.bindings.live).difference(cmds))
            if not waiting:
                return
            now = time.perf_counter()
            if now >= deadline:
                mono = time.monotonic()
                for i in waiting:
                    self.metrics.robots[i].missed_ticks += 1
                    if self.bindings.silent(i, mono):
                        self.shell.lost(i, f"no valid command for {self.bindings.lease:g} s")
                return
            if now >= next_resend:
                # scans and commands travel best-effort (DROP): a lost one is sent again;
                # an agent answers a repeated scan with the command it already computed
                for i in waiting:
                    self.shell.send_scan(i)
                    self.metrics.resends += 1
                next_resend = now + RESEND_S
            self.shell.drain(min(deadline, next_resend) - now, cmds)


class Realtime:
    """A tick every ``period_s`` of wall time, with each robot's newest command."""

    lockstep = False

    def __init__(
        self,
        shell: Shell,
        bindings: Bindings,
        metrics: RunMetrics,
        ids: Sequence[int],
        period_s: float,
        watchdog_s: float,
    ) -> None:
        self.shell = shell
        self.bindings = bindings
        self.metrics = metrics
        self.ids = ids
        self.period_s = period_s
        self.watchdog_s = watchdog_s
        self.newest: dict[int, msg.Command] = {}  # robot index -> its newest admitted command
        self.received: dict[int, float] = {}  # robot index -> [s] perf_counter it came
        self.tripped: set[int] = set()  # robots whose watchdog warning is out
        self.next_t = 0.0  # [s] perf_counter of the next tick

    def start(self) -> None:
        self.next_t = time.perf_counter()

    def accepted(self, i: int, cmd: msg.Command, t_recv: float) -> None:
        self.newest[i] = cmd
        self.received[i] = t_recv

    def forget(self, i: int) -> None:
        self.newest.pop(i, None)
        self.received.pop(i, None)

    def collect(
        self, driving: np.ndarray, cmds: dict[int, msg.Command], t_pub: float
    ) -> dict[int, msg.Command]:
        """Drain until this tick's deadline, then each driving robot's fresh command."""
        self.next_t += self.period_s
        late = time.perf_counter() - self.next_t
        if late > self.period_s:  # the world itself missed a deadline: resynchronise
            self.metrics.missed_deadlines += 1
            self.next_t = time.perf_counter()
        while not self.shell.stop.is_set():
            left = self.next_t - time.perf_counter()
            if left <= 0:
                break
            self.shell.drain(left, cmds)
        return self._fresh(driving)

    def _fresh(self, driving: np.ndarray) -> dict[int, msg.Command]:
        """Each driving robot's newest command, unless older than the watchdog."""
        now = time.perf_counter()
        out: dict[int, msg.Command] = {}
        for i in driving.tolist():
            newest = self.newest.get(i) if i in self.bindings.live else None  # lost: stop now
            if newest is None:
                self.metrics.robots[i].missed_ticks += 1
                continue
            age = now - self.received[i]
            self.metrics.cmd_age_s.append(age)
            if age <= self.watchdog_s:
                out[i] = newest
            else:
                self.metrics.robots[i].missed_ticks += 1
                if i not in self.tripped:
                    self.tripped.add(i)
                    log.warning(
                        "robot %d: no command for %.2f s (--watchdog): stopped", self.ids[i], age
                    )
                if self.bindings.silent(i, time.monotonic()):
                    self.shell.lost(i, f"no valid command for {self.bindings.lease:g} s")
        self.tripped -= set(out)  # a fresh command re-arms the warning
        return out
