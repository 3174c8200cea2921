"""vtpc-world --scenario NAME|FILE: the only process that knows the map.

It simulates every robot, the static map and the movers, publishes each robot's sonar scan
and applies its agent's command, one tick per dt (lockstep: every live agent's command
before each step), and writes the run record with --out DIR.

Exit codes: 0 the run finished (every robot done, or max_time), 1 agents missing or lost,
2 a bad flag, scenario or Zenoh endpoint (one line, never a traceback), 130 / 143 stopped
by SIGINT / SIGTERM (metrics.json is written first).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from vtpc.protocol import auth, keys
from vtpc.protocol.cli import parser
from vtpc.protocol.zenoh_cfg import (
    EXIT_ZENOH,
    add_zenoh_args,
    close_session,
    config_from_args,
    exit_now,
    open_session,
    stop_on_signals,
)
from vtpc.world.bindings import LEASE_S
from vtpc.world.scenario import ScenarioError, load, with_run_fields

EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    p = parser("vtpc-world", __doc__, paragraphs=3)
    p.add_argument(
        "--scenario",
        help="built-in name or TOML file (default: the record's, with --resume; else required)",
    )
    p.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="continue the run recorded in DIR from its last checkpoint (default: a new run)",
    )
    p.add_argument(
        "--checkpoint-every",
        type=float,
        default=1.0,
        metavar="S",
        help="sim seconds between checkpoints in the record",
    )
    p.add_argument("--world", default="default", help="world name in every key")
    p.add_argument(
        "--clock",
        choices=("lockstep", "realtime"),
        default="lockstep",
        help="lockstep (deterministic) or realtime (wall-clock pacing)",
    )
    p.add_argument(
        "--seed",
        type=int,
        metavar="N",
        help="seed of everything random in the world (default: the scenario's)",
    )
    p.add_argument(
        "--max-time",
        type=float,
        metavar="S",
        help="sim-time limit of the run [s] (default: the scenario's)",
    )
    p.add_argument(
        "--rate",
        type=float,
        metavar="HZ",
        help="realtime: ticks per wall second (default: 1/dt, real time)",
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
        help="lockstep: longest wait for one tick's commands [s]",
    )
    p.add_argument(
        "--agent-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="wait this long for every agent before tick 0 [s]",
    )
    p.add_argument(
        "--agent-lease",
        type=float,
        default=LEASE_S,
        metavar="S",
        help="a robot whose agent sends no valid command this long, while the world awaits "
        "one, is lost, whatever its token says [s]",
    )
    p.add_argument(
        "--fleet-key-file",
        metavar="PATH",
        help="pre-shared fleet key (mode 0600): only agents holding it get a task, and the "
        "binding key in the task reply is wrapped under it (default: none)",
    )
    p.add_argument(
        "--out",
        "--record",
        dest="record",
        type=Path,
        metavar="DIR",
        help="write scenario.toml, trajectory.jsonl, checkpoint.json and metrics.json here "
        "(default: no record)",
    )
    p.add_argument(
        "--planner",
        # the world only passes the name to the agents, which may run elsewhere with other
        # plug-ins (and world/ never imports agents/): the list is vtpc-agent's
        help="every robot's planner, a name its agents know: vtpc-agent --help lists them "
        "(default: each robot's in the scenario)",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")
    add_zenoh_args(p, role="listen")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s vtpc-world %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    try:
        keys.check_world(args.world)
        if args.resume is not None:
            if args.record is not None and args.record != args.resume:
                raise ValueError("--resume DIR records into DIR; drop --out")
            args.record = args.resume
            if not (args.resume / "checkpoint.json").exists():
                raise ValueError(f"--resume {args.resume}: no checkpoint.json there")
            sc = load(args.scenario or str(args.resume / "scenario.toml"))
        elif args.scenario is None:
            raise ValueError("--scenario is required (or --resume DIR)")
        else:
            sc = load(args.scenario)
        sc = with_run_fields(sc, seed=args.seed, max_time=args.max_time)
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
        if args.record is not None and args.resume is None:
            try:
                args.record.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise ValueError(f"--out {args.record}: cannot create it: {e.strerror}") from None
    except (ScenarioError, ValueError) as e:
        print(f"vtpc-world: {e}", file=sys.stderr)
        return EXIT_USAGE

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
        return EXIT_USAGE
    session = open_session(conf, "vtpc-world")
    if session is None:
        return EXIT_ZENOH
    code = 1  # an exception below still closes the session, then propagates
    try:
        code = stop.exit_code(server.run(session))
    finally:
        closed = close_session(session, "world")
    if not closed:
        exit_now(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
