"""Across real network boundaries: Linux network namespaces that the tests create and remove.

Three hosts, one namespace each: ``W`` runs the world (and its router), ``A`` runs agent 0,
``B`` runs agent 1. A bridge inside ``W`` joins them: W is 10.77.0.1, A 10.77.0.2,
B 10.77.0.3 (addresses that exist only inside these namespaces; nothing touches the host's
interfaces and nothing is routed out). Every process is started with
``ip netns exec NS ...`` through the launcher's ``Fleet`` (stopped by process group) and uses
the deployment configs in ``deployments/``.

A cut link is ``ip link set eth0 down`` on the agent host's side, shorter than the Zenoh
lease (10 s in the configs): TCP keeps the connection, Zenoh keeps the session and the
agent's liveliness token, so the world sees a silent agent, not a lost one. The test with
a cut longer than the lease is in ``test_cut_longer_than_the_lease_loses_the_agent...``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import time
from collections.abc import Iterator
from itertools import count, pairwise
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import wait_for
from vtpc.tools.launch.fleet import Fleet, FleetSpec, Member
from vtpc.tools.launch.procs import Proc, program, wait_all

pytestmark = pytest.mark.netns

DEPLOY = Path(__file__).resolve().parents[1] / "deployments"
WORLD_IP = "10.77.0.1"
HOSTS = {"a": "10.77.0.2", "b": "10.77.0.3"}  # agent host -> its address
PORT = 7447  # each namespace has its own ports: the default is free in ours
_serial = count()


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check, timeout=10)


class Net:
    """Namespaces ``<prefix>-w``, ``-a``, ``-b`` bridged in ``-w``; processes run inside them."""

    def __init__(self, tmp: Path) -> None:
        self.prefix = f"vtpc-{os.getpid()}-{next(_serial)}"
        self.ns = {h: f"{self.prefix}-{h}" for h in ("w", *HOSTS)}
        self.tmp = tmp
        self.fleet = Fleet(FleetSpec(tmp))  # its processes, logs in TMP/NAME.log
        self.made: list[str] = []

    def create(self) -> None:
        for ns in self.ns.values():
            _ip("netns", "add", ns)
            self.made.append(ns)
            _ip("-n", ns, "link", "set", "lo", "up")
        w = self.ns["w"]
        _ip("-n", w, "link", "add", "br0", "type", "bridge")
        _ip("-n", w, "addr", "add", f"{WORLD_IP}/24", "dev", "br0")
        _ip("-n", w, "link", "set", "br0", "up")
        for h, addr in HOSTS.items():
            # the veth pair is made inside W and its far end moved straight into the host's
            # namespace: the root namespace never holds either end
            _ip(
                "-n",
                w,
                "link",
                "add",
                f"p{h}",
                "type",
                "veth",
                "peer",
                "name",
                "eth0",
                "netns",
                self.ns[h],
            )
            _ip("-n", w, "link", "set", f"p{h}", "master", "br0")
            _ip("-n", w, "link", "set", f"p{h}", "up")
            _ip("-n", self.ns[h], "addr", "add", f"{addr}/24", "dev", "eth0")
            _ip("-n", self.ns[h], "link", "set", "eth0", "up")

    def delete(self) -> None:
        for ns in reversed(self.made):
            _ip("netns", "del", ns, check=False)
        self.made.clear()

    def start(self, host: str, name: str, *argv: str) -> Proc:
        """Run console script ``argv[0]`` (from this venv) inside host ``host``'s namespace."""
        inside = (shutil.which("ip") or "ip", "netns", "exec", self.ns[host])
        role = argv[0].removeprefix("vtpc-")
        return self.fleet.launch(Member(name, (*inside, *program(argv[0]), *argv[1:]), role=role))

    def link(self, host: str, up: bool) -> None:
        _ip("-n", self.ns[host], "link", "set", "eth0", "up" if up else "down")

    def log(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text(errors="replace")

    def stop_all(self) -> None:
        self.fleet.stop()
        self.fleet.procs.clear()

    # --- the fleet ----------------------------------------------------------------------

    def world_router(self, *extra: str, record: Path) -> Proc:
        """vtpc-world as the world host's router (deployments/world-router.json5)."""
        return self.start(
            "w",
            "world",
            "vtpc-world",
            "--scenario",
            "fig13_crossing",
            "--record",
            str(record),
            "--mode",
            "router",
            "--zenoh-config",
            str(DEPLOY / "world-router.json5"),
            "--listen",
            f"tcp/{WORLD_IP}:{PORT}",
            *extra,
        )

    def router_and_client_world(self, *extra: str, record: Path) -> tuple[Proc, Proc]:
        """vtpc-router on the world host (world-router.json5, on W's bridge address and its
        loopback) and vtpc-world as a client of it over W's loopback."""
        r = self.start(
            "w",
            "router",
            "vtpc-router",
            "--config",
            str(DEPLOY / "world-router.json5"),
            "--listen",
            f"tcp/{WORLD_IP}:{PORT}",
            "--listen",
            f"tcp/127.0.0.1:{PORT}",
        )
        w = self.start(
            "w",
            "world",
            "vtpc-world",
            "--scenario",
            "fig13_crossing",
            "--record",
            str(record),
            "--mode",
            "client",
            "--zenoh-config",
            str(DEPLOY / "agent-client.json5"),
            "--connect",
            f"tcp/127.0.0.1:{PORT}",
            *extra,
        )
        return r, w

    def agent(self, host: str, rid: int, *extra: str, name: str | None = None) -> Proc:
        """vtpc-agent in client mode to the world host (deployments/agent-client.json5)."""
        return self.start(
            host,
            name or f"agent-{rid}",
            "vtpc-agent",
            "--id",
            str(rid),
            "--mode",
            "client",
            "--zenoh-config",
            str(DEPLOY / "agent-client.json5"),
            "--connect",
            f"tcp/{WORLD_IP}:{PORT}",
            *extra,
        )


def _cleanup_stale() -> None:
    """Remove namespaces left by an earlier test process that died before its teardown."""
    out = _ip("netns", "list", check=False).stdout
    for m in re.finditer(r"^(vtpc-(\d+)-\d+-[wab])\b", out, re.M):
        pid = int(m.group(2))
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            _ip("netns", "del", m.group(1), check=False)
        except PermissionError:
            pass


@pytest.fixture
def net(tmp_path: Path) -> Iterator[Net]:
    if shutil.which("ip") is None:
        pytest.skip("network namespaces: the `ip` command (iproute2) is not installed")
    if os.geteuid() != 0:
        pytest.skip("network namespaces: creating them needs root")
    _cleanup_stale()
    n = Net(tmp_path)
    try:
        try:
            n.create()
        except subprocess.CalledProcessError as e:
            pytest.skip(
                f"network namespaces cannot be made here: `{' '.join(e.cmd)}`: "
                f"{(e.stderr or '').strip()}"
            )
        yield n
    finally:
        n.stop_all()
        n.delete()


# --- helpers --------------------------------------------------------------------------------


Tick = dict[str, Any]  # one line of trajectory.jsonl


def _ticks(path: Path) -> list[Tick]:
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    out: list[Tick] = []
    for line in lines:
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:  # the line being written right now
            break
    return out


def _wait_ticks(path: Path, n: int, timeout: float = 60.0) -> int:
    """Wait until ``path`` holds at least ``n`` ticks; the number it holds."""

    def ticks() -> int:
        k = len(_ticks(path))
        return k if k >= n else 0

    return wait_for(ticks, timeout, f"{path} holding {n} ticks", poll=0.02)


def _finish(net: Net, world: Proc, agents: list[Proc], out: Path, timeout: float) -> dict[str, Any]:
    try:
        code = world.wait(timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the world did not finish in {timeout} s:\n{net.log('world')[-3000:]}")
    assert code == 0, net.log("world")[-3000:]
    assert wait_all(agents, 10.0), "agents did not exit after Finished"
    m: dict[str, Any] = json.loads((out / "metrics.json").read_text())
    return m


def _assert_reached(m: dict[str, Any]) -> None:
    assert m["all_reached"] and m["collisions"] == 0, m
    assert m["finish_reason"] == "all_done"
    for r in m["robots"]:
        assert r["reached"] and r["collisions"] == 0


def _robot(tick: Tick, rid: int) -> dict[str, Any]:
    return next(r for r in tick["robots"] if r["id"] == rid)


def _pose(tick: Tick, rid: int) -> tuple[float, ...]:
    return tuple(_robot(tick, rid)["pose"])


# --- tests ----------------------------------------------------------------------------------


def test_lockstep_fig13_across_three_namespaces(net: Net, tmp_path: Path) -> None:
    out = tmp_path / "run"
    world = net.world_router(record=out)
    a0 = net.agent("a", 0)
    a1 = net.agent("b", 1)
    m = _finish(net, world, [a0, a1], out, 120)
    _assert_reached(m)
    assert all(r["missed_ticks"] == 0 for r in m["robots"])
    assert a0.wait() == 0 and a1.wait() == 0


def _runs(traj: list[Tick], rid: int) -> list[tuple[int, int, bool]]:
    """Robot ``rid``'s driving ticks grouped into (first, last, had a command) runs."""
    out: list[tuple[int, int, bool]] = []
    for t in traj:
        st = _robot(t, rid)
        if st["status"] != "driving":
            continue
        has = st["cmd"] is not None
        if out and out[-1][2] == has:
            out[-1] = (out[-1][0], t["tick"], has)
        else:
            out.append((t["tick"], t["tick"], has))
    return out


def test_lockstep_cut_link_holds_the_world_within_step_timeout_then_completes(
    net: Net, tmp_path: Path
) -> None:
    """B's link goes down for 2 s: every tick in the cut waits --step-timeout (0.25 s) for
    robot 1, counts a missed tick and advances with robot 1 standing still (robot 0 keeps
    its commands); when the link is back the run completes."""
    step, cut = 0.25, 2.0
    out = tmp_path / "run"
    traj_path = out / "trajectory.jsonl"
    world = net.world_router("--step-timeout", str(step), record=out)
    a0 = net.agent("a", 0)
    a1 = net.agent("b", 1)
    _wait_ticks(traj_path, 100)
    net.link("b", up=False)
    k_cut = len(_ticks(traj_path))  # read after the cut: no earlier than the cut's tick
    time.sleep(cut)  # the cut under test lasts this long
    k_back = len(_ticks(traj_path))
    net.link("b", up=True)
    m = _finish(net, world, [a0, a1], out, 120)
    _assert_reached(m)

    # held: the world advanced at most one tick per step timeout (2.0 s / 0.25 s = 8, +2 for
    # the tick in flight at either end) and did not freeze (half of that on a loaded machine)
    assert cut / step / 2 <= k_back - k_cut <= cut / step + 2, (k_cut, k_back)
    traj = _ticks(traj_path)
    r0, r1 = (next(r for r in m["robots"] if r["id"] == k) for k in (0, 1))
    assert r0["missed_ticks"] == 0  # A's host was not cut
    missed = [
        t for t in traj[1:] if _robot(t, 1)["cmd"] is None and _robot(t, 1)["status"] == "driving"
    ]
    # every missed tick is in the trajectory (no command recorded) and counted in metrics
    assert r1["missed_ticks"] == len(missed) >= cut / step / 2
    # ... and in each of them robot 1 stood still while robot 0 moved
    by_tick = {t["tick"]: t for t in traj}
    for t in missed:
        before = by_tick[t["tick"] - 1]
        assert _pose(t, 1) == _pose(before, 1)
        assert _pose(t, 0) != _pose(before, 0)
    # the misses are the cut (one run of them, starting no later than the cut was seen)
    gaps = [r for r in _runs(traj[1:], 1) if not r[2]]
    assert len(gaps) == 1 and gaps[0][0] <= k_cut + 1, gaps


def test_realtime_fig13_cut_link_stops_the_robot_within_the_watchdog_then_completes(
    net: Net, tmp_path: Path
) -> None:
    """Real time at 100 Hz (5x the 20 Hz pulse), watchdog 0.3 s = 30 ticks, a separate
    vtpc-router on the world host. B's link goes down for 2 s: robot 1's pose stops changing
    within the watchdog plus a tick of the cut, the world keeps its clock (robot 0 drives
    on), and after the link is back robot 1 resumes and both reach their goals."""
    rate, watchdog, cut = 100.0, 0.3, 2.0
    out = tmp_path / "run"
    traj_path = out / "trajectory.jsonl"
    _r, world = net.router_and_client_world(
        "--clock", "realtime", "--rate", str(rate), "--watchdog", str(watchdog), record=out
    )
    a0 = net.agent("a", 0)
    a1 = net.agent("b", 1)
    _wait_ticks(traj_path, 150)
    net.link("b", up=False)
    k_cut = len(_ticks(traj_path))
    time.sleep(cut)  # the cut under test lasts this long
    k_back = len(_ticks(traj_path))
    net.link("b", up=True)
    m = _finish(net, world, [a0, a1], out, 120)
    _assert_reached(m)

    traj = _ticks(traj_path)
    # real time does not wait for anyone: the clock ran on through the cut (nominally 200
    # ticks; a fifth of that is loose enough for a loaded 2-core machine and still far
    # above the 2.0 s / 0.3 s = 7 ticks of a world that waited a watchdog per tick)
    assert k_back - k_cut >= 0.2 * cut * rate, (k_cut, k_back)
    # the last tick robot 1 moved, around the cut
    window = [t for t in traj if k_cut - 60 <= t["tick"] <= k_back]
    moved = [b["tick"] for a, b in pairwise(window) if _pose(b, 1) != _pose(a, 1)]
    last_move = max(moved)
    assert last_move <= k_cut + watchdog * rate + 1, (k_cut, last_move)
    # ... then it stood still until the link came back, while robot 0 kept driving
    still = [t for t in window if t["tick"] >= last_move]
    assert len({_pose(t, 1) for t in still}) == 1
    assert len({_pose(t, 0) for t in still}) > 0.25 * len(still)
    assert "robot 1: no command for" in net.log("world") and "--watchdog" in net.log("world")
    r1 = next(r for r in m["robots"] if r["id"] == 1)
    assert r1["missed_ticks"] >= k_back - last_move - 1
    assert m["command_age_ms"]["p50"] < 1e3 * watchdog  # outside the cut, commands are fresh


@pytest.mark.slow
def test_cut_longer_than_the_lease_loses_the_agent_and_its_reconnection_rejoins(
    net: Net, tmp_path: Path
) -> None:
    """With a 1 s lease (``--cfg transport/link/tx/lease:1000`` on every process), a cut
    kept until the world reports the agent lost (+1 s) outlives the session: the router
    closes it, agent 1's token goes, the world reports AgentLost and robot 1 stays where it
    is ("lost"). The agent process survives (it waits --world-timeout for the world's
    token); its client session reconnects by itself when the link is back, the token
    returns and the run completes."""
    lease = ("--cfg", "transport/link/tx/lease:1000")
    out = tmp_path / "run"
    traj_path = out / "trajectory.jsonl"
    world = net.world_router("--step-timeout", "0.25", "--agent-timeout", "10", *lease, record=out)
    a0 = net.agent("a", 0, *lease)
    a1 = net.agent("b", 1, *lease)
    _wait_ticks(traj_path, 100)
    net.link("b", up=False)
    wait_for(lambda: "agent 1 lost" in net.log("world"), 30, lambda: net.log("world"))
    time.sleep(1.0)  # the cut under test outlasts the loss by 1 s
    net.link("b", up=True)
    m = _finish(net, world, [a0, a1], out, 120)
    _assert_reached(m)
    log = net.log("world")
    assert "agent 1 is up" in log.split("agent 1 lost")[1]
    lost = [t for t in _ticks(traj_path) if _robot(t, 1)["status"] == "lost"]
    assert lost and len({_pose(t, 1) for t in lost}) == 1
