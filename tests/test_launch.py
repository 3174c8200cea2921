"""The one launcher (tools/launch/fleet.py) with small Python children standing in for the
vtpc processes, and the one-host manifest ``vtpc-run`` builds in memory. The real runs
through it are tests/test_e2e.py, test_faults.py, test_deploy.py and test_scale.py."""

from __future__ import annotations

import signal
import sys
import threading
import time
from pathlib import Path

import psutil  # type: ignore[import-untyped]  # psutil ships no type stubs
import pytest

from tests.conftest import wait_for
from vtpc.protocol.cli import Stop, stop_on
from vtpc.tools.launch.fleet import Fleet, FleetSpec, Member, NotReady
from vtpc.tools.launch.manifest import members
from vtpc.tools.launch.run import HOST, one_host

# prints "up" once its SIGTERM handler is in place; on SIGTERM appends its name to a file
# and exits 0
GOODBYE = """
import signal, sys
def bye(*_):
    with open(sys.argv[2], "a") as f:
        f.write(sys.argv[1] + "\\n")
    sys.exit(0)
signal.signal(signal.SIGTERM, bye)
print("up", flush=True)
while True:
    signal.pause()
"""
FOREVER = "import signal\nprint('up', flush=True)\nwhile True:\n    signal.pause()"


def _py(code: str, *args: str) -> tuple[str, ...]:
    return (sys.executable, "-c", code, *args)


def _alive(p: psutil.Process) -> bool:
    """Running, not a zombie waiting for a reaper."""
    try:
        return bool(p.status() != psutil.STATUS_ZOMBIE)
    except psutil.NoSuchProcess:
        return False


def test_members_start_in_order_and_all_get_sigterm_at_stop(tmp_path: Path) -> None:
    said = tmp_path / "goodbyes"
    cast = tuple(Member(n, _py(GOODBYE, n, str(said)), ready="up") for n in ("a", "b", "c"))
    with Fleet(FleetSpec(tmp_path / "logs", cast)) as fleet:
        fleet.start()  # each one waited for until it printed "up"
        assert [p.name for p in fleet.procs] == ["a", "b", "c"]
        assert all(p.poll() is None for p in fleet.procs)
        assert (tmp_path / "logs" / "b.log").read_text() == "up\n"
    # every one got SIGTERM (they end together: the order of their goodbyes is theirs)
    assert sorted(said.read_text().split()) == ["a", "b", "c"]
    assert [p.poll() for p in fleet.procs] == [0, 0, 0]
    assert fleet.procs[0].stop() == 0  # once only: the code again, no signal


# on SIGTERM: sleeps argv[1] seconds, then exits 0 (a world writing its record on the way out)
SLOW_GOODBYE = """
import signal, sys, time
def bye(*_):
    time.sleep(float(sys.argv[1]))
    sys.exit(0)
signal.signal(signal.SIGTERM, bye)
print("up", flush=True)
while True:
    signal.pause()
"""
STUBBORN = "import signal\nsignal.signal(signal.SIGTERM, signal.SIG_IGN)\n" + FOREVER


def test_stop_ends_every_member_together_within_one_deadline(tmp_path: Path) -> None:
    # four members that each take 0.8 s to exit after SIGTERM: one after another that would
    # be 3.2 s; together it is one member's time
    cast = tuple(Member(f"s{i}", _py(SLOW_GOODBYE, "0.8"), ready="up") for i in range(4))
    fleet = Fleet(FleetSpec(tmp_path, cast)).start()
    t0 = time.monotonic()
    fleet.stop()
    took = time.monotonic() - t0
    assert [p.poll() for p in fleet.procs] == [0, 0, 0, 0]
    assert 0.8 <= took < 2.0, took
    # one that ignores SIGTERM is SIGKILLed at the shared deadline, the others end cleanly
    cast = (Member("ok", _py(SLOW_GOODBYE, "0.2"), ready="up"),
            Member("stubborn", _py(STUBBORN), ready="up"))  # fmt: skip
    fleet = Fleet(FleetSpec(tmp_path, cast)).start()
    t0 = time.monotonic()
    fleet.stop(grace=1.0)
    took = time.monotonic() - t0
    assert [p.poll() for p in fleet.procs] == [0, -signal.SIGKILL]
    assert 1.0 <= took < 2.5, took


# on SIGTERM: sends SIGINT to its parent (a second Ctrl-C while the fleet stops), then takes
# 0.5 s to exit
CTRL_C_AGAIN = """
import os, signal, sys, time
def bye(*_):
    os.kill(os.getppid(), signal.SIGINT)
    time.sleep(0.5)
    sys.exit(0)
signal.signal(signal.SIGTERM, bye)
print("up", flush=True)
while True:
    signal.pause()
"""


def test_a_signal_during_stop_waits_until_every_member_is_reaped(tmp_path: Path) -> None:
    cast = (Member("a", _py(SLOW_GOODBYE, "0.5"), ready="up"),
            Member("b", _py(CTRL_C_AGAIN), ready="up"),
            Member("c", _py(SLOW_GOODBYE, "0.5"), ready="up"))  # fmt: skip
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    # Python's own SIGINT handler, whatever an earlier test of the session left installed
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        fleet = Fleet(FleetSpec(tmp_path, cast)).start()
        kids = [psutil.Process(p.pid) for p in fleet.procs]
        # raised once the stop is done, not in its middle (Python's own, without a message)
        with pytest.raises(KeyboardInterrupt, match=r"^$"):
            fleet.stop()
        assert [p.poll() for p in fleet.procs] == [0, 0, 0]  # none SIGKILLed, none left
        assert not any(_alive(k) for k in kids)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # it is back
        # a stop event's handler (vtpc-run's) is called as well, after the stop
        stop = Stop()
        stop_on(stop)
        fleet = Fleet(FleetSpec(tmp_path, cast[1:2])).start()
        fleet.stop()
        assert stop.is_set() and stop.signum == signal.SIGINT
        assert fleet.procs[0].poll() == 0
    finally:
        for s, h in before.items():
            signal.signal(s, h)


def test_wait_ends_when_the_world_exits_and_end_gives_its_code(tmp_path: Path) -> None:
    world = Member("world", _py("raise SystemExit(3)"), role="world")
    waiting = Member("agent-0", _py(FOREVER), ready="a line it never prints", role="agent")
    with (
        Fleet(FleetSpec(tmp_path, (world, waiting))) as fleet,
        pytest.raises(NotReady, match=r"did not get ready; see .*agent-0\.log"),
    ):
        fleet.start()  # the world exits while the agent is waited for: no 60 s wait
    cast = (Member("agent-0", _py(FOREVER), ready="up", role="agent"), world)
    with Fleet(FleetSpec(tmp_path, cast)) as fleet:
        fleet.start()
        assert fleet.wait() == "exited"
        assert fleet.end(5.0) == 3
        agent = fleet["agent-0"]
        assert fleet.drain("agent", 0.0) == [agent]  # it does not exit by itself
    assert agent.poll() == -signal.SIGTERM  # the fleet ended it


def test_wait_stops_at_the_stop_event_or_the_limit(tmp_path: Path) -> None:
    world = Member("world", _py(FOREVER), ready="up", role="world")
    stop = threading.Event()
    polls: list[int] = []

    def poll() -> None:  # the third poll sets the event: the wait sees it before a fourth
        polls.append(len(polls))
        if len(polls) == 3:
            stop.set()

    with Fleet(FleetSpec(tmp_path, (world,))) as fleet:
        fleet.start()
        assert fleet.wait(stop=stop, on_poll=poll, every=0.0) == "stopped"
        assert polls == [0, 1, 2]
        assert fleet.end(5.0) == -signal.SIGTERM  # a stopped run's world gets SIGTERM
    with Fleet(FleetSpec(tmp_path, (world,))) as fleet:
        fleet.start()
        assert fleet.wait(limit=0.0) == "limit"
        assert fleet["world"].poll() is None  # wait signals nothing


def test_a_fleet_without_leads_runs_until_stopped(tmp_path: Path) -> None:
    stop = threading.Event()
    router = Member("router", _py(FOREVER), ready="up", role="router")
    with Fleet(FleetSpec(tmp_path, (router,))) as fleet:
        fleet.start()
        assert fleet.leads() == []
        assert fleet.wait(stop=stop, on_poll=stop.set, every=0.0) == "stopped"
        assert fleet.end(0.0) == 0


def test_a_member_that_exits_before_its_ready_line_fails_the_start(tmp_path: Path) -> None:
    quitter = Member("router", _py("raise SystemExit(1)"), ready="up: zid")
    with (
        Fleet(FleetSpec(tmp_path, (quitter,))) as fleet,
        pytest.raises(NotReady, match=r"did not get ready; see .*router\.log"),
    ):
        fleet.start()


def test_stop_ends_the_whole_process_group(tmp_path: Path) -> None:
    # the child starts a grandchild (in the child's session and group) and prints its pid
    parent = (
        "import subprocess, sys, signal\n"
        "g = subprocess.Popen([sys.executable, '-c', 'import signal; signal.pause()'])\n"
        "print(g.pid, flush=True)\n"
        "print('up', flush=True)\n"
        "signal.pause()\n"
    )
    with Fleet(FleetSpec(tmp_path, (Member("p", _py(parent), ready="up"),))) as fleet:
        fleet.start()
        grandchild = psutil.Process(int((tmp_path / "p.log").read_text().split()[0]))
        assert grandchild.is_running()
    # SIGKILL is sent by the time stop returns, not yet acted on
    wait_for(lambda: not _alive(grandchild), 5.0, "the grandchild's end with its group's stop")


def test_one_host_run_is_a_manifest_with_the_commands_vtpc_run_starts(tmp_path: Path) -> None:
    ep = "tcp/127.0.0.1:7999"
    man = one_host("fig13_crossing", tmp_path, [0, 1, 2], ep, planner="dwa", hosts_per_process=2)
    got = [(m.name, m.role, m.argv) for m in members(man, HOST)]
    assert got == [
        ("world", "world", ("vtpc-world", "--scenario", "fig13_crossing", "--world", "default",
                            "--clock", "lockstep", "--listen", ep, "--record",
                            str(tmp_path.resolve()), "--planner", "dwa")),
        ("agent-0-1", "agent", ("vtpc-agent", "--id", "0,1", "--world", "default",
                                "--connect", ep, "--planner", "dwa")),
        ("agent-2", "agent", ("vtpc-agent", "--id", "2", "--world", "default", "--connect", ep,
                              "--planner", "dwa")),
    ]  # fmt: skip
    # no --mode: every process keeps its own default, as vtpc-run always started them
    assert all("--mode" not in m.argv for m in members(man, HOST))
