"""The planners an agent can run, as command lines name them: ``--planner`` of vtpc-agent,
vtpc-world and vtpc-run lists them in its help from here, so the list is the registry's
(agents/planners/__init__.py) and never a copy that drifts."""

from __future__ import annotations

from vtpc.agents import planners


def names() -> list[str]:
    """The registered planners' names, sorted."""
    return sorted(planners.REGISTRY)


def planner_help(what: str) -> str:
    """``--planner``'s help: ``what`` it sets, then the planners it may name."""
    return f"{what}: one of {', '.join(names())}, or a plug-in package.module:Class"
