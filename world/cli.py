"""``vtpc-world --scenario NAME|FILE``: the only process that knows the map."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from vtpc.protocol import auth, keys
from vtpc.protocol.zenoh_cfg import (
    add_zenoh_args,
    close_session,
    config_from_args,
    exit_now,
    open_session,
    stop_on_signals,
)
from vtpc.world.bindings import LEASE_S
from vtpc.world.scenario import ScenarioError, load


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="vtpc-world", description=__doc__)
    p.add_argument("--scenario", help="built-in name or TOML file (required unless --resume)")
    p.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="continue the run recorded in DIR from its last checkpoint",
    )
    p.add_argument(
        "--checkpoint-every",
        type=float,
        default=1.0,
        metavar="S",
        help="sim seconds between checkpoints in the record (default 1)",
    )
    p.add_argument("--world", default="default", help="world name in every key (default: default)")
    p.add_argument(
        "--clock",
        choices=("lockstep", "realtime"),
        default="lockstep",
        help="lockstep (deterministic, default) or realtime (wall-clock pacing)",
    )
    p.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="realtime: ticks per wall second (default 1/dt: real time)",
    )
    p.add_argument(
        "--watchdog",
        type=float,
        default=0.5,
        metavar="S",
        help="realtime: stop a robot whose newest command is older than this [s]",
    )
    p.add_argument(
        "--step-timeout",
        type=float,
        default=2.0,
        metavar="S",
        help="lockstep: longest wait for one tick's commands [s] (default 2)",
    )
    p.add_argument(
        "--agent-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="wait this long for every agent before tick 0 [s] (default 30)",
    )
    p.add_argument(
        "--agent-lease",
        type=float,
        default=LEASE_S,
        metavar="S",
        help="a robot whose agent sends no valid command this long, while the world awaits "
        f"one, is lost, whatever its token says [s] (default {LEASE_S:g})",
    )
    p.add_argument(
        "--fleet-key-file",
        metavar="PATH",
        help="pre-shared fleet key (mode 0600): only agents holding it get a task, and the "
        "binding key in the task reply is wrapped under it",
    )
    p.add_argument(
        "--record",
        type=Path,
        metavar="DIR",
        help="write scenario.toml, trajectory.jsonl and metrics.json here",
    )
    p.add_argument("--planner", help="override every robot's planner")
    p.add_argument("-v", "--verbose", action="store_true")
    add_zenoh_args(p, role="listen")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s vtpc-world %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    try:
        keys.check_world(args.world)
        if args.resume is not None:
            if args.record is not None and args.record != args.resume:
                raise ValueError("--resume DIR records into DIR; drop --record")
            args.record = args.resume
            if not (args.resume / "checkpoint.json").exists():
                raise ValueError(f"--resume {args.resume}: no checkpoint.json there")
            sc = load(args.scenario or str(args.resume / "scenario.toml"))
        elif args.scenario is None:
            raise ValueError("--scenario is required (or --resume DIR)")
        else:
            sc = load(args.scenario)
        conf = config_from_args(args)
        for name, v in (
            ("--step-timeout", args.step_timeout),
            ("--agent-timeout", args.agent_timeout),
            ("--agent-lease", args.agent_lease),
            ("--watchdog", args.watchdog),
            ("--checkpoint-every", args.checkpoint_every),
            ("--rate", args.rate if args.rate is not None else 1.0),
        ):
            if not v > 0:
                raise ValueError(f"{name} must be positive, got {v}")
        fleet = auth.FleetKey.from_file(args.fleet_key_file) if args.fleet_key_file else None
    except (ScenarioError, ValueError) as e:
        print(f"vtpc-world: {e}", file=sys.stderr)
        return 2

    from vtpc.world.server import ServerConfig, WorldServer

    stop = stop_on_signals()
    cfg = ServerConfig(
        world=args.world,
        clock=args.clock,
        step_timeout=args.step_timeout,
        agent_timeout=args.agent_timeout,
        rate=args.rate,
        watchdog=args.watchdog,
        checkpoint_every=args.checkpoint_every,
        record=args.record,
        planner_override=args.planner,
        agent_lease=args.agent_lease,
        fleet=fleet,
        resume=args.resume is not None,
    )
    try:
        server = WorldServer(sc, cfg, stop)
    except (OSError, ValueError, KeyError) as e:
        if args.resume is None:
            raise
        print(f"vtpc-world: cannot resume from {args.resume}: {e}", file=sys.stderr)
        return 2
    session = open_session(conf, "vtpc-world")
    if session is None:
        return 1
    code = 1  # an exception below still closes the session, then propagates
    try:
        code = server.run(session)
    finally:
        closed = close_session(session, "world")
    if not closed:
        exit_now(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
