"""vtpc-run's command line: its flags (every one with its help and default, the planners
listed), and the world's flags it passes through (--clock --seed --max-time --step-timeout).
The description ``--help`` opens with is tools/launch/run.py's docstring."""

from __future__ import annotations

import argparse
from pathlib import Path

from vtpc.protocol.cli import parser


def build_parser() -> argparse.ArgumentParser:
    from vtpc.agents.catalog import planner_help
    from vtpc.tools.launch import run

    p = parser("vtpc-run", run.__doc__, paragraphs=3)
    p.add_argument(
        "scenario", nargs="?", help="built-in name or TOML file (required unless --manifest)"
    )
    p.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        help="run folder (default: runs/NAME-YYYYmmdd-HHMMSS; with --manifest, the logs)",
    )
    p.add_argument(
        "--planner",
        help=planner_help("every robot's planner (default: each robot's in the scenario)"),
    )
    p.add_argument("--world", default="default", help="world name in every key")
    p.add_argument(
        "--hosts-per-process",
        type=int,
        default=1,
        metavar="K",
        help="robots hosted per agent process (1: one process per robot)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        metavar="S",
        help="wall-clock limit for the run [s] (default: 20 x max_time + 60 s)",
    )
    p.add_argument(
        "--viz",
        action="store_true",
        help="watch the run in a Rerun viewer (without a display: one line, and no viewer)",
    )
    p.add_argument(
        "--rrd",
        type=Path,
        metavar="FILE",
        help="save a Rerun recording of the run to FILE (default: none)",
    )
    p.add_argument(
        "--fleet-key-file",
        type=Path,
        metavar="PATH",
        help="pre-shared fleet key (mode 0600) for the world and every agent (default: none)",
    )
    g = p.add_argument_group("the world's clock and limits (passed to vtpc-world)")
    g.add_argument(
        "--clock",
        choices=("lockstep", "realtime"),
        help="lockstep (deterministic) or realtime (default: the world's, lockstep)",
    )
    g.add_argument(
        "--seed", type=int, metavar="N", help="the world's seed (default: the scenario's)"
    )
    g.add_argument(
        "--max-time",
        type=float,
        metavar="S",
        help="sim-time limit of the run [s] (default: the scenario's)",
    )
    g.add_argument(
        "--step-timeout",
        type=float,
        metavar="S",
        help="lockstep: longest wait for one tick's commands [s] (default: the world's, 2)",
    )
    m = p.add_argument_group("multi-host launch manifests")
    m.add_argument(
        "--manifest",
        type=Path,
        metavar="FILE",
        help="a multi-host launch manifest (deployments/fleet.toml): print every "
        "host's commands, or run --host H's share here (default: none)",
    )
    m.add_argument(
        "--host", metavar="NAME", help="with --manifest: the host to run (default: none)"
    )
    m.add_argument("--print", action="store_true", help="with --manifest: only print")
    return p


def world_flags(args: argparse.Namespace) -> list[str]:
    """The world's flags ``vtpc-run`` passes through (``--clock --seed --max-time
    --step-timeout``), those given."""
    out: list[str] = []
    for flag, v in (
        ("--clock", args.clock),
        ("--seed", args.seed),
        ("--max-time", args.max_time),
        ("--step-timeout", args.step_timeout),
    ):
        if v is not None:
            out += [flag, str(v)]
    return out
