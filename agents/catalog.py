"""``--planner``'s help text, one for every command that takes the flag (vtpc-agent,
vtpc-world, vtpc-run, vtpc-bench scale): it lists the planners from the registry
(``planners.names``: the built-ins and the installed plug-ins), never from a copy that
drifts."""

from __future__ import annotations

from vtpc.agents import planners


def planner_help(what: str) -> str:
    """``--planner``'s help: ``what`` it sets, then the planners it may name."""
    return f"{what}: one of {', '.join(planners.names())}, or a plug-in package.module:Class"
