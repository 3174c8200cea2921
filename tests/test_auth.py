"""Who may command which robot: the secure profile (deployments/secure/) end to end.

A ``vtpc-router`` with ``secure/router.json5`` (user/password authentication against a
credentials file + access control, default deny) on a free loopback port; the world and
the agents connect to it as clients with ``secure/world.json5`` / ``secure/agent.json5``.
The passwords are generated here, in tmp_path; nothing secret is in the repository.
(TLS would be the other way to authenticate; ``cryptography`` is not installed in this
venv, so the tests use user/password, which access control matches by ``usernames``.)
"""

from __future__ import annotations

import json
import secrets
import signal
import subprocess
import time
from pathlib import Path

import pytest
import zenoh

from protocol import keys
from protocol import messages as m
from tests.conftest import Launcher
from tools import router
from tools.procs import Proc

SECURE = Path(__file__).resolve().parents[1] / "deployments" / "secure"
W = "default"
USERS = ("world", "viz", "robot0", "robot1")
N_CONTROL = 5  # messages the attacker sends where it IS allowed to (the positive control)


def _wait_log(la: Launcher, name: str, needle: str, timeout: float = 60.0, n: int = 1) -> None:
    """Wait until ``needle`` occurs ``n`` times in ``name``'s log."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if la.log(name).count(needle) >= n:
            return
        time.sleep(0.02)
    pytest.fail(f"{needle!r} never appeared in {name}.log:\n{la.log(name)[-3000:]}")


def _ticks(path: Path) -> list[dict]:
    out = []
    for line in path.read_text().splitlines() if path.exists() else []:
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:  # the line being written right now
            break
    return out


def _robot(tick: dict, rid: int) -> dict:
    return next(r for r in tick["robots"] if r["id"] == rid)


class Secure:
    """The secure router on a free port, its credentials, and argv for each role."""

    def __init__(self, la: Launcher) -> None:
        self.la = la
        self.ep = la.endpoint
        self.passwords = {u: secrets.token_urlsafe(18) for u in USERS}
        creds = la.tmp / "credentials.txt"
        creds.write_text("".join(f"{u}:{p}\n" for u, p in self.passwords.items()))
        creds.chmod(0o600)
        self.router = Proc(
            "router",
            [
                *router.command(),
                "--config",
                str(SECURE / "router.json5"),
                "--listen",
                self.ep,
                "--cfg",
                f"transport/auth/usrpwd/dictionary_file:{json.dumps(str(creds))}",
            ],
            la.tmp / "router.log",
        )
        la.procs.append(self.router)
        _wait_log(la, "router", "up: zid")

    def creds(self, user: str, password: str | None = None) -> list[str]:
        pw = self.passwords[user] if password is None else password
        return [
            "--connect",
            self.ep,
            "--cfg",
            "transport/auth/usrpwd:" + json.dumps({"user": user, "password": pw}),
        ]

    def world(self, out: Path, *extra: str) -> Proc:
        return self.la.start(
            "world",
            "vtpc-world",
            "--scenario",
            "fig13_crossing",
            "--record",
            str(out),
            "--mode",
            "client",
            "--zenoh-config",
            str(SECURE / "world.json5"),
            *self.creds("world"),
            *extra,
        )

    def agent(self, rid: int, user: str, name: str) -> Proc:
        return self.la.start(
            name,
            "vtpc-agent",
            "--id",
            str(rid),
            "--mode",
            "client",
            "--zenoh-config",
            str(SECURE / "agent.json5"),
            *self.creds(user),
        )

    def session(self, user: str | None, password: str | None = None) -> zenoh.Config:
        """An in-process client config (no retry: a refused session fails at once)."""
        c = zenoh.Config()
        c.insert_json5("mode", '"client"')
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5("connect/endpoints", json.dumps([self.ep]))
        c.insert_json5("connect/timeout_ms", "0")
        if user is not None:
            pw = self.passwords.get(user, "") if password is None else password
            c.insert_json5("transport/auth/usrpwd", json.dumps({"user": user, "password": pw}))
        return c


def _command(tick: int, mac: bytes) -> bytes:
    """A well-formed Command for ``tick`` carrying tag ``mac``: full speed, spinning."""
    return m.encode(
        m.Command(tick=tick, v_right=0.5, v_left=-0.5, waypoint=(0.0, 0.0), compute_s=1e-4, mac=mac)
    )


def test_robot0_credentials_cannot_move_or_watch_robot1(launcher: Launcher, tmp_path: Path):
    """Real time (20 Hz). Both agents authenticated as themselves start the run; agent 1 is
    killed, so robot 1 stands "lost" with nobody commanding it — the moment a hijacker
    would use. A session authenticated as robot0 then does what an agent of robot 1 would
    (asks robot 1's task with its own nonce; publishes well-formed commands and garbage
    on robot 1's cmd key, following the ticks of its own scans), and tries to listen to
    robot 1's scans and the ground truth. A real vtpc-agent --id 1 with robot0's password
    tries too. None of it reaches the world: robot 1's pose never changes, the world counts
    exactly the N_CONTROL messages the same session sent on robot 0's key (allowed), and
    the eavesdropping subscriptions stay empty. Agent 1 restarted with robot1's password
    drives robot 1 again."""
    sec = Secure(launcher)
    out = tmp_path / "run"
    traj = out / "trajectory.jsonl"
    world = sec.world(out, "--clock", "realtime", "--watchdog", "0.5")
    sec.agent(0, "robot0", "agent-0")
    a1 = sec.agent(1, "robot1", "agent-1")
    _wait_log(launcher, "world", "agent 1 is up")
    deadline = time.monotonic() + 60
    while len(_ticks(traj)) < 20:  # the run is under way, both robots driving
        assert time.monotonic() < deadline, launcher.log("world")
        time.sleep(0.05)
    a1.signal(signal.SIGKILL)
    a1.wait(5)
    _wait_log(launcher, "world", "agent 1 lost")  # robot 1 stops at once (realtime too)
    deadline = time.monotonic() + 10
    while not any(_robot(t, 1)["status"] == "lost" for t in _ticks(traj)[-1:]):
        assert time.monotonic() < deadline, "robot 1 never recorded as lost"
        time.sleep(0.02)
    time.sleep(0.1)  # and a tick or two more, so the attack starts strictly after it

    impostor = sec.agent(1, "robot0", "impostor")
    with zenoh.open(sec.session("robot0")) as s:
        fifo = zenoh.handlers.FifoChannel
        own_scan = s.declare_subscriber(keys.scan(W, 0), fifo(4096))
        other_scan = s.declare_subscriber(keys.scan(W, 1), fifo(4096))
        state = s.declare_subscriber(keys.state(W), fifo(4096))
        nonce = b"\x42" * 16
        # the world answers every task query it receives (a Task or an error): none arrives
        query = m.encode(m.TaskQuery(nonce))
        replies = list(s.get(keys.task(W, 1), payload=query, timeout=1.0))
        assert replies == []
        rel = dict(
            congestion_control=zenoh.CongestionControl.BLOCK, reliability=zenoh.Reliability.RELIABLE
        )
        hijack = s.declare_publisher(keys.cmd(W, 1), **rel)
        own_cmd = s.declare_publisher(keys.cmd(W, 0), **rel)
        k_attack = len(_ticks(traj))
        sent = 0
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            sample = own_scan.try_recv()
            if sample is None:
                time.sleep(0.005)
                continue
            tick = m.decode(sample.payload.to_bytes(), m.Scan).tick
            for k in (tick, tick + 1):
                hijack.put(_command(k, nonce))  # (any 16 bytes: a tag it cannot make)
            hijack.put(b"\xc1 not msgpack")
            sent += 3
        assert sent >= 30  # ~40 scans of robot 0 in 2 s (fewer on a loaded machine), 3 each
        # positive control: the same session, where robot0 may publish; the world counts
        # these (undecodable) and nothing else
        for _ in range(N_CONTROL):
            own_cmd.put(b"\xc1 not msgpack")
        _wait_log(launcher, "world", "dropped a message: undecodable")  # before closing
        assert other_scan.try_recv() is None and state.try_recv() is None
    try:
        assert impostor.wait(60) != 0
    except subprocess.TimeoutExpired:
        pytest.fail("the impostor agent is still running:\n" + launcher.log("impostor"))
    assert "did not answer the task query" in launcher.log("impostor")

    sec.agent(1, "robot1", "agent-1b")
    _wait_log(launcher, "world", "agent 1 is up", n=2)
    n_back = len(_ticks(traj))
    deadline = time.monotonic() + 60
    while len(_ticks(traj)) < n_back + 20:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    world.signal(signal.SIGINT)
    assert world.wait(30) == 130
    metrics = json.loads((out / "metrics.json").read_text())

    ticks = _ticks(traj)
    lost = [t for t in ticks if _robot(t, 1)["status"] == "lost"]
    attacked = [t for t in lost if t["tick"] >= k_attack - 1]
    # the whole attack (2 s, ~40 ticks at 20 Hz) happened while robot 1 was lost ...
    assert lost[0]["tick"] < k_attack and len(attacked) >= 20
    assert attacked[-1]["tick"] == lost[-1]["tick"]
    # ... and robot 1 did not move, nor was any command applied to it
    assert len({tuple(_robot(t, 1)["pose"]) for t in attacked}) == 1, "robot 1 moved"
    assert all(_robot(t, 1)["cmd"] is None for t in attacked)
    after = [t for t in ticks if t["tick"] > lost[-1]["tick"]]
    assert len({tuple(_robot(t, 1)["pose"]) for t in after}) > 5, "robot 1 never drove again"
    # nothing the hijacker sent on robot 1's key reached the world: every rejection the
    # world counted is one of the N_CONTROL messages sent on robot 0's key
    assert sum(metrics["rejected"].values()) == N_CONTROL, metrics["rejected"]
    assert "Traceback" not in launcher.log("world")


def test_sessions_without_valid_credentials_are_refused(launcher: Launcher):
    sec = Secure(launcher)
    for user, password in [(None, None), ("robot0", "wrong"), ("nobody", "x")]:
        with pytest.raises(zenoh.ZError):
            zenoh.open(sec.session(user, password)).close()
    with zenoh.open(sec.session("robot0")) as s:  # the control: the right password opens
        assert str(s.info.zid())
    # the real agent with the deployment's client config and no credentials: one clear line
    pr = launcher.start(
        "anon",
        "vtpc-agent",
        "--id",
        "0",
        "--mode",
        "client",
        "--zenoh-config",
        str(SECURE.parent / "agent-client.json5"),
        "--connect",
        sec.ep,
        "--cfg",
        "connect/timeout_ms:0",
    )
    assert pr.wait(60) == 1
    assert "cannot open the Zenoh session" in launcher.log("anon")
