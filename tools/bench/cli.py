"""vtpc-bench: reproduce the paper's tables through the distributed runtime, and the
benchmarks beside them.

``COMMANDS`` is the one registry of its subcommands. Each lives in its own module with a
``HELP`` line, a ``configure(parser)`` that adds its arguments and a ``cmd_NAME(args)`` that
returns the exit code; to add one, write those and list it here. A module that cannot be
imported is an error, not a missing subcommand.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from vtpc.protocol.cli import HelpFormatter, parser, plain
from vtpc.tools.bench import pulse, scale, soak, suite, sweep, table3, table4


@dataclass(frozen=True)
class Subcommand:
    name: str
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


COMMANDS = (
    Subcommand("table3", table3.HELP, table3.configure, table3.cmd_table3),
    Subcommand("scale", scale.HELP, scale.configure, scale.cmd_scale),
    Subcommand("soak", soak.HELP, soak.configure, soak.cmd_soak),
    Subcommand("table4", table4.HELP, table4.configure, table4.cmd_table4),
    Subcommand("suite", suite.HELP, suite.configure, suite.cmd_suite),
    Subcommand("sweep", sweep.HELP, sweep.configure, sweep.cmd_sweep),
    Subcommand("pulse", pulse.HELP, pulse.configure, pulse.cmd_pulse),
)


def build_parser(commands: Sequence[Subcommand] = COMMANDS) -> argparse.ArgumentParser:
    """The ``vtpc-bench`` parser, one subparser per command; ValueError if a name is listed
    twice."""
    names = [c.name for c in commands]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"vtpc-bench subcommand {', '.join(twice)} is listed twice")
    p = parser("vtpc-bench", __doc__)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", help="one of:")
    for c in commands:
        sp = sub.add_parser(
            c.name, help=c.help, description=plain(c.help), formatter_class=HelpFormatter
        )
        c.configure(sp)
        sp.set_defaults(func=c.run)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    code: int = args.func(args)
    return code


if __name__ == "__main__":
    sys.exit(main())
