"""vtpc-agent --id K: one robot (or several hosted: --id 0-63, --id 0,3,5).

It asks the world for its robot's task (start, goal, robot and sonar parameters, planner),
then answers each scan with wheel speeds from its own planner until the world finishes.

Exit codes: 0 the world finished, 1 no world or task in time (or the world went away),
2 a bad flag, an id the scenario lacks, an unknown planner or a Zenoh endpoint that cannot
open (one line), 3 refused: another agent drives that robot, 130 / 143 stopped by SIGINT /
SIGTERM.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time

from vtpc.protocol import auth, keys
from vtpc.protocol.cli import INTERRUPTED, parser
from vtpc.protocol.ids import InvalidIds, parse_ids
from vtpc.protocol.zenoh_cfg import (
    EXIT_ZENOH,
    add_zenoh_args,
    close_session,
    config_from_args,
    exit_now,
    open_session,
    stop_on_signals,
)


def build_parser() -> argparse.ArgumentParser:
    from vtpc.agents.catalog import planner_help

    p = parser("vtpc-agent", __doc__, paragraphs=3)
    p.add_argument(
        "--id", required=True, dest="ids", help="robot id(s): K, A-B, or K,L,... (required)"
    )
    p.add_argument("--world", default="default", help="world name in every key")
    p.add_argument(
        "--planner",
        help=planner_help("these robots' planner (default: the one their task names)"),
    )
    p.add_argument(
        "--world-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="wait this long for the world and its task answer, counted from the start "
        "(a client session's connecting included), and exit when its token is gone this "
        "long [s]",
    )
    p.add_argument(
        "--fleet-key-file",
        metavar="PATH",
        help="pre-shared fleet key (mode 0600): authenticates the task exchange with the "
        "world and hides the binding key in it (the world needs the same file; default: none)",
    )
    p.add_argument("--no-trace", action="store_true", help="do not publish PlanTrace")
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")
    add_zenoh_args(p, role="connect")
    return p


def main(argv: list[str] | None = None) -> int:
    started = time.monotonic()  # the world timeout counts from here, the session's opening too
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s vtpc-agent %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    try:
        try:
            ids = parse_ids(args.ids)
        except InvalidIds as e:
            raise ValueError(f"--id: {e}") from None
        keys.check_world(args.world)
        conf = config_from_args(args)
        if not args.world_timeout > 0:
            raise ValueError(f"--world-timeout must be positive, got {args.world_timeout}")
        fleet = auth.FleetKey.from_file(args.fleet_key_file) if args.fleet_key_file else None
        # one wait, whatever the mode: a client's connecting to its router is part of it
        # (the deployment file's 30 s is the default world timeout), unless --cfg says
        if json.loads(conf.get_json("mode")) == "client" and not any(
            c.startswith("connect/timeout_ms:") for c in args.cfg
        ):
            conf.insert_json5("connect/timeout_ms", str(round(args.world_timeout * 1000)))
    except ValueError as e:
        print(f"vtpc-agent: {e}", file=sys.stderr)
        return 2

    from vtpc.agents.node import AgentConfig, AgentStartError, run_agents

    stop = stop_on_signals()
    session = open_session(conf, "vtpc-agent")
    if session is None:
        return EXIT_ZENOH
    try:
        code = run_agents(
            session,
            ids,
            AgentConfig(
                world=args.world,
                planner=args.planner,
                world_timeout=args.world_timeout,
                trace=not args.no_trace,
                fleet=fleet,
            ),
            stop,
            started,
        )
    except AgentStartError as e:
        print(f"vtpc-agent: {e}", file=sys.stderr)
        code = e.code
    finally:
        closed = close_session(session, "agent")
    if stop.is_set() and code == 0:  # the loop ended on a signal, not on Finished
        code = stop.exit_code(INTERRUPTED)
    if not closed:
        exit_now(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
