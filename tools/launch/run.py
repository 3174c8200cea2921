"""vtpc-run SCENARIO: one world and one agent process per robot on this machine.

Starts vtpc-world listening on a free loopback port and a vtpc-agent process per robot
connected to it, waits for the world to finish, prints the per-robot table (the paper's
Table IV columns plus reached, time to goal, clearance, collisions; a legend below it says
what each column is) and writes paths.png in the run folder. On a terminal a status line
shows the sim time, the robots reached and the ticks per second while it runs.

Exit codes: 0 every robot reached its goal without a collision, 1 not (or a process of the
run failed: its last log lines are printed and the others stopped at once), 2 a bad flag,
scenario or planner (one line, before anything starts), 130 / 143 stopped by SIGINT /
SIGTERM.

The run is a one-host launch manifest built in memory (one_host), started by fleet.Fleet
from the same manifest.members as one host's share of a manifest file (vtpc-run --manifest
FILE --host H).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import sys
import threading
from collections.abc import Callable, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

from vtpc.protocol import keys
from vtpc.protocol.ids import format_ids
from vtpc.protocol.zenoh_cfg import stop_on_signals
from vtpc.tools.launch.fleet import Fleet, FleetSpec, Member
from vtpc.tools.launch.manifest import AgentSpec, Manifest, WorldSpec, members
from vtpc.tools.launch.preflight import planner_problems
from vtpc.tools.launch.procs import free_port
from vtpc.tools.launch.progress import Progress
from vtpc.tools.launch.run_flags import build_parser, world_flags
from vtpc.tools.launch.table import finish_text, table
from vtpc.world.scenario import ScenarioError, load, with_run_fields
from vtpc.world.scenario_types import Scenario

HOST = "local"  # the one host of a one-host manifest
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class RunFailed(RuntimeError):
    """A process of the run exited while the world still ran; the message says which and
    shows its last log lines."""


def one_host(
    scenario: str,
    out: Path,
    robot_ids: Sequence[int],
    endpoint: str,
    *,
    planner: str | None = None,
    world: str = "default",
    hosts_per_process: int = 1,
    fleet_key_file: Path | None = None,
    agent_timeout: float | None = None,
    world_args: Sequence[str] = (),
    agent_args: Sequence[str] = (),
) -> Manifest:
    """A one-host run as a launch manifest: ``vtpc-world`` listening on ``endpoint`` and
    recording to ``out``, and one ``vtpc-agent`` process per ``hosts_per_process`` robots
    connected to it. No ``--mode``: every process keeps its own default (peer).
    ``fleet_key_file`` goes to the world and every agent (``--fleet-key-file``);
    ``world_args`` and ``agent_args`` are further flags, verbatim."""
    fleet_args = ["--fleet-key-file", str(fleet_key_file.resolve())] if fleet_key_file else []
    planner_args = ["--planner", planner] if planner else []
    return Manifest(
        world=WorldSpec(
            host=HOST,
            scenario=scenario,
            mode=None,
            listen=[endpoint],
            agent_timeout=agent_timeout,
            record=str(out.resolve()),
            args=[*planner_args, *fleet_args, *world_args],
        ),
        agents=[
            AgentSpec(
                host=HOST,
                ids=format_ids(g),
                mode=None,
                connect=[endpoint],
                planner=planner,
                args=[*fleet_args, *agent_args],
            )
            for g in agent_groups(robot_ids, hosts_per_process)
        ],
        world_name=world,
    )


def run_scenario(
    scenario: str,
    out: Path,
    *,
    planner: str | None = None,
    world: str = "default",
    timeout: float | None = None,
    hosts_per_process: int = 1,
    stop: threading.Event | None = None,
    extra_world_args: Sequence[str] = (),
    rrd: Path | None = None,
    viz: bool = False,
    fleet_key_file: Path | None = None,
    agent_timeout: float | None = None,
    on_poll: Callable[[Fleet], None] | None = None,
    every: float = 0.05,
) -> dict[str, Any]:
    """Run one scenario through the distributed runtime on this host (``one_host``, through
    ``fleet.Fleet``); returns metrics.json as a dict. Raises RuntimeError if the world failed
    or did not finish within ``timeout`` [s] (default: 20 times the scenario's ``max_time``
    plus a minute), and ``RunFailed`` at once when an agent process exits while the world
    runs (an unknown planner, a refused id). Every process started is ended on return.

    ``rrd`` (save a Rerun recording) and ``viz`` (spawn a viewer) add a ``vtpc-viz`` bridge,
    started after the world and before the agents: it is subscribed before tick 0 because
    tick 0 waits for the agents, and the world never waits for it; if it fails, that is one
    line on stderr and the run goes on without it. ``on_poll(fleet)`` is called every
    ``every`` [s] while the run goes and once when the world has ended, before anything else
    is waited for (a benchmark's sampling)."""
    sc = load(scenario)
    out.mkdir(parents=True, exist_ok=True)
    ep = f"tcp/127.0.0.1:{free_port()}"
    logs = (out / "logs").resolve()
    scen_arg = scenario if not Path(scenario).exists() else str(Path(scenario).resolve())
    man = one_host(
        scen_arg,
        out,
        [r.id for r in sc.robots],
        ep,
        planner=planner,
        world=world,
        hosts_per_process=hosts_per_process,
        fleet_key_file=fleet_key_file,
        agent_timeout=agent_timeout,
        world_args=extra_world_args,
    )
    cast = members(man, HOST)
    if rrd is not None or viz:
        cast.insert(1, _viz_member(world, ep, rrd, viz))  # after the world, before the agents
    limit = timeout if timeout is not None else sc.max_time * 20 + 60
    with Fleet(FleetSpec(logs, tuple(cast))) as fleet:
        fleet.start()
        told: set[str] = set()

        def poll() -> None:
            _tell_viz_failure(fleet, told)
            if on_poll is not None:
                on_poll(fleet)

        ended = fleet.wait(limit, stop, poll, every, fail_fast=True)
        if ended == "limit":
            raise RuntimeError(f"{sc.name}: the world did not finish within {limit:.0f} s")
        if ended == "failed":
            assert fleet.failed is not None
            raise RunFailed(f"{sc.name}: {fleet.explain(fleet.failed)}")
        if ended == "stopped":  # SIGTERM to every process at once: the world writes its
            fleet.stop()  # record on the way out, and nobody waits for anybody's Finished
        code = fleet.end(10.0)
        if on_poll is not None:
            on_poll(fleet)
        if fleet.drain("agent", 5.0):
            print(
                "vtpc-run: some agents did not exit after the world finished; stopping them",
                file=sys.stderr,
            )
        drain = 2.0 if stop is not None and stop.is_set() else VIZ_DRAIN_S
        if fleet.drain("viz", drain):
            print(
                f"vtpc-run: vtpc-viz still draining after {drain:.0f} s; stopping it "
                f"(the recording keeps what it logged; see {logs}/viz.log)",
                file=sys.stderr,
            )
        if code != 0 and not (out / "metrics.json").exists():
            raise RuntimeError(f"{sc.name}: {fleet.explain(fleet['world'])}")
        metrics = read_metrics(out, sc.name, code, logs)
        metrics["_world_exit"] = code
        if fleet.role("viz"):
            metrics["_viz_exit"] = fleet["viz"].stop()
        return metrics


def agent_groups(ids: Sequence[int], hosts_per_process: int) -> list[list[int]]:
    """The robot ids shared out ``hosts_per_process`` at a time, one group per agent
    process."""
    return [list(ids[i : i + hosts_per_process]) for i in range(0, len(ids), hosts_per_process)]


def read_metrics(out: Path, name: str, code: int, logs: Path) -> dict[str, Any]:
    """The run folder's metrics.json; RuntimeError (pointing at ``logs``/world.log) if the
    world, which exited with ``code``, wrote none."""
    mpath = out / "metrics.json"
    if not mpath.exists():
        raise RuntimeError(
            f"{name}: the world exited with {code} and wrote no metrics; see {logs}/world.log"
        )
    metrics: dict[str, Any] = json.loads(mpath.read_text())
    return metrics


def _tell_viz_failure(fleet: Fleet, told: set[str]) -> None:
    """One line on stderr, once, for a viewer bridge that has exited early: the run goes
    on without it."""
    for p in fleet.early_exits():
        if fleet.member(p).optional and p.name not in told:
            told.add(p.name)
            last = p.tail(1)
            why = f": {last[0]}" if last else ""
            print(
                f"vtpc-run: {p.name} exited with {p.poll()}{why}; the run goes on without a "
                f"viewer (see {p.log})",
                file=sys.stderr,
            )


VIZ_READY_S = 30.0  # [s] longest wait for the bridge's ready line (a spawned viewer is slow)
VIZ_DRAIN_S = 30.0  # [s] after the world exits, the bridge may drain its queue this long


def _viz_member(world: str, ep: str, rrd: Path | None, spawn: bool) -> Member:
    """``vtpc-viz`` on the world's endpoint; ``start`` waits for its ready line, which it
    prints once the world has answered its scenario query (so it is connected and
    subscribed), and fails if it or the world exits first."""
    from vtpc.tools.viz.bridge import READY

    args = ["vtpc-viz", "--world", world, "--connect", ep]
    if rrd is not None:
        args += ["--out", str(rrd.resolve())]
    if spawn:
        args += ["--spawn"]
    return Member("viz", tuple(args), ready=READY, ready_s=VIZ_READY_S, optional=True)


# what drawing paths.png (and paths.pdf) imports: matplotlib, ~1 s
PLOT_MODULES = ("vtpc.tools.viz.plot", "matplotlib.backends.backend_pdf")


def _preload(modules: Sequence[str]) -> threading.Thread:
    """Import ``modules`` in a thread while the run goes, so that drawing paths.png once it
    has ended (or been interrupted) does not wait ~1 s for matplotlib. An import error is
    left for the main thread's own import to raise."""

    def load() -> None:
        for m in modules:
            with contextlib.suppress(Exception):
                importlib.import_module(m)

    th = threading.Thread(target=load, name="import the plotting modules", daemon=True)
    th.start()
    return th


def _checked(args: argparse.Namespace) -> tuple[Scenario, list[str]]:
    """The scenario as it will run (``--seed`` and ``--max-time`` applied) and every
    problem found before anything starts; ``ScenarioError``/``InvalidName`` for the first
    kind."""
    keys.check_world(args.world)
    sc = with_run_fields(load(args.scenario), seed=args.seed, max_time=args.max_time)
    problems = planner_problems(sc, args.planner)
    if args.hosts_per_process < 1:
        problems.append("--hosts-per-process must be >= 1")
    for flag, v in (("--timeout", args.timeout), ("--step-timeout", args.step_timeout)):
        if v is not None and not v > 0:
            problems.append(f"{flag} must be positive, got {v}")
    if args.fleet_key_file is not None:
        from vtpc.protocol.auth import FleetKey

        try:
            FleetKey.from_file(args.fleet_key_file)  # one line here, not one per process
        except ValueError as e:
            problems.append(str(e))
    return sc, problems


def main(argv: list[str] | None = None) -> int:
    p = build_parser()
    args = p.parse_args(argv)
    if args.manifest is not None:
        from vtpc.tools.launch.manifest import main_manifest

        return main_manifest(
            args.manifest,
            host=args.host,
            run=args.host is not None and not args.print,
            out=args.out,
        )
    if args.scenario is None:
        p.error("a scenario (or --manifest FILE) is required")
    try:
        sc, problems = _checked(args)
    except (ScenarioError, keys.InvalidName) as e:
        problems = str(e).splitlines()
    for line in problems:
        print(f"vtpc-run: {line}", file=sys.stderr)
    if problems:
        return EXIT_USAGE
    viz = args.viz
    if viz:
        from vtpc.tools.viz.display import viewer_problem

        why = viewer_problem()
        if why is not None:
            keep = " (--rrd still records)" if args.rrd else "; --rrd FILE records the run"
            print(f"vtpc-run: --viz: {why}: running without a viewer{keep}", file=sys.stderr)
            viz = False
    out = args.out or Path("runs") / f"{sc.name}-{datetime.now():%Y%m%d-%H%M%S}"
    stop = stop_on_signals()
    progress = Progress(out / "trajectory.jsonl", sc.max_time, sys.stderr)
    plotting = _preload(PLOT_MODULES)
    try:
        metrics = run_scenario(
            args.scenario,
            out,
            planner=args.planner,
            world=args.world,
            timeout=args.timeout if args.timeout is not None else sc.max_time * 20 + 60,
            hosts_per_process=args.hosts_per_process,
            stop=stop,
            extra_world_args=world_flags(args),
            rrd=args.rrd,
            viz=viz,
            fleet_key_file=args.fleet_key_file,
            on_poll=progress,
        )
    except (RuntimeError, ScenarioError, FileNotFoundError) as e:
        progress.close()
        print(f"vtpc-run: {e}", file=sys.stderr)
        return stop.exit_code() if stop.is_set() else EXIT_FAILED
    finally:
        plotting.join()  # no interpreter exit in the middle of an import
    progress.close()
    from vtpc.tools.viz.plot import draw_run

    png = draw_run(sc, out, out / "paths.png", title=f"{sc.name} ({finish_text(metrics)})")
    print(table(metrics))
    print(f"run folder: {out}  (metrics.json, trajectory.jsonl, {png.name}, logs/)")
    if args.rrd:
        viewer = Path(sys.executable).with_name("rerun")
        print(
            f"recording: {args.rrd}  (open it with: {viewer if viewer.exists() else 'rerun'} "
            f"{args.rrd})"
        )
    if stop.is_set():
        return stop.exit_code()
    ok = all(r["reached"] and r["collisions"] == 0 for r in metrics["robots"])
    return EXIT_OK if ok else EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
