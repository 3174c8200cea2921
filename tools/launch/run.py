"""``vtpc-run SCENARIO``: one world and one agent process per robot on this machine.

Starts ``vtpc-world`` listening on a free loopback port and a ``vtpc-agent`` process per
robot connected to it, waits for the world to finish, prints the per-robot table (the
paper's Table IV columns plus reached, time to goal, clearance, collisions) and writes
``paths.png`` in the run folder. Exits non-zero if any robot did not reach its goal.

The run is a one-host launch manifest built in memory (``one_host``), started by
``fleet.Fleet`` from the same ``manifest.members`` as one host's share of a manifest file
(``vtpc-run --manifest FILE --host H``).
"""

from __future__ import annotations

import argparse
import json
import sys
import textwrap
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
from vtpc.tools.launch.procs import free_port
from vtpc.world.scenario import ScenarioError, load

HOST = "local"  # the one host of a one-host manifest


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
    plus a minute). Every process started is ended on return.

    ``rrd`` (save a Rerun recording) and ``viz`` (spawn a viewer) add a ``vtpc-viz`` bridge,
    started after the world and before the agents: it is subscribed before tick 0 because
    tick 0 waits for the agents, and the world never waits for it. ``on_poll(fleet)`` is
    called every ``every`` [s] while the run goes and once when the world has ended, before
    anything else is waited for (a benchmark's sampling)."""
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
        poll = (lambda: on_poll(fleet)) if on_poll is not None else None
        if fleet.wait(limit, stop, poll, every) == "limit":
            raise RuntimeError(f"{sc.name}: the world did not finish within {limit:.0f} s")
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


VIZ_READY_S = 30.0  # [s] longest wait for the bridge's ready line (a spawned viewer is slow)
VIZ_DRAIN_S = 30.0  # [s] after the world exits, the bridge may drain its queue this long


def _viz_member(world: str, ep: str, rrd: Path | None, spawn: bool) -> Member:
    """``vtpc-viz`` on the world's endpoint; ``start`` waits for its ready line, which it
    prints once the world has answered its scenario query (so it is connected and
    subscribed), and fails if it or the world exits first."""
    from vtpc.tools.viz.bridge import READY

    args = ["vtpc-viz", "--world", world, "--connect", ep]
    if rrd is not None:
        args += ["--save", str(rrd.resolve())]
    if spawn:
        args += ["--spawn"]
    return Member("viz", tuple(args), ready=READY, ready_s=VIZ_READY_S)


def finish_text(metrics: dict[str, Any]) -> str:
    """The finish reason and, if any robot collided, how many collisions and how many at
    fault: "all_done", "all_done, 2 collisions (1 at fault)"."""
    events = metrics.get("collision_events", [])
    n = len(events)
    if not n:
        return str(metrics["finish_reason"])
    fault = sum(1 for e in events if e["at_fault"])
    return f"{metrics['finish_reason']}, {n} collision{'s' if n != 1 else ''} ({fault} at fault)"


def _collided(events: list[dict[str, Any]]) -> str:
    """A robot's collisions as a table cell: "robot 2, at fault", "static, hit", "-"."""
    if not events:
        return "-"
    return "; ".join(f"{e['other']}, {'at fault' if e['at_fault'] else 'hit'}" for e in events)


LEGEND = (
    "reached: within the goal tolerance; path: driven length; CT / PT: planner + controller "
    "time, sum and mean per pulse (Table III), PT p50 / p99 its percentiles; goal: time to "
    "goal; clear: smallest gap to anything; coll: collisions; miss: ticks without a command; "
    "collided: the other party and whether this robot was driving into it (at fault) or was "
    "hit (hit)"
)


def table(metrics: dict[str, Any]) -> str:
    head = (
        f"{'robot':>5} {'planner':>7} {'reached':>7} {'path[m]':>8} {'CT[s]':>7} {'PT[ms]':>7} "
        f"{'PT p50':>7} {'PT p99':>7} {'goal[s]':>8} {'clear[m]':>8} {'coll':>4} {'miss':>4} "
        f"collided"
    )
    lines = [head, "-" * len(head)]
    by_robot: dict[int, list[dict[str, Any]]] = {}
    for e in metrics.get("collision_events", []):
        by_robot.setdefault(e["robot"], []).append(e)
    for r in metrics["robots"]:
        ttg = r["time_to_goal_s"]
        clear = r["min_clearance_m"]
        lines.append(
            f"{r['id']:>5} {r['planner']:>7} {'yes' if r['reached'] else 'NO':>7} "
            f"{r['path_length_m']:>8.3f} {r['computational_time_s']:>7.4f} "
            f"{r['pulse_time_ms']:>7.4f} {r['pulse_time_p50_ms']:>7.4f} "
            f"{r['pulse_time_p99_ms']:>7.4f} "
            f"{(f'{ttg:.2f}' if ttg is not None else '-'):>8} "
            f"{(f'{clear:.3f}' if clear is not None else '-'):>8} "
            f"{r['collisions']:>4} {r['missed_ticks']:>4} {_collided(by_robot.get(r['id'], []))}"
        )
    lat = metrics["loop_latency_ms"]
    lines += textwrap.wrap(LEGEND, 100, initial_indent="legend: ", subsequent_indent="  ")
    lines.append(
        f"{metrics['scenario']}: {metrics['ticks']} ticks, {metrics['sim_time_s']:.2f} s sim in "
        f"{metrics['wall_time_s']:.2f} s wall ({finish_text(metrics)}); "
        f"loop latency scan->cmd p50 {lat['p50']:.3f} ms, p99 {lat['p99']:.3f} ms"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="vtpc-run", description=__doc__)
    p.add_argument("scenario", nargs="?", help="built-in name or TOML file")
    p.add_argument("--out", type=Path, help="run folder (default runs/NAME-YYYYmmdd-HHMMSS)")
    p.add_argument("--planner", help="planner for every robot (default: the scenario's)")
    p.add_argument("--world", default="default")
    p.add_argument(
        "--hosts-per-process",
        type=int,
        default=1,
        metavar="K",
        help="robots hosted per agent process (default 1: one process per robot)",
    )
    p.add_argument("--timeout", type=float, help="wall-clock limit for the run [s]")
    p.add_argument("--viz", action="store_true", help="watch the run in a Rerun viewer")
    p.add_argument("--rrd", type=Path, metavar="FILE", help="save a Rerun recording of the run")
    p.add_argument(
        "--fleet-key-file",
        type=Path,
        metavar="PATH",
        help="pre-shared fleet key (mode 0600) for the world and every agent",
    )
    p.add_argument(
        "--manifest",
        type=Path,
        metavar="FILE",
        help="a multi-host launch manifest (deployments/fleet.toml): print every "
        "host's commands, or run --host H's share here",
    )
    p.add_argument("--host", metavar="NAME", help="with --manifest: the host to run")
    p.add_argument("--print", action="store_true", help="with --manifest: only print")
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
        keys.check_world(args.world)
        sc = load(args.scenario)
    except (ScenarioError, keys.InvalidName) as e:
        print(f"vtpc-run: {e}", file=sys.stderr)
        return 2
    if args.hosts_per_process < 1:
        print("vtpc-run: --hosts-per-process must be >= 1", file=sys.stderr)
        return 2
    if args.fleet_key_file is not None:
        from vtpc.protocol.auth import FleetKey

        try:
            FleetKey.from_file(args.fleet_key_file)  # one line here, not one per process
        except ValueError as e:
            print(f"vtpc-run: {e}", file=sys.stderr)
            return 2
    out = args.out or Path("runs") / f"{sc.name}-{datetime.now():%Y%m%d-%H%M%S}"
    stop = stop_on_signals()
    try:
        metrics = run_scenario(
            args.scenario,
            out,
            planner=args.planner,
            world=args.world,
            timeout=args.timeout,
            hosts_per_process=args.hosts_per_process,
            stop=stop,
            rrd=args.rrd,
            viz=args.viz,
            fleet_key_file=args.fleet_key_file,
        )
    except (RuntimeError, ScenarioError, FileNotFoundError) as e:
        print(f"vtpc-run: {e}", file=sys.stderr)
        return 1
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
        return 130
    ok = all(r["reached"] and r["collisions"] == 0 for r in metrics["robots"])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
