"""The agent process's main loop (agents/loop.py ``AgentLoop``) with a fake transport: scripted
scans and events in, the commands it sends out. No Zenoh: the loop's logic only (the real
processes are tests/test_e2e.py and tests/test_faults.py)."""

from __future__ import annotations

import queue
import threading

import pytest

from vtpc.agents.loop import (
    EXIT_ERROR,
    EXIT_OK,
    AgentCore,
    AgentInbox,
    AgentLoop,
    EventIn,
    ScanIn,
    WorldLive,
)
from vtpc.protocol import auth, keys
from vtpc.protocol import messages as msg
from vtpc.world.sonar import P3DX_SONAR

KEY = bytes(range(32))  # robot 0's binding key, from the task reply
NEW_KEY = bytes(range(32, 64))  # the binding a resumed world hands out
FREE = [4.0] * 16  # no echo on any sonar (4 m: the range)


def _task(robot: int = 0, key: bytes = KEY) -> msg.Task:
    # the goal 5 m straight ahead of the start: free space drives both wheels at 0.5 m/s
    return msg.Task(
        robot=robot,
        start=(0.0, 0.0, 0.0),
        goal=(5.0, 0.0),
        radius=0.25,
        wheel_base=0.33,
        max_wheel_speed=0.5,
        sonar_poses=[(p[0], p[1], p[2]) for p in P3DX_SONAR.tolist()],
        sonar_range=4.0,
        dt=0.05,
        goal_tolerance=0.01,
        scenario="t",
        planner="vtpc",
        binding_key=key,
    )


class FakeTransport:
    """Keeps what the loop sends; answers a repeated task query with ``next_task``."""

    def __init__(self, watched: bool = False, next_task: msg.Task | None = None) -> None:
        self.cmds: list[tuple[int, msg.Command]] = []
        self.traces: list[tuple[int, msg.PlanTrace]] = []
        self.watched = watched
        self.next_task = next_task
        self.proofs: list[bool] = []  # per task query: did it carry a valid proof of our key

    def send_cmd(self, cmd: msg.Command, robot: int) -> None:
        self.cmds.append((robot, cmd))

    def send_trace(self, trace: msg.PlanTrace, robot: int) -> None:
        self.traces.append((robot, trace))

    def traced(self, robot: int) -> bool:
        return self.watched

    def fetch_task(self, robot: int, deadline: float, holder: auth.BindingMac) -> msg.Task:
        nonce = bytes(16)
        self.proofs.append(
            auth.BindingMac(KEY, "default", robot).check_proof(nonce, holder.proof(nonce))
        )
        assert self.next_task is not None
        return self.next_task


def _scan(tick: int, key: bytes = KEY, robot: int = 0) -> ScanIn:
    s = auth.BindingMac(key, "default", robot).sign_scan(tick, 0.05 * tick, (0.0, 0.0, 0.0), FREE)
    data = msg.encode(s)
    return ScanIn(keys.scan("default", robot), data, len(data))


def _finished(key: bytes = KEY) -> EventIn:
    macs = {0: auth.BindingMac(key, "default", 0).finished(9, 0.45, True, "all_done")}
    data = msg.encode(msg.Finished(9, 0.45, True, "all_done", macs))
    return EventIn(data, len(data))


def _run(items: list[AgentInbox], transport: FakeTransport, **kw: float) -> tuple[int, AgentLoop]:
    inbox: queue.Queue[AgentInbox] = queue.Queue()
    for it in items:
        inbox.put(it)
    loop = AgentLoop({0: AgentCore(_task())}, transport, threading.Event(), "default", **kw)
    return loop.run(inbox), loop


def test_each_scan_gets_its_command_and_finished_ends_the_loop() -> None:
    fake = FakeTransport()
    forged = _scan(2, key=bytes(32))  # tagged under a key that is not our binding's
    junk = ScanIn(keys.scan("default", 0), b"\xc1", 1)
    huge = ScanIn(keys.scan("default", 0), b"", msg.MAX_PAYLOAD + 1)
    untagged_end = _finished(key=bytes(32))  # a Finished our world did not tag: ignored
    items: list[AgentInbox] = [_scan(0), _scan(0), _scan(1), forged, junk, huge, untagged_end]
    items.append(_finished())
    items.append(_scan(2))  # after Finished: never answered
    code, loop = _run(items, fake)
    assert code == EXIT_OK
    mac = auth.BindingMac(KEY, "default", 0)
    assert [(r, c.tick) for r, c in fake.cmds] == [(0, 0), (0, 0), (0, 1)]
    assert fake.cmds[1][1] is fake.cmds[0][1]  # the re-sent scan: the same command again
    for _, c in fake.cmds:
        assert mac.check_command(c)  # tagged as the world checks it
        # goal dead ahead, no echo: Δθ = 0, both wheels at the max speed, 0.5 m/s
        assert (c.v_right, c.v_left) == pytest.approx((0.5, 0.5))
    assert fake.traces == []  # nobody watches: no trace built
    assert loop.rejected == {
        "scan:bad_mac": 1,
        "scan:undecodable": 1,
        "scan:oversized": 1,
        "event:bad_mac": 1,
    }


def test_a_watched_robot_sends_its_trace_with_each_new_command() -> None:
    fake = FakeTransport(watched=True)
    code, _ = _run([_scan(0), _scan(0), _scan(1), _finished()], fake)
    assert code == EXIT_OK
    # the repeated scan gets its command again but no second trace (the viewer has it)
    assert [(r, t.tick) for r, t in fake.traces] == [(0, 0), (0, 1)]
    assert fake.traces[0][1].waypoint == fake.cmds[0][1].waypoint == pytest.approx((0.6, 0.0))


def test_scans_of_robots_not_hosted_here_are_dropped_silently() -> None:
    fake = FakeTransport()
    code, loop = _run([_scan(0, robot=3), _finished()], fake)
    assert code == EXIT_OK and fake.cmds == [] and loop.rejected == {}


def test_a_resumed_world_rebinds_and_the_old_key_stops_counting() -> None:
    fake = FakeTransport(next_task=_task(key=NEW_KEY))
    items: list[AgentInbox] = [_scan(0), _scan(1), WorldLive(False), WorldLive(True)]
    items += [_scan(5), _scan(0, key=NEW_KEY), _finished(key=NEW_KEY)]
    code, loop = _run(items, fake)
    assert code == EXIT_OK
    assert fake.proofs == [True]  # asked again with the proof of the binding it held
    new = auth.BindingMac(NEW_KEY, "default", 0)
    ticks = [c.tick for _, c in fake.cmds]
    assert ticks == [0, 1, 0]  # the new binding counts ticks from 0 again
    assert new.check_command(fake.cmds[2][1])
    assert loop.rejected == {"scan:bad_mac": 1}  # the old key's scan 5


def test_the_world_gone_longer_than_its_timeout_is_an_error() -> None:
    fake = FakeTransport()
    code, loop = _run([_scan(0), WorldLive(False)], fake, world_timeout=0.2)
    assert code == EXIT_ERROR and [c.tick for _, c in fake.cmds] == [0]
    assert loop.world_gone_at is not None
