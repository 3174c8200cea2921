"""Issue 13's attacks, from outside: the real ``vtpc-world`` and ``vtpc-agent`` processes and
an attacker session on the same bus that knows the protocol (DESIGN.md is public) but not
the keys. The attacker uses only ``zenoh``, ``msgspec`` and the standard library — no vtpc
module: its messages are the structs below, written from the contract.

Every test asserts the outcome: in lockstep the robots' poses in ``trajectory.jsonl`` equal
a clean run's tick for tick, exit codes are right, memory stays bounded. What the open bus
does NOT give (a session that binds a robot before its agent owns it) is shown too.
"""

from __future__ import annotations

import hashlib
import json
import secrets
import signal
import struct
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import psutil  # type: ignore[import-untyped]  # psutil ships no type stubs
import pytest
import zenoh

from tests.conftest import Launcher, wait_for

W = "default"
SCENARIO = """\
name = "atk_cross"
description = "Two robots crossing in a 10 m room: the attack tests' short lockstep run."
dt = 0.05
max_time = 60.0
seed = 7
bounds = [0.0, 0.0, 10.0, 10.0]

[robot]
planner = "vtpc"

[[robots]]
id = 0
start = [1.5, 1.5, 0.785398]
goal = [8.5, 8.5]

[[robots]]
id = 1
start = [1.0, 9.0, -0.785398]
goal = [8.5, 1.5]

[[circles]]
center = [6.5, 4.0]
radius = 0.4
"""


# --- the attacker's side: zenoh + msgspec, from the contract ----------------------------


def k_cmd(r: int | str) -> str:
    return f"vtpc/@v1/{W}/robot/{r}/cmd"


def k_scan(r: int) -> str:
    return f"vtpc/@v1/{W}/robot/{r}/scan"


def k_task(r: int) -> str:
    return f"vtpc/@v1/{W}/srv/task/{r}"


K_EVENTS = f"vtpc/@v1/{W}/events"
K_SCENARIO = f"vtpc/@v1/{W}/srv/scenario"


class Cmd(msgspec.Struct, array_like=True):
    tick: int
    v_right: float
    v_left: float
    waypoint: tuple[float, float]
    compute_s: float
    mac: bytes = b""


class Scan(msgspec.Struct, array_like=True):
    tick: int
    t: float
    pose: tuple[float, float, float]
    ranges: list[float]
    mac: bytes = b""


class Finished(msgspec.Struct, tag=True):
    tick: int
    t: float
    all_reached: bool
    reason: str
    macs: dict[int, bytes] = {}


class Query(msgspec.Struct, array_like=True):
    nonce: bytes
    proof: bytes = b""
    auth: bytes = b""


class Refusal(msgspec.Struct, array_like=True):
    code: str
    reason: str
    auth: bytes = b""


class Task(msgspec.Struct):
    robot: int
    goal: tuple[float, float]
    binding_key: bytes = b""


enc = msgspec.msgpack.encode


def _session(ep: str, *, listen: bool = False, mode: str = "peer") -> zenoh.Session:
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("listen/endpoints" if listen else "connect/endpoints", json.dumps([ep]))
    return zenoh.open(c)


def _sub(s: zenoh.Session, key: str) -> zenoh.Subscriber[zenoh.handlers.Handler[zenoh.Sample]]:
    """Sniff ``key`` (others' messages only; newest 1024 kept: a slow attacker never holds
    up its own session)."""
    return s.declare_subscriber(
        key, zenoh.handlers.RingChannel(1024), allowed_origin=zenoh.Locality.REMOTE
    )


def _pub(
    s: zenoh.Session,
    key: str,
    *,
    express: bool | None = None,
    priority: zenoh.Priority | None = None,
    congestion_control: zenoh.CongestionControl | None = None,
) -> zenoh.Publisher:
    """A publisher to others only (None: Zenoh's default)."""
    return s.declare_publisher(
        key,
        allowed_destination=zenoh.Locality.REMOTE,
        express=express,
        priority=priority,
        congestion_control=congestion_control,
    )


def _matching(pub: zenoh.Publisher) -> bool:
    """Whether a subscriber elsewhere matches ``pub`` (zenoh-python 1.x returns a
    MatchingStatus, whose ``matching`` says so; its type stub says bool)."""
    return bool(getattr(pub.matching_status, "matching", False))


def _round_trip(s: zenoh.Session) -> None:
    """Ask the world for its scenario and wait for the answer: whatever this session sent
    or declared before the query (on the same link, at no lower priority) has then
    reached the world."""
    wait_for(lambda: list(s.get(K_SCENARIO, timeout=1.0)), 10, "the world's scenario reply")


def _ask(s: zenoh.Session, rid: int) -> list[tuple[str, object]]:
    """One task query of our own: ("ok", Task) or ("err", Refusal) per reply."""
    out: list[tuple[str, object]] = []
    q = enc(Query(secrets.token_bytes(16)))
    remote = zenoh.Locality.REMOTE  # not our own queryables
    for r in s.get(k_task(rid), payload=q, timeout=1.0, allowed_destination=remote):
        if r.ok is not None:
            out.append(("ok", msgspec.msgpack.decode(r.ok.payload.to_bytes(), type=Task)))
        elif r.err is not None and str(r.err.encoding) != "zenoh/string":
            # (Zenoh's own reply when the world does not answer within the timeout is an
            # error "Timeout" encoded zenoh/string: no answer, not a refusal)
            out.append(("err", msgspec.msgpack.decode(r.err.payload.to_bytes(), type=Refusal)))
    return out


def _cmd_tag(key: bytes, rid: int, c: Cmd) -> bytes:
    """The contract's command tag (protocol/auth.py's docstring), for a key we hold."""
    head = struct.pack("<H", len(W)) + W.encode() + struct.pack("<Q", rid)
    data = struct.pack("<q5d", c.tick, c.v_right, c.v_left, *c.waypoint, c.compute_s)
    return hashlib.blake2b(head + data, key=key, digest_size=16, person=b"vtpc/cmd").digest()


# --- the harness --------------------------------------------------------------------------


Poses = list[tuple[int, list[list[float]]]]  # per tick: (tick, each robot's pose)


def _poses(out: Path) -> Poses:
    lines = (out / "trajectory.jsonl").read_text().splitlines()
    return [(t["tick"], [r["pose"] for r in t["robots"]]) for t in map(json.loads, lines)]


def _lines(out: Path) -> int:
    p = out / "trajectory.jsonl"
    return p.read_text().count("\n") if p.exists() else 0


def _up(la: Launcher) -> bool:
    return "world 'default' up" in la.log("world")


def _metrics(out: Path) -> dict[str, Any]:
    m: dict[str, Any] = json.loads((out / "metrics.json").read_text())
    return m


@pytest.fixture(scope="module")
def scen(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("scenario") / "atk_cross.toml"
    p.write_text(SCENARIO)
    return p


@pytest.fixture(scope="module")
def clean(scen: Path, tmp_path_factory: pytest.TempPathFactory) -> Poses:
    """The reference: the same run with nobody attacking."""
    tmp = tmp_path_factory.mktemp("clean")
    la = Launcher(tmp)
    try:
        world = la.world(str(scen), record=tmp / "run")
        agents = la.agent("0,1")
        assert world.wait(60) == 0, la.log("world")
        assert agents.wait(10) == 0
    finally:
        la.stop_all()
    m = _metrics(tmp / "run")
    assert m["all_reached"] and m["collisions"] == 0 and m["rejected"] == {}
    return _poses(tmp / "run")


@pytest.fixture
def fleet_key(tmp_path: Path) -> Path:
    p = tmp_path / "fleet.key"
    p.write_text(secrets.token_hex(32) + "\n")
    p.chmod(0o600)
    return p


# --- commands -------------------------------------------------------------------------------


def test_sniffed_tags_forge_no_command(
    launcher: Launcher, scen: Path, clean: Poses, tmp_path: Path
) -> None:
    """Robot 1's commands are sniffed; each sniffed tag is sent again for the next three
    ticks, with altered speeds and with another way-point, and every scan of robot 1 is
    answered before its agent does, with the newest sniffed tag. Nothing of it is applied."""
    out = tmp_path / "run"
    world = launcher.world(str(scen), record=out)
    sent = 0
    with _session(launcher.endpoint) as s:
        cmds = _sub(s, k_cmd(1))
        scans = _sub(s, k_scan(1))
        pub = _pub(s, k_cmd(1), express=True, priority=zenoh.Priority.REAL_TIME)
        agents = launcher.agent("0,1")
        last: Cmd | None = None
        while world.poll() is None:
            idle = True
            sc = scans.try_recv()
            if sc is not None and last is not None:
                tick = msgspec.msgpack.decode(sc.payload.to_bytes(), type=Scan).tick
                pub.put(enc(Cmd(tick, 0.5, -0.5, last.waypoint, 1e-4, last.mac)))
                sent, idle = sent + 1, False
            c = cmds.try_recv()
            if c is not None:
                last = msgspec.msgpack.decode(c.payload.to_bytes(), type=Cmd)
                for forged in (
                    *(msgspec.structs.replace(last, tick=last.tick + k) for k in (1, 2, 3)),
                    msgspec.structs.replace(last, v_right=0.5, v_left=-0.5),
                    msgspec.structs.replace(last, waypoint=(0.0, 0.0)),
                ):
                    pub.put(enc(forged))
                    sent += 1
                idle = False
            if idle:
                time.sleep(0.0005)  # nothing to read yet: the attacker yields the core
    assert world.wait(5) == 0, launcher.log("world")
    assert agents.wait(10) == 0
    m = _metrics(out)
    assert sent > 400  # ~2 a tick at least, over 287 ticks
    # every forgery that reached the world failed its tag; some are lost on the way
    # (commands travel best-effort, and a loaded 2-core machine drops more: 88 % arrived in
    # one CI run), so the count is a floor, and the trajectories below are the proof
    assert m["rejected"]["bad_mac"] > 0.5 * sent, (m["rejected"], sent)
    # besides the forgeries only the robot's own agent answering a scan the world re-sent
    # (world/clocks.py, after 0.1 s without its command: a loaded machine) may be dropped
    assert set(m["rejected"]) - {"duplicate"} == {"bad_mac"}, m["rejected"]
    assert _poses(out) == clean


# --- world messages -------------------------------------------------------------------------


def test_forged_scans_and_finished_with_sniffed_values_change_nothing(
    launcher: Launcher, scen: Path, clean: Poses, tmp_path: Path
) -> None:
    """Each sniffed scan of robot 1 is sent again for the next tick with every sonar
    echoing at 0.3 m (a blinded robot would swerve), with its sniffed tag; a Finished
    carrying sniffed tags for both robots goes out every 20 ms. No agent ends early, no
    robot deviates."""
    out = tmp_path / "run"
    world = launcher.world(str(scen), record=out)
    forged_scans = forged_fin = 0
    with _session(launcher.endpoint) as s:
        scans = _sub(s, k_scan(1))
        scan_pub = _pub(s, k_scan(1), express=True, priority=zenoh.Priority.REAL_TIME)
        ev_pub = _pub(s, K_EVENTS, priority=zenoh.Priority.INTERACTIVE_HIGH)
        agents = launcher.agent("0,1")
        next_fin = 0.0
        last: Scan | None = None
        while world.poll() is None:
            sc = scans.try_recv()
            if sc is not None:
                last = msgspec.msgpack.decode(sc.payload.to_bytes(), type=Scan)
                blind = Scan(last.tick + 1, last.t + 0.05, last.pose, [0.3] * 16, last.mac)
                scan_pub.put(enc(blind))
                scan_pub.put(enc(msgspec.structs.replace(blind, tick=last.tick + 2)))
                forged_scans += 2
            if last is not None and time.monotonic() >= next_fin:
                for macs in ({0: last.mac, 1: last.mac}, {}):
                    ev_pub.put(enc(Finished(last.tick, last.t, True, "all_done", macs)))
                    forged_fin += 1
                next_fin = time.monotonic() + 0.02
                if agents.poll() is not None:  # only the world's own Finished may end them:
                    # the world has then published it and is writing its record
                    assert "world finished (all_done)" in launcher.log("agent-0,1")
                    assert world.wait(5) == 0
                    break
            if sc is None:
                time.sleep(0.0005)  # nothing to read yet: the attacker yields the core
    assert world.wait(5) == 0
    assert agents.wait(10) == 0  # the world's own Finished ends them
    assert forged_scans > 100 and forged_fin > 20
    log = launcher.log("agent-0,1")
    assert "dropped a message: bad_mac (robot 1: a scan without the world's tag)" in log
    assert "a Finished without the world's tag" in log
    assert _poses(out) == clean


# --- bindings -------------------------------------------------------------------------------


def test_open_bus_a_session_that_binds_first_owns_the_robot(
    launcher: Launcher, scen: Path, tmp_path: Path
) -> None:
    """The limit of an open bus without a fleet key, shown: a session that queries robot
    1's task before its agent does gets the binding key and commands robot 1 (here: stand
    still). The real agent is refused loudly — exit 3, "already running" — never silently
    half-bound. (With a fleet key the same session gets nothing: the next test.)"""
    out = tmp_path / "run"
    world = launcher.world(str(scen), record=out)
    with _session(launcher.endpoint) as s:
        wait_for(lambda: _up(launcher), 30, "the world")
        replies = wait_for(lambda: _ask(s, 1), 30, "a task reply")
        kind, task = replies[0]
        assert kind == "ok" and isinstance(task, Task) and len(task.binding_key) == 32
        key = task.binding_key  # in the clear: no fleet key
        scans = _sub(s, k_scan(1))
        pub = _pub(s, k_cmd(1), express=True, priority=zenoh.Priority.REAL_TIME)
        a0 = launcher.agent("0")
        a1 = launcher.agent("1")
        deadline = time.monotonic() + 30
        while a1.poll() is None and time.monotonic() < deadline:
            sc = scans.try_recv()
            if sc is None:
                time.sleep(0.001)  # nothing to read yet: the attacker yields the core
                continue
            tick = msgspec.msgpack.decode(sc.payload.to_bytes(), type=Scan).tick
            c = Cmd(tick, 0.0, 0.0, (1.0, 9.0), 1e-4)
            pub.put(enc(msgspec.structs.replace(c, mac=_cmd_tag(key, 1, c))))
        assert a1.wait(1) == 3
    assert "already running: robot 1 has a live agent" in launcher.log("agent-1")
    assert a0.poll() is None  # robot 0's agent is untouched
    world.signal(signal.SIGTERM)
    assert world.wait(5) == 143  # 128 + SIGTERM


def test_with_a_fleet_key_a_stranger_binds_nothing(
    launcher: Launcher, scen: Path, clean: Poses, tmp_path: Path, fleet_key: Path
) -> None:
    """Before the agents start and all through the run, a session without the fleet key
    asks for both robots' tasks (and holds their tokens): every answer is a refusal, the
    real agents bind, and the run is the clean one."""
    out = tmp_path / "run"
    fk = ["--fleet-key-file", str(fleet_key)]
    world = launcher.world(str(scen), *fk, record=out)
    answers: list[tuple[str, object]] = []
    with _session(launcher.endpoint) as s:
        tokens = [s.liveliness().declare_token(f"@vtpc/{W}/agent/{r}") for r in (0, 1)]
        answers += wait_for(lambda: _ask(s, 1), 30, "the world's answer")
        agents = launcher.agent("0,1", *fk)
        while world.poll() is None:
            answers += _ask(s, 0) + _ask(s, 1)
        del tokens
    assert world.wait(5) == 0
    assert agents.wait(10) == 0
    assert len(answers) > 10
    assert {(k, getattr(a, "code", None)) for k, a in answers} == {("err", "unauthenticated")}
    assert _poses(out) == clean


def test_after_a_kill_the_binding_is_held_then_the_restarted_agent_takes_over(
    launcher: Launcher, scen: Path, tmp_path: Path
) -> None:
    """Robot 1's agent is SIGKILLed mid-run; at once a session asks for robot 1's task, 20
    times a second for 3 s: refused every time (the old binding is held 5 s after its last
    valid command). A restarted agent, asking since the kill too, takes robot 1 over when
    the hold ends, and the run completes."""
    out = tmp_path / "run"
    world = launcher.world(str(scen), record=out)
    launcher.agent("0")
    a1 = launcher.agent("1")
    wait_for(lambda: _lines(out) > 60, 30, "60 ticks")
    a1.signal(signal.SIGKILL)
    a1.wait(5)
    t_kill = time.monotonic()
    restarted = launcher.start(
        "agent-1b", "vtpc-agent", "--id", "1", "--connect", launcher.endpoint
    )
    answers: list[tuple[str, object]] = []
    with _session(launcher.endpoint) as s:
        while time.monotonic() - t_kill < 3.0:
            answers += _ask(s, 1)
            time.sleep(0.05)  # the attack's rate: 20 queries a second
    assert len(answers) >= 20
    codes = {(k, getattr(a, "code", None)) for k, a in answers}
    assert codes <= {("err", "held"), ("err", "live")} and ("err", "held") in codes, codes
    assert world.wait(60) == 0, launcher.log("world")
    assert restarted.wait(10) == 0
    m = _metrics(out)
    assert m["all_reached"] and m["collisions"] == 0
    log = launcher.log("world")
    assert "agent 1 lost" in log and "agent 1 is up" in log.split("agent 1 lost")[1]


def _window_trial(scen: Path, tmp: Path) -> list[tuple[str, object]]:
    """One start-up window attack; the attacker's answers."""
    tmp.mkdir()
    la = Launcher(tmp)
    answers: list[tuple[str, object]] = []
    try:
        # the world is the router (deployments/world-router.json5's topology): every query
        # crosses it, so the attacker sees the agent's at once
        la.world(str(scen), "--mode", "router")
        wait_for(lambda: _up(la), 30, "the world")
        with _session(la.endpoint, mode="client") as s:
            spy = s.declare_queryable(
                k_task(1), zenoh.handlers.FifoChannel(64), allowed_origin=zenoh.Locality.REMOTE
            )
            la.agent("1", "--mode", "client")
            wait_for(lambda: spy.try_recv() is not None, 30, "the agent's query")
            t0 = time.monotonic()
            while time.monotonic() - t0 < 1.0:
                answers += _ask(s, 1)
        wait_for(lambda: "agent 1 is up" in la.log("world"), 10, "agent 1 live")
    finally:
        la.stop_all()
    return answers


def test_start_up_window_the_real_agent_wins_every_trial(scen: Path, tmp_path: Path) -> None:
    """The gap between an agent's task query and its first command: a session watches for
    the agent's query (a queryable on its key that never answers) and the moment it sees
    it, hammers the world's queryable with its own queries for 1 s. The agent's binding is
    reserved for it, then live: the agent wins in N of N trials."""
    n = 3
    for trial in range(n):
        answers = _window_trial(scen, tmp_path / f"t{trial}")
        assert len(answers) > 10, "the attacker got few answers"
        assert all(k == "err" for k, _ in answers), f"trial {trial}: the attacker won"
        codes = {getattr(a, "code", None) for _, a in answers}
        assert codes <= {"reserved", "live"}, codes


def test_with_a_fleet_key_a_rogue_task_queryable_binds_no_agent(
    launcher: Launcher, scen: Path, clean: Poses, tmp_path: Path, fleet_key: Path
) -> None:
    """A queryable on every robot's task key answers each agent's query at once with a
    task of its own (a false goal and a key it knows) and with a forged "already running"
    refusal. The agents, holding the fleet key, take neither: they bind to the world."""
    out = tmp_path / "run"
    fk = ["--fleet-key-file", str(fleet_key)]
    world = launcher.world(str(scen), "--mode", "router", *fk, record=out)
    seen = 0
    wait_for(lambda: _up(launcher), 30, "the world")
    with _session(launcher.endpoint, mode="client") as s:
        rogue = s.declare_queryable(
            f"vtpc/@v1/{W}/srv/task/*",
            zenoh.handlers.FifoChannel(64),
            allowed_origin=zenoh.Locality.REMOTE,
        )
        agents = launcher.agent("0,1", "--mode", "client", *fk)
        while world.poll() is None:
            q = rogue.try_recv()
            if q is None:
                time.sleep(0.001)  # nothing to read yet: the attacker yields the core
                continue
            rid = int(str(q.key_expr).rsplit("/", 1)[1])
            fake = {"robot": rid, "goal": [0.0, 0.0], "binding_key": b"\x01" * 32, "auth": b"x"}
            q.reply(q.key_expr, enc(fake))
            q.reply_err(enc(Refusal("live", f"already running: robot {rid} has a live agent")))
            seen += 1
            del q
    assert world.wait(5) == 0
    assert agents.wait(10) == 0
    assert seen >= 2  # it did get the agents' queries, and answered them
    assert _poses(out) == clean


# --- liveliness -----------------------------------------------------------------------------


def test_forged_and_wildcard_tokens_neither_lock_out_nor_stall(
    launcher: Launcher, scen: Path, clean: Poses, tmp_path: Path
) -> None:
    """Before the agents start, a session declares robot 1's agent token, the wildcards
    ``@vtpc/default/agent/*`` and ``@vtpc/**``, and a second world token: no agent takes
    itself for a duplicate, the world waits for nobody it should not, the run is clean."""
    out = tmp_path / "run"
    world = launcher.world(str(scen), record=out)
    with _session(launcher.endpoint) as s:
        names = [f"@vtpc/{W}/agent/1", f"@vtpc/{W}/agent/*", "@vtpc/**", f"@vtpc/{W}/world"]
        tokens = [s.liveliness().declare_token(k) for k in names]
        agents = launcher.agent("0,1")
        assert world.wait(60) == 0, launcher.log("world")
        assert agents.wait(10) == 0, launcher.log("agent-0,1")
        del tokens
    m = _metrics(out)
    assert all(r["missed_ticks"] == 0 for r in m["robots"])
    assert _poses(out) == clean


def test_a_shadow_token_hides_no_dead_agent(launcher: Launcher, tmp_path: Path) -> None:
    """Mid-run a session declares robot 1's token too, then robot 1's agent is SIGKILLed:
    its token never goes down. The world still calls it lost after the lease (1 s here)
    of no valid command — waiting at most --step-timeout a tick until then — and a
    restarted agent takes robot 1 over."""
    out = tmp_path / "run"
    # the crossing of Fig. 13 (1015 ticks): long enough to act mid-run
    world = launcher.world(
        "fig13_crossing", "--step-timeout", "0.3", "--agent-lease", "1", record=out
    )
    launcher.agent("0")
    a1 = launcher.agent("1")
    wait_for(lambda: _lines(out) > 40, 30, "40 ticks")
    with _session(launcher.endpoint) as s:
        shadow = s.liveliness().declare_token(f"@vtpc/{W}/agent/1")
        _round_trip(s)  # the token has reached the world
        n_kill = _lines(out)
        a1.signal(signal.SIGKILL)
        a1.wait(5)
        t_kill = time.monotonic()
        wait_for(lambda: "agent 1 lost" in launcher.log("world"), 10, "AgentLost")
        t_lost = time.monotonic() - t_kill
        restarted = launcher.start(
            "agent-1b", "vtpc-agent", "--id", "1", "--connect", launcher.endpoint
        )
        assert world.wait(60) == 0, launcher.log("world")
        del shadow
    assert restarted.wait(10) == 0
    log = launcher.log("world")
    assert "agent 1 lost" in log and "no valid command for 1 s" in log.split("agent 1 lost")[1]
    # lost once the lease (1 s) passed since its last command: the world waited for it
    # 0.3 s (--step-timeout) on each of at most ceil(1 / 0.3) = 4 ticks (+ the one under way)
    tick_lost = int(log.split("agent 1 lost at tick ")[1].split()[0])
    assert tick_lost - (n_kill - 1) <= 4 + 1, (tick_lost, n_kill)
    assert t_lost < 1.0 + 0.3 + 1.0, t_lost
    assert "agent 1 is up" in log.split("agent 1 lost")[1]
    assert _metrics(out)["all_reached"]


def test_a_fake_world_token_makes_no_agent_give_up_early(
    launcher: Launcher, tmp_path: Path
) -> None:
    """No world runs; a session listening on the world's endpoint declares its token (and
    ``@vtpc/**``). An agent with --world-timeout 2.5 asks for its task until then and
    exits 1 with one line — not after 0.4 s as before."""
    with _session(launcher.endpoint, listen=True) as s:
        tokens = [s.liveliness().declare_token(k) for k in (f"@vtpc/{W}/world", "@vtpc/**")]
        t0 = time.monotonic()
        a = launcher.agent("0", "--world-timeout", "2.5")
        assert a.wait(20) == 1
        took = time.monotonic() - t0
        del tokens
    assert took >= 2.5, took
    log = launcher.log("agent-0")
    assert "did not answer the task query within --world-timeout 2.5 s" in log
    assert "Traceback" not in log


# --- limits and exits -----------------------------------------------------------------------


def test_the_world_timeout_is_the_whole_wait_in_peer_and_client_mode(launcher: Launcher) -> None:
    """Nothing listens. A peer agent waits --world-timeout for the world's token; a client
    agent with deployments/agent-client.json5 (which would retry for 30 s) waits the same
    --world-timeout for its router. Both exit with one line after it, not before: 1 (no
    world) and 2 (a Zenoh session that cannot open)."""
    deploy = Path(__file__).resolve().parents[1] / "deployments"
    t0 = time.monotonic()
    peer = launcher.agent("0", "--world-timeout", "2")
    client = launcher.agent(
        "1",
        "--world-timeout",
        "2",
        "--mode",
        "client",
        "--zenoh-config",
        str(deploy / "agent-client.json5"),
    )
    for pr, code in ((peer, 1), (client, 2)):
        assert pr.wait(20) == code
        took = time.monotonic() - t0  # when this one had exited, or later
        assert 2.0 <= took < 8.0, (pr.name, took)
    assert "no world 'default' seen within 2.0 s" in launcher.log("agent-0")
    assert "cannot open the Zenoh session" in launcher.log("agent-1")
    assert "no router or peer answered; hint:" in launcher.log("agent-1")


FROZEN = """
import json, sys, time, zenoh
c = zenoh.Config()
c.insert_json5("mode", '"peer"')
c.insert_json5("scouting/multicast/enabled", "false")
c.insert_json5("connect/endpoints", json.dumps([sys.argv[1]]))
with zenoh.open(c) as s:
    sub = s.declare_subscriber("vtpc/@v1/**", zenoh.handlers.FifoChannel(16))
    # the world answers a query sent after the subscription: it holds the subscription
    while not list(s.get("vtpc/@v1/default/srv/scenario", timeout=1.0)):
        time.sleep(0.01)  # the poll interval: the world is not up yet
    print("subscribed", flush=True)
    while True:
        time.sleep(1)  # idle until frozen: the stalled peer under test
"""


@pytest.fixture
def frozen(launcher: Launcher, tmp_path: Path) -> Iterator[subprocess.Popen[str]]:
    """A plain zenoh subscriber to ``vtpc/@v1/**`` on the world's endpoint, frozen with
    SIGSTOP once subscribed: it holds its connections and reads nothing."""
    script = tmp_path / "frozen.py"
    script.write_text(FROZEN)
    p = subprocess.Popen(
        [sys.executable, str(script), launcher.endpoint], stdout=subprocess.PIPE, text=True
    )
    try:
        yield p
    finally:
        p.kill()
        p.wait(5)
        assert p.stdout is not None
        p.stdout.close()


def _freeze(p: subprocess.Popen[str]) -> None:
    assert p.stdout is not None and p.stdout.readline().strip() == "subscribed"
    p.send_signal(signal.SIGSTOP)


def test_a_frozen_subscriber_changes_no_exit_code(
    launcher: Launcher, scen: Path, clean: Poses, tmp_path: Path, frozen: subprocess.Popen[str]
) -> None:
    out = tmp_path / "run"
    world = launcher.world(str(scen), record=out)
    wait_for(lambda: _up(launcher), 30, "the world")
    _freeze(frozen)
    agents = launcher.agent("0,1")
    assert world.wait(60) == 0, launcher.log("world")
    assert agents.wait(10) == 0, launcher.log("agent-0,1")
    assert _poses(out) == clean
    assert "Traceback" not in launcher.log("world") + launcher.log("agent-0,1")


def test_a_frozen_subscriber_changes_no_shutdown_time(
    launcher: Launcher, tmp_path: Path, frozen: subprocess.Popen[str]
) -> None:
    """SIGTERM mid-run with the frozen subscriber connected: every process is gone within
    2 s (it took 10.4 s, and each exited 1 on ``close operation timed out``)."""
    out = tmp_path / "run"
    world = launcher.world("fig13_crossing", record=out)
    wait_for(lambda: _up(launcher), 30, "the world")
    _freeze(frozen)
    a0, a1 = launcher.agent("0"), launcher.agent("1")
    wait_for(lambda: _lines(out) > 100, 30, "100 ticks")
    t0 = time.monotonic()
    for p in (world, a0, a1):
        p.signal(signal.SIGTERM)
    codes = [p.wait(10) for p in (world, a0, a1)]
    took = time.monotonic() - t0
    assert codes == [143, 143, 143], codes  # 128 + SIGTERM, each
    assert took < 2.0, took
    assert _metrics(out)["finish_reason"] == "interrupted"


def test_ten_megabyte_payloads_leave_memory_bounded(
    launcher: Launcher, scen: Path, clean: Poses, tmp_path: Path
) -> None:
    """While the world waits for robot 1's agent (robot 0's is up), a session sends 10 MB
    payloads to both command keys, an unknown robot's, the events and robot 0's scan key,
    in 4 rounds (200 MB), and a 10 MB task query. Zenoh drops each while it arrives
    (transport/link/rx/max_message_size) and the world copies none: the world and the agent
    grow by what Zenoh's buffers take once (~20 MB), not with what is sent (the world grew
    by 133 MB before). Then the run is the clean one."""
    out = tmp_path / "run"
    world = launcher.world(str(scen), record=out)
    a0 = launcher.agent("0")
    wait_for(lambda: "agent 0 is up" in launcher.log("world"), 30, "agent 0 live")
    procs = {p.name: psutil.Process(p.pid) for p in (world, a0)}
    rss = {name: [p.memory_info().rss] for name, p in procs.items()}
    big = b"\x00" * (10 << 20)
    with _session(launcher.endpoint) as s:
        block = zenoh.CongestionControl.BLOCK
        pubs = [
            _pub(s, k, congestion_control=block)
            for k in (k_cmd(0), k_cmd(1), k_cmd(99), K_EVENTS, k_scan(0))
        ]
        # agent 0's scan subscription has reached this session (a link to the agent is up,
        # made by gossip after the one to the world): its share goes to it from round 1
        wait_for(lambda: _matching(pubs[-1]), 30, "agent 0's subscription to its scans")
        for _ in s.get(k_task(1), payload=big, timeout=0.5):
            pass
        for _ in range(4):
            for p in pubs:
                p.put(big)
            _round_trip(s)  # the world has its share
            # and the agent, 0.3 s on: nothing an agent sends would tell that its share arrived
            time.sleep(0.3)
            for name, pr in procs.items():
                rss[name].append(pr.memory_info().rss)
    grown = {name: [(r - v[0]) >> 20 for r in v[1:]] for name, v in rss.items()}  # [MB]
    # bounded, and flat from round 2 on (a copy of what is sent would add 20-40 MB a round;
    # on a loaded machine the agent's buffers for round 1 may come after it was read)
    for g in grown.values():
        assert g[-1] < 40 and g[-1] - g[1] < 8, grown
    a1 = launcher.agent("1")
    assert world.wait(60) == 0
    assert a0.wait(10) == 0 and a1.wait(10) == 0
    assert _poses(out) == clean
