"""What is checked before anything starts: can every planner a scenario names be built here?

``vtpc-scenario validate`` and ``vtpc-run`` ask this, so that an unknown planner is one line
at once (``$.robots[0].planner: unknown planner 'x'; known planners: ...``), not an agent
that exits while the world waits 30 s for it. The world does not ask: its agents may run on
other hosts, with plug-ins the world's host lacks.

A planner is checked by building it (``planners.make``) for the task of the first robot that
names it, so a plug-in that imports but cannot be constructed is caught too.
"""

from __future__ import annotations

from vtpc.world.scenario import task_for
from vtpc.world.scenario_types import Scenario


def planner_problems(sc: Scenario, override: str | None = None) -> list[str]:
    """One line per planner of ``sc`` that cannot be built here, each starting with where it
    is named: ``$.robots[I].planner`` (the first robot that names it) or ``--planner`` (an
    ``override`` for every robot). Empty when every one builds."""
    from vtpc.agents import planners  # imports every built-in planner: only when asked

    out: list[str] = []
    tried: set[str] = set()
    for i, r in enumerate(sc.robots):
        name = override or r.planner
        if name in tried:
            continue
        tried.add(name)
        where = "--planner" if override else f"$.robots[{i}].planner"
        try:
            planners.make(name, task_for(sc, i, name))
        except Exception as e:  # a plug-in is user code: whatever it raises is one line here
            text = str(e) if isinstance(e, ValueError) else f"{type(e).__name__}: {e}"
            out.append(f"{where}: {text}")
    return out
