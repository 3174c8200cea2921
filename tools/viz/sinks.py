"""The Rerun sinks of vtpc-viz: every requested one opened at once, and all of them shut
within a bound at exit (an unreachable viewer must not hold the process)."""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from pathlib import Path
from typing import Any

log = logging.getLogger("vtpc.viz")

FLUSH_TIMEOUT = 1.0  # [s] bound on flushing the sinks at exit


def open_sinks(rec: Any, args: argparse.Namespace, bp: Any) -> list[str]:
    """Attach every requested sink at once (rr.set_sinks); returns a description of each."""
    import rerun as rr

    sinks: list[Any] = []
    what: list[str] = []
    if args.save:
        args.save.parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(args.save))
        what.append(f"file {args.save}")
    if args.spawn:
        exe = Path(sys.executable).with_name("rerun")
        rr.spawn(
            port=args.spawn_port,
            connect=False,
            recording=rec,
            executable_path=str(exe) if exe.exists() else None,
        )
        url = f"rerun+http://127.0.0.1:{args.spawn_port}/proxy"
        sinks.append(rr.GrpcSink(url))
        what.append(f"viewer {url}")
    if args.serve is not None:
        srv = rr.GrpcServerSink(port=args.serve)
        sinks.append(srv)
        what.append(f"gRPC server {srv.uri}")
        print(
            f"vtpc-viz: serving gRPC at {srv.uri} — open it with: rerun --connect "
            f"rerun+http://<this host>:{args.serve}/proxy",
            flush=True,
        )
    for url in args.connect_viewer:
        sinks.append(rr.GrpcSink(url))
        what.append(f"viewer {url}")
    rec.set_sinks(*sinks, default_blueprint=bp)
    return what


def shut_sinks(rec: Any, timeout: float) -> bool:
    """Flush and close every sink (the .rrd gets its footer) within ``timeout`` [s]; False
    if Rerun is still busy then (an unreachable viewer: its gRPC client waits 5 s)."""

    def work() -> None:
        try:
            rec.flush(timeout_sec=FLUSH_TIMEOUT)
        except Exception as e:  # a viewer that went away must not crash the exit
            log.warning("flushing the Rerun sinks: %s", e)
        rec.disconnect()

    t = threading.Thread(target=work, name="rerun-shutdown", daemon=True)
    t.start()
    t.join(timeout)
    if t.is_alive():
        log.warning(
            "a Rerun sink is still busy after %.1f s; leaving it (a .rrd then has no "
            "footer: `rerun rrd optimize` adds one)",
            timeout,
        )
    return not t.is_alive()
