"""The secure profile (deployments/secure/) end to end: mutual TLS, access control by
certificate common name, and what an on-path relay can and cannot do.

A CA and the certificates (router, world, viz, robot0, robot1, and a `stranger` the ACL
does not know) are made in a temporary directory by ``deployments/secure/make-certs.sh``,
with a second CA for a `robot1` certificate that is not ours; nothing secret is in the
repository. A ``vtpc-router`` with ``secure/router.json5`` listens on a free loopback port
(``tls/127.0.0.1:PORT``); the world and the agents are its clients with
``secure/world.json5`` / ``secure/agent.json5``, the certificate paths given by ``--cfg``.
"""

from __future__ import annotations

import contextlib
import json
import re
import shutil
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from tests.conftest import Launcher, small_fig13, wait_for
from vtpc.protocol import keys
from vtpc.protocol import messages as msg
from vtpc.tools.launch import router, secure_profile
from vtpc.tools.launch.procs import Proc, free_port

ROOT = Path(__file__).resolve().parents[1]
SECURE = ROOT / "deployments" / "secure"
MAKE_CERTS = SECURE / "make-certs.sh"
W = "default"
N_CONTROL = 5  # messages the attacker sends where it IS allowed to (the positive control)
PRIVATE_KEY_PEM = re.compile(rb"-----BEGIN (?:[A-Z0-9]+ )?PRIVATE KEY-----")

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Our CA and certificates (the script's defaults plus `stranger`)."""
    d = tmp_path_factory.mktemp("pki") / "certs"
    names = ["router=localhost,127.0.0.1", "world", "viz", "robot0", "robot1", "stranger"]
    subprocess.run(["sh", str(MAKE_CERTS), str(d), *names], check=True, capture_output=True)
    return d


@pytest.fixture(scope="module")
def other_ca(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Another CA, with a `robot1` certificate of its own."""
    d = tmp_path_factory.mktemp("pki-other") / "certs"
    subprocess.run(["sh", str(MAKE_CERTS), str(d), "robot1"], check=True, capture_output=True)
    return d


def tls_flags(certs: Path, name: str, *, listen: bool = False, ca: Path | None = None) -> list[str]:
    """``--cfg`` flags that point a secure config at ``name``'s certificate and key."""
    paths = {"root_ca_certificate": (ca or certs) / "ca.crt"}
    for side in ("listen", "connect") if listen else ("connect",):
        paths[f"{side}_certificate"] = certs / f"{name}.crt"
        paths[f"{side}_private_key"] = certs / f"{name}.key"
    out: list[str] = []
    for k, p in paths.items():
        out += ["--cfg", f"transport/link/tls/{k}:{json.dumps(str(p))}"]
    return out


def _wait_log(la: Launcher, name: str, needle: str, timeout: float = 60.0, n: int = 1) -> None:
    """Wait until ``needle`` occurs ``n`` times in ``name``'s log."""
    wait_for(
        lambda: la.log(name).count(needle) >= n,
        timeout,
        lambda: f"{needle!r} in {name}.log:\n{la.log(name)[-3000:]}",
        poll=0.02,
    )


Tick = dict[str, Any]  # one line of trajectory.jsonl


def _ticks(path: Path) -> list[Tick]:
    out: list[Tick] = []
    for line in path.read_text().splitlines() if path.exists() else []:
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:  # the line being written right now
            break
    return out


def _robot(tick: Tick, rid: int) -> dict[str, Any]:
    return next(r for r in tick["robots"] if r["id"] == rid)


class Secure:
    """The secure router on a free loopback port, and argv for each role."""

    def __init__(self, la: Launcher, certs: Path, *router_extra: str) -> None:
        self.la = la
        self.certs = certs
        self.ep = f"tls/127.0.0.1:{la.port}"
        self.router = Proc(
            "router",
            [
                *router.command(),
                "--config",
                str(SECURE / "router.json5"),
                "--listen",
                self.ep,
                *tls_flags(certs, "router", listen=True),
                *router_extra,
            ],
            la.tmp / "router.log",
        )
        la.procs.append(self.router)
        _wait_log(la, "router", "up: zid")

    def client(self, role: str, cert: str, ep: str | None = None) -> list[str]:
        return [
            "--mode",
            "client",
            "--zenoh-config",
            str(SECURE / f"{role}.json5"),
            "--connect",
            ep or self.ep,
            *tls_flags(self.certs, cert),
        ]

    def world(self, scenario: str, out: Path, *extra: str) -> Proc:
        return self.la.start(
            "world",
            "vtpc-world",
            "--scenario",
            scenario,
            "--record",
            str(out),
            *self.client("world", "world"),
            *extra,
        )

    def agent(self, rid: int, cert: str, name: str, *extra: str, ep: str | None = None) -> Proc:
        return self.la.start(
            name, "vtpc-agent", "--id", str(rid), *self.client("agent", cert, ep), *extra
        )

    def session(
        self, cert: str | None, *, certs: Path | None = None, ca: Path | None = None
    ) -> zenoh.Config:
        """An in-process client config (no retry: a refused session fails at once)."""
        certs = certs or self.certs
        c = zenoh.Config()
        c.insert_json5("mode", '"client"')
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5("connect/endpoints", json.dumps([self.ep]))
        c.insert_json5("connect/timeout_ms", "0")
        tls: dict[str, str | bool] = {"root_ca_certificate": str((ca or self.certs) / "ca.crt")}
        if cert is not None:
            tls |= {
                "connect_certificate": str(certs / f"{cert}.crt"),
                "connect_private_key": str(certs / f"{cert}.key"),
                "enable_mtls": True,
            }
        c.insert_json5("transport/link/tls", json.dumps(tls))
        return c


# --- the certificates -----------------------------------------------------------------------


def test_make_certs_keys_are_owner_only_and_no_key_is_tracked(certs: Path, other_ca: Path) -> None:
    assert certs.stat().st_mode & 0o777 == 0o700
    for name in ("ca", "router", "world", "viz", "robot0", "robot1", "stranger"):
        key = certs / f"{name}.key"
        assert key.stat().st_mode & 0o777 == 0o600, key
        assert PRIVATE_KEY_PEM.search(key.read_bytes())
        if name != "ca":
            subj = subprocess.run(
                ["openssl", "x509", "-in", str(certs / f"{name}.crt"), "-noout", "-subject"],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
            assert subj.strip().endswith(f"CN = {name}"), subj
    crts = [str(certs / f"{n}.crt") for n in ("router", "robot0")]
    ok = subprocess.run(["openssl", "verify", "-CAfile", str(certs / "ca.crt"), *crts], text=True,
                        capture_output=True)  # fmt: skip
    assert ok.returncode == 0, ok.stderr
    alien = subprocess.run(
        ["openssl", "verify", "-CAfile", str(certs / "ca.crt"), str(other_ca / "robot1.crt")],
        capture_output=True,
    )
    assert alien.returncode != 0  # the other CA's robot1 is not ours
    san = subprocess.run(
        ["openssl", "x509", "-in", crts[0], "-noout", "-ext", "subjectAltName"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "DNS:localhost" in san and "IP Address:127.0.0.1" in san

    # nothing private is in the repository, and git would ignore a key put into it
    tracked = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
    ).stdout.split(b"\0")
    names = [t.decode() for t in tracked if t]
    assert not [n for n in names if n.endswith((".key", ".pem", ".p12"))]
    leaked = [
        n for n in names if (ROOT / n).is_file() and PRIVATE_KEY_PEM.search((ROOT / n).read_bytes())
    ]
    assert leaked == []
    for probe in ("deployments/secure/robot0.key", "deployments/secure/certs/ca.pem"):
        assert subprocess.run(["git", "check-ignore", "-q", probe], cwd=ROOT).returncode == 0


# --- vtpc-router's refusals and its log -----------------------------------------------------


def _router_stderr(*argv: str) -> tuple[int, list[str]]:
    r = subprocess.run(
        [*router.command(), "--config", str(SECURE / "router.json5"), *argv],
        capture_output=True,
        text=True,
        timeout=60,
    )
    return r.returncode, r.stderr.splitlines()


def test_router_refuses_plain_endpoints_and_key_files_others_can_read(
    certs: Path, tmp_path: Path
) -> None:
    tls = tls_flags(certs, "router", listen=True)
    port = free_port()
    for flag, ep, verb in (
        ("--listen", f"tcp/127.0.0.1:{port}", "listen on"),
        ("--listen", f"udp/127.0.0.1:{port}", "listen on"),
        ("--connect", f"tcp/127.0.0.1:{port}", "connect to"),
    ):
        rc, err = _router_stderr(*tls, flag, ep)
        assert rc == 2 and len(err) == 1, err
        proto = ep.split("/")[0]
        assert err[0] == (
            f"vtpc-router: the secure profile (access control or authentication on) must not "
            f"{verb} plain {proto}: {ep}; use tls/ (or quic/) endpoints"
        )
    key = tmp_path / "router.key"
    shutil.copy(certs / "router.key", key)
    creds = tmp_path / "credentials.txt"
    creds.write_text("robot0:secret\n")
    tls_key = "transport/link/tls/{}_private_key:" + json.dumps(str(key))
    creds_json = json.dumps(str(creds))
    for path, mode, what, cfg in (
        (key, 0o644, "private key", tls_key.format("listen")),
        (key, 0o640, "private key", tls_key.format("connect")),
        (creds, 0o604, "credentials", f"transport/auth/usrpwd/dictionary_file:{creds_json}"),
    ):  # fmt: skip
        path.chmod(mode)
        rc, err = _router_stderr(*tls, "--listen", f"tls/127.0.0.1:{port}", "--cfg", cfg)
        assert rc == 2 and len(err) == 1, err
        assert err[0] == (
            f"vtpc-router: {what} file {path} is mode {mode:04o}: it must be readable by its "
            f"owner only (chmod 600 {path})"
        )
        path.chmod(0o600)
    missing = tmp_path / "nope.key"
    rc, err = _router_stderr(
        *tls, "--cfg", f"transport/link/tls/listen_private_key:{json.dumps(str(missing))}"
    )
    assert rc == 2 and err == [
        f"vtpc-router: transport/link/tls/listen_private_key: {missing}: No such file or directory"
    ]


def test_acl_log_lines_become_one_line_per_denied_kind() -> None:
    """Zenoh's access-control trace, as 1.10 writes it: the decisions it computes while
    caching a key expression are skipped, real denials (cached or not) are counted and the
    first of each kind is logged, with the session's subject once."""
    zid = "86d5ee9c9b3e2e2c2479bebdd3b6da01"
    subject = f"Interface(lo)+CertCommonName(robot0)+Transport(Tls)+{zid}"
    t = "2026-12-15T13:49:29.374554Z TRACE rx-1 ThreadId(09) " + secure_profile.ACL_TARGET + ": "
    key1, key0 = "vtpc/@v1/default/robot/1/cmd", "vtpc/@v1/default/robot/0/cmd"
    kinds = ["Query", "Reply", "Put", "Delete", "Declare/Undeclare Subscriber",
             "Declare/Undeclare Queryable", "Declare/Undeclare Liveliness Token",
             "Liveliness Query", "Declare Liveliness Subscriber"]  # fmt: skip
    lines = [f"\x1b[2m{t}\x1b[0mACL (ingress): caching permissions for `{key0}` ..."]
    lines += [
        f"{t}{zid} on {subject} is {'' if k == 'Put' else 'un'}authorized to {k} (ingress) on "
        + key0
        for k in kinds
    ]
    lines += [f"{t}Using cached result: {zid} is authorized to Put (ingress) on {key0}"] * 3
    lines += [f"{t}Using cached result: {zid} is unauthorized to Put (ingress) on {key1}"] * 4
    lines += [f"{t}{zid} on {subject} is unauthorized to Query (ingress) on {key1}"] * 2
    lines += [f"{t}f00d did not match any configured ACL subject. Default permission `Deny` "
              "will be applied on all messages"]  # fmt: skip
    lines += ["2026-12-15T13:49:29Z INFO zenoh::net::runtime: something else"]
    tally = secure_profile.AclTally()
    out = []
    for line in lines:
        ev = secure_profile.parse_acl_line(line)
        if ev is not None:
            out += tally.note(ev)
    assert secure_profile.parse_acl_line(lines[-1]) is None  # passed through untouched
    assert out == [
        f"acl: {zid} (cn robot0) is {subject}",
        f"denied: {zid} (cn robot0) Put (ingress) on {key1}",
        f"denied: {zid} (cn robot0) Query (ingress) on {key1}",
        "acl: f00d matches no subject: default permission deny",
    ]
    assert secure_profile.name_of("ab", "Interface(lo)+Username(viz)+CertCommonName(x)+ab") == (
        "ab (user viz, cn x)"
    )
    assert tally.summary(zid) == ", 6 messages denied"  # 4 puts + 2 queries
    assert tally.summary(zid) == ""


# --- a run over mutual TLS ------------------------------------------------------------------


def _run(la: Launcher, sec: Secure, out: Path, relay_ep: str | None = None) -> Proc:
    """The small scenario in lockstep, world `tlsrun`; agent 1 through ``relay_ep``."""
    flags = ("--world", "tlsrun")
    world = sec.world(small_fig13(la.tmp), out, *flags)
    sec.agent(0, "robot0", "agent-0", *flags)
    sec.agent(1, "robot1", "agent-1", *flags, ep=relay_ep)
    return world


def test_fleet_reaches_its_goals_over_mutual_tls(
    launcher: Launcher, certs: Path, tmp_path: Path
) -> None:
    sec = Secure(launcher, certs)
    world = _run(launcher, sec, tmp_path / "run")
    assert world.wait(120) == 0, launcher.log("world")
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["all_reached"] and metrics["finish_reason"] == "all_done"
    assert metrics["collisions"] == 0 and sum(metrics["rejected"].values()) == 0
    # the router logs each session with its certificate's name, and what it was denied
    for who in ("world", "robot0", "robot1"):
        _wait_log(launcher, "router", f"(cn {who}) at tls/127.0.0.1:")
        _wait_log(launcher, "router", f"CertCommonName({who})+Transport(Tls)")
    log = launcher.log("router")
    assert re.search(r"session opened: client [0-9a-f]+ \(cn robot1\) at tls/127\.0\.0\.1:\d+", log)
    assert "denied:" not in log  # a clean run asks for nothing the ACL refuses
    sec.router.signal(signal.SIGTERM)
    assert sec.router.wait(10) == 143  # 128 + SIGTERM
    assert launcher.log("router").rstrip().endswith("vtpc-router INFO stopped")


# --- an on-path relay -----------------------------------------------------------------------


class Relay:
    """A TCP relay on loopback between a client and ``upstream_port``: it copies every byte
    both ways and keeps a copy; once ``tamper`` is set it flips one bit in every chunk it
    forwards upstream (client -> router), on the links it has and on every new one."""

    def __init__(self, upstream_port: int) -> None:
        self.upstream = upstream_port
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        self.ep_tls = f"tls/127.0.0.1:{self.port}"
        self.ep_tcp = f"tcp/127.0.0.1:{self.port}"
        self.seen = bytearray()
        self.tamper = threading.Event()
        self.flipped = 0
        self.links = 0
        self._lock = threading.Lock()
        self._socks: list[socket.socket] = [self.server]
        self._threads = [threading.Thread(target=self._accept, daemon=True)]
        self._threads[0].start()

    def _accept(self) -> None:
        while True:
            try:
                down, _ = self.server.accept()
                up = socket.create_connection(("127.0.0.1", self.upstream))
            except OSError:
                return
            with self._lock:
                self._socks += [down, up]
                self.links += 1
            for src, dst, upstream in ((down, up, True), (up, down, False)):
                th = threading.Thread(target=self._pump, args=(src, dst, upstream), daemon=True)
                self._threads.append(th)
                th.start()

    def _pump(self, src: socket.socket, dst: socket.socket, upstream: bool) -> None:
        try:
            while data := src.recv(65536):
                with self._lock:
                    self.seen += data
                    if upstream and self.tamper.is_set():
                        altered = bytearray(data)
                        altered[len(altered) // 2] ^= 0x04
                        data = bytes(altered)
                        self.flipped += 1
                dst.sendall(data)
        except OSError:
            pass
        for s in (src, dst):
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)

    def close(self) -> None:
        with self._lock:
            socks = list(self._socks)
        for s in socks:
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)
            s.close()
        for th in self._threads:
            th.join(5)


@contextlib.contextmanager
def relay_to(port: int) -> Iterator[Relay]:
    r = Relay(port)
    try:
        yield r
    finally:
        r.close()


# what a reader of the wire learns in the clear without TLS: the world's name, the key space
# and robot 1's keys, its liveliness token
PLAINTEXT = (b"tlsrun", b"vtpc/@v1", b"@vtpc", b"robot/1/cmd", b"agent/1")


def test_on_path_relay_reads_nothing_and_cannot_rewrite_under_tls(
    launcher: Launcher, certs: Path, tmp_path: Path
) -> None:
    """Agent 1's link to the router goes through a relay. For the first ~40 ticks it only
    copies (and reads): none of the strings the plain profile shows travels in the clear.
    Then it flips a bit in every chunk from the agent: TLS rejects the altered record and
    the router closes the link, so no altered command is ever applied — robot 1's
    trajectory is the clean run's up to the cut, and then it stands still (AgentLost), its
    agent unable to open a link through the relay again."""
    sec = Secure(launcher, certs)
    clean = tmp_path / "clean"
    assert _run(launcher, sec, clean).wait(120) == 0, launcher.log("world")
    a = _ticks(clean / "trajectory.jsonl")
    for pr in launcher.procs[1:]:
        pr.stop()
    launcher.procs = launcher.procs[:1]  # the router stays

    out = tmp_path / "relayed"
    with relay_to(launcher.port) as relay:
        world = _run(launcher, sec, out, relay_ep=relay.ep_tls)

        def forty_ticks() -> int:
            assert world.poll() is None, launcher.log("world")
            k = len(_ticks(out / "trajectory.jsonl"))
            return k if k >= 40 else 0

        k_clean = wait_for(forty_ticks, 60, "40 ticks", poll=0.002)
        relay.tamper.set()  # the k_clean ticks written so far had only what the agent sent
        _wait_log(launcher, "world", "robot 0 reached its goal")  # robot 1 never will
        # agent 1's session has tried to come back through the relay
        wait_for(lambda: relay.links >= 2, 60, lambda: launcher.log("agent-1"))
        # an absence is watched for a time: had it got through, the held world would be
        # driving robot 1 again within this window
        time.sleep(0.5)
        world.signal(signal.SIGINT)
        assert world.wait(30) == 130, launcher.log("world")
        seen = bytes(relay.seen)
    b = _ticks(out / "trajectory.jsonl")
    metrics = json.loads((out / "metrics.json").read_text())

    assert len(seen) > 10_000 and relay.flipped >= 1  # it did see the traffic, and altered it
    assert [s for s in PLAINTEXT if s in seen] == []
    assert "agent 1 lost" in launcher.log("world")
    assert [r["reached"] for r in metrics["robots"]] == [True, False]
    assert sum(metrics["rejected"].values()) == 0  # nothing altered even reached the world
    # identical to the clean run until robot 1's commands stop; after that none is applied
    k_div = next(k for k, (x, y) in enumerate(zip(a, b, strict=False)) if x != y)
    assert k_clean <= k_div < len(a) - 1
    assert b[:k_div] == a[:k_div]
    assert all(_robot(t, 1)["cmd"] is None for t in b[k_div:])
    assert len({tuple(_robot(t, 1)["pose"]) for t in b[k_div:]}) == 1
    assert "Traceback" not in launcher.log("world")


def test_on_path_relay_reads_every_key_over_plain_tcp(launcher: Launcher, tmp_path: Path) -> None:
    """The control: the same relay, the same run, the plain profile (a router without TLS,
    deployments/world-router.json5). The relay reads the world's name and robot 1's keys —
    what the TLS test asserts it cannot."""
    ep = launcher.endpoint
    pr = Proc(
        "router",
        [*router.command(), "--config", str(ROOT / "deployments" / "world-router.json5"),
         "--listen", ep],
        tmp_path / "router.log",
    )  # fmt: skip
    launcher.procs.append(pr)
    _wait_log(launcher, "router", "up: zid")
    flags = ("--world", "tlsrun", "--mode", "client")
    with relay_to(launcher.port) as relay:
        scenario = small_fig13(tmp_path)
        rec = str(tmp_path / "plain")
        world = launcher.start("world", "vtpc-world", "--scenario", scenario, "--record", rec,
                               *flags, "--connect", ep)  # fmt: skip
        launcher.start("agent-0", "vtpc-agent", "--id", "0", *flags, "--connect", ep)
        launcher.start("agent-1", "vtpc-agent", "--id", "1", *flags, "--connect", relay.ep_tcp)
        assert world.wait(120) == 0, launcher.log("world")
        seen = bytes(relay.seen)
    assert [s for s in PLAINTEXT if s in seen] == list(PLAINTEXT)


# --- who may command which robot ------------------------------------------------------------


def _command(tick: int, mac: bytes) -> bytes:
    """A well-formed Command for ``tick`` carrying tag ``mac``: full speed, spinning."""
    return msg.encode(
        msg.Command(
            tick=tick, v_right=0.5, v_left=-0.5, waypoint=(0.0, 0.0), compute_s=1e-4, mac=mac
        )
    )


def test_robot0_certificate_cannot_move_or_watch_robot1(
    launcher: Launcher, certs: Path, tmp_path: Path
) -> None:
    """Real time (20 Hz). Both agents, each with its own certificate, start the run; agent 1
    is killed, so robot 1 stands "lost" with nobody commanding it — the moment a hijacker
    would use. A session with robot 0's certificate then does what an agent of robot 1
    would (asks robot 1's task with its own nonce; publishes well-formed commands and
    garbage on robot 1's cmd key, following the ticks of its own scans), and tries to listen
    to robot 1's scans and the ground truth. A real vtpc-agent --id 1 with robot 0's
    certificate tries too. None of it reaches the world: robot 1's pose never changes, the
    world counts exactly the N_CONTROL messages the same session sent on robot 0's key
    (allowed), and the eavesdropping subscriptions stay empty. The router logs the
    denials under robot 0's name. Agent 1 restarted with robot 1's certificate drives
    robot 1 again."""
    sec = Secure(launcher, certs)
    out = tmp_path / "run"
    traj = out / "trajectory.jsonl"
    world = sec.world("fig13_crossing", out, "--clock", "realtime", "--watchdog", "0.5")
    sec.agent(0, "robot0", "agent-0")
    a1 = sec.agent(1, "robot1", "agent-1")
    _wait_log(launcher, "world", "agent 1 is up")
    # the run is under way, both robots driving
    wait_for(lambda: len(_ticks(traj)) >= 20, 60, lambda: launcher.log("world"), poll=0.05)
    a1.signal(signal.SIGKILL)
    a1.wait(5)
    _wait_log(launcher, "world", "agent 1 lost")  # robot 1 stops at once (realtime too)

    def lost_at() -> int:
        """The number of ticks recorded once the last of them has robot 1 lost, else 0."""
        ticks = _ticks(traj)
        return len(ticks) if ticks and _robot(ticks[-1], 1)["status"] == "lost" else 0

    n_lost = wait_for(lost_at, 10, "robot 1 recorded as lost")
    # and two ticks more, so the attack starts strictly after it
    wait_for(lambda: len(_ticks(traj)) >= n_lost + 2, 10, "two more ticks")

    # it asks for robot 1's task until its --world-timeout (30 s by default): 8 s spans the
    # attack below (2 s) with room for a slow TLS handshake
    impostor = sec.agent(1, "robot0", "impostor", "--world-timeout", "8")
    with zenoh.open(sec.session("robot0")) as s:
        attacker = str(s.info.zid())
        fifo = zenoh.handlers.FifoChannel
        own_scan = s.declare_subscriber(keys.scan(W, 0), fifo(4096))
        other_scan = s.declare_subscriber(keys.scan(W, 1), fifo(4096))
        state = s.declare_subscriber(keys.state(W), fifo(4096))
        nonce = b"\x42" * 16
        # the world answers every task query it receives (a Task or an error): none arrives
        query = msg.encode(msg.TaskQuery(nonce))
        replies = list(s.get(keys.task(W, 1), payload=query, timeout=1.0))
        assert replies == []
        block, reliable = zenoh.CongestionControl.BLOCK, zenoh.Reliability.RELIABLE
        hijack = s.declare_publisher(keys.cmd(W, 1), congestion_control=block, reliability=reliable)
        own_cmd = s.declare_publisher(
            keys.cmd(W, 0), congestion_control=block, reliability=reliable
        )
        k_attack = len(_ticks(traj))
        sent = 0
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            sample = own_scan.try_recv()
            if sample is None:
                time.sleep(0.005)  # nothing to read yet: the attacker yields the core
                continue
            tick = msg.decode(sample.payload.to_bytes(), msg.Scan).tick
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
    wait_for(lambda: len(_ticks(traj)) >= n_back + 20, 60, "20 ticks with robot 1 back")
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
    # the router's log names the attacker by its certificate and each kind it was denied
    for what in (
        f"Query (ingress) on {keys.task(W, 1)}",
        f"Put (ingress) on {keys.cmd(W, 1)}",
        f"Declare Subscriber (ingress) on {keys.scan(W, 1)}",
        f"Declare Subscriber (ingress) on {keys.state(W)}",
    ):
        _wait_log(launcher, "router", f"denied: {attacker} (cn robot0) {what}")
    _wait_log(launcher, "router", f"session closed: client {attacker} (cn robot0), ")


def test_sessions_without_a_certificate_of_our_ca_are_refused(
    launcher: Launcher, certs: Path, other_ca: Path
) -> None:
    sec = Secure(launcher, certs)
    refused = {
        "no certificate": sec.session(None),
        "robot1 of another CA": sec.session("robot1", certs=other_ca),
        "a router our CA did not sign": sec.session("robot0", ca=other_ca),
    }
    for what, conf in refused.items():
        with pytest.raises(zenoh.ZError, match="Unable to connect to any of"):
            zenoh.open(conf).close()
            pytest.fail(f"{what}: the session opened")
    plain = zenoh.Config()  # plain TCP to the TLS port
    plain.insert_json5("mode", '"client"')
    plain.insert_json5("connect/endpoints", json.dumps([sec.ep.replace("tls/", "tcp/")]))
    plain.insert_json5("connect/timeout_ms", "0")
    with pytest.raises(zenoh.ZError, match="Unable to connect to any of"):
        zenoh.open(plain).close()
    # the control: our robot0 opens; a `stranger` of our CA opens too, but matches no
    # subject, so everything it sends is dropped (default deny), and the router says so
    block = zenoh.CongestionControl.BLOCK
    with (
        zenoh.open(sec.session("world")) as world,
        zenoh.open(sec.session("robot0")) as r0,
        zenoh.open(sec.session("stranger")) as stranger,
    ):
        got = world.declare_subscriber(keys.all_cmds(W), zenoh.handlers.FifoChannel(64))
        own = r0.declare_publisher(keys.cmd(W, 0), congestion_control=block)
        # the world's subscriber (matching_status is a MatchingStatus; its stub says bool)
        wait_for(lambda: getattr(own.matching_status, "matching", False), 10, "a matching sub")
        for _ in range(5):
            stranger.put(keys.cmd(W, 0), b"stranger", congestion_control=block)
        own.put(b"robot0")
        payloads: list[bytes] = []

        def drained() -> list[bytes]:
            while (sample := got.try_recv()) is not None:
                payloads.append(sample.payload.to_bytes())
            return payloads

        wait_for(lambda: b"robot0" in drained(), 10, lambda: f"robot0's message in {payloads}")
        # an absence is watched for a time: a stranger's message let through would be here
        time.sleep(0.3)
        drained()
        assert payloads == [b"robot0"]
        _wait_log(
            launcher,
            "router",
            f"acl: {stranger.info.zid()} matches no subject: default permission deny",
        )
    # the real agent with the deployment's plain client config: one clear line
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
        sec.ep.replace("tls/", "tcp/"),
        "--cfg",
        "connect/timeout_ms:0",
    )
    assert pr.wait(60) == 2  # a Zenoh session that cannot open: one line with a hint, exit 2
    assert "cannot open the Zenoh session" in launcher.log("anon")


def test_a_password_over_tls_when_the_router_asks_for_one(
    launcher: Launcher, certs: Path, tmp_path: Path
) -> None:
    """The option: user/password on top of the certificates (router `dictionary_file`)."""
    creds = tmp_path / "credentials.txt"
    creds.write_text("robot0:s3cret\n")
    creds.chmod(0o600)
    sec = Secure(
        launcher, certs, "--cfg", f"transport/auth/usrpwd/dictionary_file:{json.dumps(str(creds))}"
    )
    for password in (None, "wrong", "s3cret"):
        conf = sec.session("robot0")
        if password is not None:
            conf.insert_json5(
                "transport/auth/usrpwd", json.dumps({"user": "robot0", "password": password})
            )
        if password == "s3cret":
            with zenoh.open(conf) as s:
                assert str(s.info.zid())
        else:
            with pytest.raises(zenoh.ZError, match="Unable to connect to any of"):
                zenoh.open(conf).close()


def test_secure_client_configs_speak_tls_only() -> None:
    """The files themselves: TLS endpoints, TLS the only protocol, mutual authentication
    and name verification on; the ACL matches certificate names, one subject each."""
    for name in ("router", "world", "agent"):
        conf = zenoh.Config.from_file(str(SECURE / f"{name}.json5"))
        j = {k: json.loads(conf.get_json(k)) for k in ("mode", "listen", "connect", "transport")}
        eps = [e for w in ("listen", "connect") for e in secure_profile.endpoints(j, w, j["mode"])]
        assert eps and all(e.startswith("tls/") for e in eps), (name, eps)
        link = j["transport"]["link"]
        assert link["protocols"] == ["tls"]
        assert link["tls"]["enable_mtls"] is True
        assert link["tls"]["verify_name_on_connect"] is True
        assert link["tls"]["root_ca_certificate"]
    acl = json.loads(
        zenoh.Config.from_file(str(SECURE / "router.json5")).get_json("access_control")
    )
    cns = [cn for s in acl["subjects"] for cn in s["cert_common_names"]]
    assert sorted(cns) == sorted(set(cns))  # one subject per identity (AclTally relies on it)
    assert not any(s.get("usernames") for s in acl["subjects"])
