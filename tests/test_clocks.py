"""The world's clocks (world/clocks.py) over a scripted shell: what a tick is stepped with,
and what is counted when an agent is late or gone. No Zenoh, no world process."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from vtpc.protocol import auth
from vtpc.protocol import messages as msg
from vtpc.world.bindings import Bindings, Grant
from vtpc.world.clocks import AgentsLost, Lockstep, Realtime, wait_for_agents
from vtpc.world.metrics import RunMetrics
from vtpc.world.scenario import load

SC = load("fig13_crossing")  # robots 0 and 1
IDS = [0, 1]


class Shell:
    """Each drain delivers the next scripted batch of (robot index, tick) commands."""

    def __init__(self, bindings: Bindings, macs: dict[int, auth.BindingMac]) -> None:
        self.stop = threading.Event()
        self.bindings = bindings
        self.macs = macs
        self.script: list[list[tuple[int, int]]] = []
        self.scans: list[int] = []  # robot indices sent a scan
        self.lost_ones: list[int] = []

    def drain(self, timeout_s: float, cmds: dict[int, msg.Command]) -> None:
        if not self.script:
            return
        for i, tick in self.script.pop(0):
            c = self.macs[i].sign_command(tick, 0.5, 0.5, (1.0, 1.0), 0.001)
            self.bindings.command(i, c, time.monotonic())
            cmds[i] = c

    def send_scan(self, i: int) -> None:
        self.scans.append(i)

    def lost(self, i: int, why: str) -> None:
        self.lost_ones.append(i)


def _setup(lease: float = 10.0) -> tuple[Bindings, Shell, RunMetrics]:
    b = Bindings("default", IDS, lease=lease)
    macs = {}
    for i in range(2):
        grant = b.request(i, msg.TaskQuery(bytes([i]) * 16), now=time.monotonic())
        assert isinstance(grant, Grant)
        macs[i] = grant.binding.mac
    return b, Shell(b, macs), RunMetrics.of(SC, "lockstep")


def test_tick_0_waits_until_every_agent_is_live() -> None:
    b, shell, _ = _setup()
    shell.script = [[(0, 0)], [], [(1, 0)]]
    cmds: dict[int, msg.Command] = {}
    assert wait_for_agents(shell, b, {0, 1}, 5.0, IDS, cmds)
    assert b.live == {0, 1} and sorted(cmds) == [0, 1]  # their commands answer tick 0
    assert shell.scans[:2] == [0, 1]  # scan 0 went to both bound robots, not live yet


def test_tick_0_gives_up_after_the_agent_timeout(caplog: pytest.LogCaptureFixture) -> None:
    b, shell, _ = _setup()
    shell.script = [[(0, 0)]]
    assert not wait_for_agents(shell, b, {0, 1}, 0.1, IDS, {})
    assert "agents missing after 0.1 s (--agent-timeout): ids 1" in caplog.text


def test_lockstep_steps_when_every_live_agent_answered() -> None:
    b, shell, rm = _setup()
    shell.script = [[(0, 0), (1, 0)]]  # both join with tick 0 ...
    wait_for_agents(shell, b, {0, 1}, 5.0, IDS, {})
    clock = Lockstep(shell, b, rm, IDS, step_timeout_s=5.0, agent_timeout_s=5.0)
    shell.script = [[(1, 1)], [(0, 1)]]  # ... and answer tick 1 one after the other
    got = clock.collect(np.array([0, 1]), {}, time.perf_counter())
    assert got is not None and sorted(got) == [0, 1] and got[0].tick == 1
    assert [r.missed_ticks for r in rm.robots] == [0, 0] and rm.resends == 0


def test_lockstep_steps_without_a_late_agent_and_loses_a_silent_one() -> None:
    b, shell, rm = _setup(lease=0.0)  # any wait in vain is longer than the lease
    shell.script = [[(0, 0), (1, 0)]]
    wait_for_agents(shell, b, {0, 1}, 5.0, IDS, {})
    clock = Lockstep(shell, b, rm, IDS, step_timeout_s=0.05, agent_timeout_s=5.0)
    shell.script = [[(0, 1)]]  # robot 1 never answers tick 1
    got = clock.collect(np.array([0, 1]), {}, time.perf_counter())
    assert got is not None and sorted(got) == [0]
    assert [r.missed_ticks for r in rm.robots] == [0, 1] and shell.lost_ones == [1]
    assert b.live == {0}


def test_lockstep_with_no_live_agent_holds_then_gives_up() -> None:
    b, shell, rm = _setup()  # bound, but no agent ever commands
    clock = Lockstep(shell, b, rm, IDS, step_timeout_s=5.0, agent_timeout_s=0.05)
    with pytest.raises(AgentsLost, match=r"no agent came back within 0\.05 s"):
        clock.collect(np.array([0, 1]), {}, time.perf_counter())


def test_realtime_stops_a_robot_whose_newest_command_is_too_old() -> None:
    b, shell, rm = _setup()
    shell.script = [[(0, 0), (1, 0)]]
    wait_for_agents(shell, b, {0, 1}, 5.0, IDS, {})
    clock = Realtime(shell, b, rm, IDS, period_s=0.01, watchdog_s=0.5)
    now = time.perf_counter()
    fresh = shell.macs[0].sign_command(3, 0.5, 0.5, (1.0, 1.0), 0.001)
    stale = shell.macs[1].sign_command(2, 0.4, 0.4, (1.0, 1.0), 0.001)
    clock.accepted(0, fresh, now)
    clock.accepted(1, stale, now - 1.0)  # 1 s old: past the 0.5 s watchdog
    clock.start()
    got = clock.collect(np.array([0, 1]), {}, now)
    assert got == {0: fresh}
    assert [r.missed_ticks for r in rm.robots] == [0, 1] and clock.tripped == {1}
    clock.forget(1)  # its agent lost: nothing of it is kept
    assert 1 not in clock.newest and 1 not in clock.received
