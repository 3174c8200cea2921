"""Shared Zenoh CLI flags -> ``zenoh.Config`` (zenoh-python's examples/common/common.py idea).

Every vtpc process takes ``--mode --connect --listen --zenoh-config --cfg KEY:VALUE``.
Multicast scouting is off unless a config file turns it on: endpoints are explicit.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import re
import sys
import threading

import zenoh

from vtpc.protocol.cli import CommaList, Stop, stop_on

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
# Transmission queue of the REAL_TIME priority (scans and commands, express, DROP): Zenoh's
# default holds 2 messages and drops after waiting 1 ms for room. A lockstep world publishes
# every robot's scan in one burst, and at 256 robots on 2 busy cores ~60 scans a tick were
# dropped (then re-sent 0.1 s later): 6 ticks/s. 16 slots and a 10 ms wait: 14 ticks/s.
# (key, ours, Zenoh's default): a config file that sets another value keeps it.
TX_QUEUE = (
    ("transport/link/tx/queue/size/real_time", 16, 2),
    ("transport/link/tx/queue/congestion_control/drop/wait_before_drop", 10_000, 1_000),  # [µs]
)
# Zenoh reassembles a fragmented message of up to 1 GiB before anyone can look at it: a
# session sending 10 MB payloads grew the world from 52 to 185 MB. Ours: the largest
# legitimate payload (messages.MAX_PAYLOAD, 1 MiB) plus 64 KiB for key and headers; larger
# messages are dropped by Zenoh while they arrive, fragment by fragment, never copied whole.
MAX_MESSAGE = ("transport/link/rx/max_message_size", (1 << 20) + (64 << 10), 1 << 30)  # [bytes]
DEFAULTS = (*TX_QUEUE, MAX_MESSAGE)
CLOSE_TIMEOUT_S = 1.0  # [s] longest wait for session.close() (a frozen peer holds it ~10 s)
ENV_CONFIG = "VTPC_ZENOH_CONFIG"


def add_zenoh_args(parser: argparse.ArgumentParser, *, role: str) -> None:
    """Add the shared flags. ``role`` is "listen" (the world: listens on the default
    endpoint) or "connect" (agents, viz: connect to it)."""
    g = parser.add_argument_group("zenoh")
    g.add_argument(
        "--mode",
        choices=("peer", "client", "router"),
        default=None,
        help="Zenoh session mode (default: the config file's, else peer)",
    )
    mine = f"{DEFAULT_ENDPOINT} unless the other flag or --zenoh-config gives endpoints"
    for flag, what in (("--connect", "connect to"), ("--listen", "listen on")):
        ours = (flag == "--listen") == (role == "listen")
        g.add_argument(
            flag,
            action=CommaList,
            nargs=None,
            metavar="ENDPOINT",
            help=f"endpoints to {what}, comma-separated or repeated "
            f"(default: {mine if ours else 'none'})",
        )
    g.add_argument(
        "--zenoh-config",
        metavar="FILE.json5",
        default=os.environ.get(ENV_CONFIG),
        help=f"Zenoh config file (default: ${ENV_CONFIG}, else none); flags override it",
    )
    g.add_argument(
        "--cfg",
        action="append",
        metavar="KEY:VALUE",
        default=[],
        help="insert a JSON5 value into the config, repeatable, e.g. "
        "--cfg 'transport/shared_memory/enabled:false' (default: none)",
    )
    parser.set_defaults(_zenoh_role=role)


def config_from_args(args: argparse.Namespace) -> zenoh.Config:
    """Build the session config; raises ValueError with a one-line reason on bad input."""
    if args.zenoh_config:
        try:
            conf = zenoh.Config.from_file(args.zenoh_config)
        except Exception as e:  # zenoh raises its own ZError; we want one clear line
            raise ValueError(f"--zenoh-config {args.zenoh_config}: {e}") from None
    else:
        conf = zenoh.Config()
        conf.insert_json5("scouting/multicast/enabled", "false")
    if args.mode is not None:
        conf.insert_json5("mode", json.dumps(args.mode))
    elif not args.zenoh_config:
        conf.insert_json5("mode", '"peer"')
    if args.zenoh_config and json.loads(conf.get_json("scouting/multicast/enabled")) is None:
        conf.insert_json5("scouting/multicast/enabled", "false")  # explicit endpoints only
    for key, ours, zenoh_default in DEFAULTS:
        if not args.zenoh_config or json.loads(conf.get_json(key)) == zenoh_default:
            conf.insert_json5(key, json.dumps(ours))
    connect = args.connect
    listen = args.listen
    if not args.zenoh_config:
        if args._zenoh_role == "listen" and listen is None and connect is None:
            listen = [DEFAULT_ENDPOINT]
        if args._zenoh_role == "connect" and connect is None and listen is None:
            connect = [DEFAULT_ENDPOINT]
    try:
        if connect:
            conf.insert_json5("connect/endpoints", json.dumps(connect))
        if listen:
            conf.insert_json5("listen/endpoints", json.dumps(listen))
        for item in args.cfg:
            key, sep, value = item.partition(":")
            if not sep:
                raise ValueError(f"--cfg {item!r}: expected KEY:VALUE")
            conf.insert_json5(key, value)
    except ValueError:
        raise
    except Exception as e:
        raise ValueError(f"invalid Zenoh setting: {e}") from None
    return conf


def stop_on_signals() -> Stop:
    """An event set by SIGINT or SIGTERM: every process's main loop watches one; its
    ``exit_code`` is what the process exits with once stopped (130 or 143)."""
    stop = Stop()
    stop_on(stop)
    return stop


EXIT_ZENOH = 2  # a session that cannot open: a bad endpoint, a port in use, no router
_SOURCE = re.compile(r"\s+at\s+/\S+?\.rs:\d+\.?")  # " at /root/.cargo/.../tcp.rs:61."
_HINTS = (
    # (what Zenoh's message contains, what we say, the hint)
    (
        "Address already in use",
        "the address is in use",
        "another vtpc-world or router listens there: stop it or pick another port "
        "(--listen tcp/HOST:PORT)",
    ),
    (
        "Cannot assign requested address",
        "this host has no such address",
        "listen on an address of this host (e.g. tcp/0.0.0.0:7447)",
    ),
    (
        "Unable to connect to any of",
        "no router or peer answered",
        "start the world or router there first, or check --connect, the address and any firewall",
    ),
    (
        "not supported for",
        "the protocol is unknown",
        "endpoints look like tcp/HOST:PORT (or tls/, udp/, quic/)",
    ),
)


def zenoh_error(prog: str, error: str) -> str:
    """Zenoh's error from ``zenoh.open`` as one line with a hint: ``prog: cannot open the
    Zenoh session on ENDPOINT: WHAT; hint: ...`` (no Rust source paths)."""
    text = " ".join(_SOURCE.sub("", error).split())
    where = re.search(r"\b(?:tcp|udp|tls|quic|ws|unixsock-stream)/[^\s\],)\]]+", text)
    at = f" on {where.group(0).rstrip('.:')}" if where else ""
    for needle, what, hint in _HINTS:
        if needle in text:
            return f"{prog}: cannot open the Zenoh session{at}: {what}; hint: {hint}"
    return (
        f"{prog}: cannot open the Zenoh session: {text}; hint: check --listen, --connect, "
        "--mode and --zenoh-config"
    )


def open_session(conf: zenoh.Config, prog: str) -> zenoh.Session | None:
    """Open the session, or print one line (``zenoh_error``) and return None: the caller
    exits with ``EXIT_ZENOH``."""
    try:
        return zenoh.open(conf)
    except Exception as e:  # zenoh raises its own ZError; one clear line is enough
        print(zenoh_error(prog, str(e)), file=sys.stderr)
        return None


def close_session(session: zenoh.Session, prog: str, timeout: float = CLOSE_TIMEOUT_S) -> bool:
    """Close ``session`` within ``timeout`` seconds, whatever its peers do; True if it closed.

    The one place every vtpc process closes its session. A peer that stopped reading (a
    subscriber frozen with SIGSTOP) makes ``close()`` wait ~10 s and then raise ``ZError``:
    neither may change an exit code or the 2 s shutdown. So the close runs in a daemon
    thread; its error, or its not finishing in time, is one warning line, and the caller
    exits as it would have (``exit_now`` when False, so that no exit hook waits on it)."""
    errors: list[BaseException] = []

    def close() -> None:
        try:
            session.close()
        except Exception as e:  # zenoh's ZError ("close operation timed out") and kin
            errors.append(e)

    th = threading.Thread(target=close, name="zenoh-close", daemon=True)
    th.start()
    th.join(timeout)
    log = logging.getLogger(f"vtpc.{prog}")
    if th.is_alive():
        log.warning("closing the Zenoh session took over %.1f s (a peer not reading?)", timeout)
        return False
    if errors:
        log.warning("closing the Zenoh session: %s", str(errors[0]).split(" at /")[0])
    return True


def exit_now(code: int) -> None:
    """Leave at once with ``code`` (after flushing stdio): a session that did not close
    holds threads that interpreter shutdown would wait on."""
    sys.stdout.flush()
    sys.stderr.flush()
    logging.shutdown()
    os._exit(code)
