"""``vtpc.run``: one scenario to a ``RunResult``, in this process or as real processes.

In-process (the default) is ``tools/launch/inproc.py``: the world and every robot's planner
in one lockstep loop, the same arithmetic as a distributed lockstep run, in a fraction of
its time. ``distributed=True`` is ``vtpc-run``'s one-host path (``tools/launch/run.py``:
one ``vtpc-world`` and one ``vtpc-agent`` process per robot over Zenoh on a free loopback
port), read back from the run folder's metrics.json.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from vtpc.agents import planners
from vtpc.overrides import apply_overrides
from vtpc.result import RunResult, from_inproc, from_metrics
from vtpc.scenario import dumps
from vtpc.tools.launch import inproc
from vtpc.tools.launch.run import run_scenario
from vtpc.world.scenario import load
from vtpc.world.scenario_types import Scenario


def run(
    scenario: str | Path | Scenario,
    planner: str | None = None,
    seed: int | None = None,
    distributed: bool = False,
    *,
    out: str | Path | None = None,
    **overrides: object,
) -> RunResult:
    """Run ``scenario`` (a built-in name, a TOML file or a ``Scenario``) to its end.

    ``planner``: every robot's planner (a registered name, ``package.module:Class`` or an
    entry point of ``vtpc.planners``; default: the scenario's); ``seed``: the scenario's
    seed (movers, sonar noise, the traffic rule's back-off); ``overrides``: dotted paths as
    in ``vtpc-bench sweep --set`` (vtpc/overrides.py), e.g.
    ``**{"robot.max_wheel_speed": 0.3}`` or ``robot__max_wheel_speed=0.3``, ``max_time=60``.
    ``out``: the run folder of a distributed run (default: a new temporary folder, kept).

    Raises ScenarioError (a scenario or override that cannot run), ValueError (an unknown
    planner, before anything starts) and, distributed, RuntimeError (the world failed or did
    not finish; the message names its log)."""
    sc = scenario if isinstance(scenario, Scenario) else load(str(scenario))
    changes = dict(overrides) if seed is None else {**overrides, "seed": seed}
    ran = apply_overrides(sc, changes)
    for name in sorted({planner} if planner else {r.planner for r in ran.robots}):
        planners.resolve(name)  # an unknown one fails here, before anything starts
    if not distributed:
        if out is not None:
            raise ValueError("out= is a distributed run's folder; an in-process run writes none")
        res = inproc.run(ran, planner)
        return from_inproc(res, ran.name, ran.seed, [planner or r.planner for r in ran.robots])
    run_dir = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix=f"vtpc-{ran.name}-"))
    with tempfile.TemporaryDirectory(prefix="vtpc-scenario-") as tmp:
        if ran is sc and not isinstance(scenario, Scenario):
            source = str(scenario)  # the file or built-in as it is: its text is what runs
        else:
            path = Path(tmp) / f"{ran.name}.toml"
            path.write_text(dumps(ran))
            source = str(path)
        metrics = run_scenario(source, run_dir, planner=planner)
    return from_metrics(metrics, run_dir)
