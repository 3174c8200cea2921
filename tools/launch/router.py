"""``vtpc-router --config FILE.json5 [--listen EP] [--connect EP]``: a Zenoh router in Python.

No ``zenohd`` binary comes from our registries, but a Zenoh session opened in ``router``
mode *is* a router: it routes between the sessions connected to it (clients, peers, other
routers) and enforces the file's authentication and ``access_control``. This command opens
one with the given config and keeps it until SIGINT/SIGTERM. A stock ``zenohd -c FILE.json5``
(eclipse-zenoh 1.10) reads the same files in ``deployments/`` and is interchangeable.

It logs one line when it is up (the ``up:`` line carries its Zenoh id and endpoints) and one
per session that opens or closes, with the remote's kind, address and certificate common
name (``cn robot0``). ``-v`` adds Zenoh's own log at ``info``; ``RUST_LOG`` (e.g.
``RUST_LOG=debug``) sets it precisely.

*The secure profile* (access control or user/password on; tools/launch/secure_profile.py): it
refuses to start with a plain ``tcp/`` (``udp/``...) endpoint, and any config with a key or
credentials file readable by group or others — one line, exit 2. It turns on Zenoh's
access-control trace and reads it (Zenoh logs to stdout, which becomes a pipe read here):
each session's ACL subject is logged once, the first denial of each kind (session, message,
key) once, and the count of denials when the session closes; every other Zenoh line is
passed through. A ``RUST_LOG`` of your own replaces that filter: keep
``zenoh::net::routing::interceptor::access_control=trace`` in it.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import threading
from pathlib import Path

import zenoh

from vtpc.protocol.cli import INTERRUPTED, CommaList, parser
from vtpc.protocol.zenoh_cfg import (
    DEFAULT_ENDPOINT,
    ENV_CONFIG,
    EXIT_ZENOH,
    close_session,
    config_from_args,
    exit_now,
    open_session,
    stop_on_signals,
)
from vtpc.tools.launch.secure_profile import (
    ACL_TARGET,
    AclTally,
    is_secure,
    parse_acl_line,
    refusal,
)

log = logging.getLogger("vtpc.router")
READY = "up: zid"  # how the line starts that says the router is up (launchers wait for it)


def command() -> list[str]:
    """The argv prefix that runs vtpc-router from this interpreter's environment: the
    console script when it is installed, else ``python -m vtpc.tools.launch.router``."""
    exe = Path(sys.executable)
    script = exe.with_name("vtpc-router")
    return [str(script)] if script.exists() else [str(exe), "-m", "vtpc.tools.launch.router"]


def build_parser() -> argparse.ArgumentParser:
    p = parser("vtpc-router", __doc__, paragraphs=2)
    p.add_argument(
        "--config",
        "--zenoh-config",
        dest="zenoh_config",
        metavar="FILE.json5",
        default=os.environ.get(ENV_CONFIG),
        help=f"Zenoh router config (default: ${ENV_CONFIG}, else none: the router listens on "
        f"{DEFAULT_ENDPOINT} with multicast scouting off)",
    )
    p.add_argument(
        "--listen",
        action=CommaList,
        nargs=None,
        metavar="ENDPOINT",
        help="endpoints to listen on, comma-separated or repeated; they replace the file's "
        "(default: the file's)",
    )
    p.add_argument(
        "--connect",
        action=CommaList,
        nargs=None,
        metavar="ENDPOINT",
        help="routers to connect to, comma-separated or repeated; they replace the file's "
        "(default: the file's)",
    )
    p.add_argument(
        "--cfg",
        action="append",
        metavar="KEY:VALUE",
        default=[],
        help="insert a JSON5 value into the config, repeatable, e.g. "
        "--cfg 'transport/link/tx/lease:3000' (default: none)",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="add Zenoh's own log at info level")
    return p


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    args = build_parser().parse_args(argv)
    # the shared flag logic (protocol/zenoh_cfg.py) with the mode fixed to router
    args.mode = "router"
    args._zenoh_role = "listen"
    return args


def _identity(session: zenoh.Session, zid: str) -> tuple[str, str]:
    """(the remote end of the session's link, ``cn NAME`` of its TLS certificate or ``""``);
    best effort: the link may be gone already."""
    for link in session.info.links():
        if str(link.zid) == zid:
            cn = link.auth_identifier
            return str(link.dst), f"cn {cn}" if cn else ""
    return "", ""


class AclLog:
    """Reads Zenoh's log from a pipe that replaces fd 1 (Zenoh writes its log to stdout):
    access-control lines become our log lines (``AclTally``), every other line goes on to
    the real stdout. A thread of its own, so no Zenoh call and no session is involved;
    ``close`` puts stdout back, which ends the pipe and the thread."""

    def __init__(self) -> None:
        self.tally = AclTally()
        self.lock = threading.Lock()
        self._stdout = os.dup(1)
        r, w = os.pipe()
        os.dup2(w, 1)
        os.close(w)
        # daemon too, so that a failure before ``close`` cannot keep the process alive
        self._thread = threading.Thread(target=self._run, args=(r,), name="zenoh-log", daemon=True)
        self._thread.start()

    def _run(self, r: int) -> None:
        with os.fdopen(r, "rb") as src:
            for raw in src:
                ev = parse_acl_line(raw.decode(errors="replace"))
                if ev is None:
                    os.write(self._stdout, raw)
                    continue
                with self.lock:
                    lines = self.tally.note(ev)
                for line in lines:
                    log.log(logging.WARNING if line.startswith("denied") else logging.INFO, line)

    def closed(self, zid: str) -> str:
        """``, N messages denied`` for a session that closed (or ``""``)."""
        with self.lock:
            return self.tally.summary(zid)

    def close(self) -> None:
        os.dup2(self._stdout, 1)  # the pipe's last writer goes: the thread reads to its end
        self._thread.join(5)
        os.close(self._stdout)


def _endpoints(v: object) -> str:
    """A config's endpoints (a list, or a per-mode dict of lists) as one short string."""
    if isinstance(v, dict):
        v = v.get("router", [])
    return ", ".join(map(str, v)) if isinstance(v, list) and v else "nothing"


def _serve(
    session: zenoh.Session, conf: zenoh.Config, stop: threading.Event, acl_log: AclLog | None
) -> None:
    """Log ``up:``, then each session that opens or closes, until ``stop``."""
    listen = json.loads(conf.get_json("listen/endpoints"))
    connect = json.loads(conf.get_json("connect/endpoints"))
    log.info(
        f"{READY} %s, listening on %s, connecting to %s",
        session.info.zid(),
        _endpoints(listen),
        _endpoints(connect),
    )
    events = session.info.declare_transport_events_listener(
        zenoh.handlers.FifoChannel(256), history=True
    )
    names: dict[str, str] = {}  # zid -> "zid (cn robot0)" while the session is open
    # A channel drained here, not a callback: no Zenoh call happens inside a callback.
    while True:
        ev = events.try_recv()
        if ev is None:
            if stop.is_set():
                break
            stop.wait(0.1)
            continue
        t = ev.transport
        zid = str(t.zid)
        if ev.kind == zenoh.SampleKind.PUT:
            dst, who = _identity(session, zid)
            names[zid] = f"{zid} ({who})" if who else zid
            at = f" at {dst}" if dst else ""
            log.info("session opened: %s %s%s", t.whatami, names[zid], at)
        else:
            denied = acl_log.closed(zid) if acl_log is not None else ""
            log.info("session closed: %s %s%s", t.whatami, names.pop(zid, zid), denied)
    events.undeclare()


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s vtpc-router %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    try:
        conf = config_from_args(args)
    except ValueError as e:  # the shared helper names the world's flag; ours is --config
        print(f"vtpc-router: {str(e).replace('--zenoh-config', '--config', 1)}", file=sys.stderr)
        return 2

    conf_json = {
        k: json.loads(conf.get_json(k))
        for k in ("listen", "connect", "access_control", "transport")
    }
    if reason := refusal(conf_json):
        print(f"vtpc-router: {reason}", file=sys.stderr)
        return 2
    level = "info" if args.verbose else "error"
    acl_log = None
    if is_secure(conf_json):
        acl_log = AclLog()
        level = f"{level},{ACL_TARGET}=trace"
    try:
        zenoh.init_log_from_env_or(level)
        stop = stop_on_signals()
        session = open_session(conf, "vtpc-router")
        if session is None:
            return EXIT_ZENOH
        try:
            _serve(session, conf, stop, acl_log)
        finally:
            # bounded, like every vtpc process: a frozen peer changes no exit or shutdown time
            closed = close_session(session, "router")
    finally:
        if acl_log is not None:
            acl_log.close()
    log.info("stopped")
    code = stop.exit_code(INTERRUPTED)  # a router runs until a signal: 130 or 143
    if not closed:
        exit_now(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
