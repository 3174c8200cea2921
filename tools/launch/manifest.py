"""Launch manifests: which host runs the world, which runs which agents, the endpoints.

A manifest (TOML, ``deployments/fleet.toml`` is the example) is decoded into the Structs
below with ``forbid_unknown_fields`` — a typo fails loudly, naming the field. ``commands``
turns it into the exact argv every host runs, ``members`` into a host's ``fleet.Member``s;
``main_manifest`` prints them (``--print``) or runs one host's share on this machine
(``--host NAME``, through ``fleet.Fleet``) and waits for it. ``vtpc-run SCENARIO`` builds a
one-host manifest in memory (``run.one_host``) and runs it through the same ``members``::

    vtpc-run --manifest deployments/fleet.toml                  # every host's commands
    vtpc-run --manifest deployments/fleet.toml --host robot-a   # run robot-a's share here
    vtpc-run --manifest deployments/fleet.toml --host robot-a --print   # just print it

Paths in a manifest (Zenoh configs, the record folder, a scenario file) are used as
written, on the host that runs the command; relative ones are relative to the directory
the command is started in.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import threading
import tomllib
from datetime import datetime
from pathlib import Path
from typing import Literal

import msgspec

from vtpc.protocol import keys
from vtpc.protocol.cli import exit_code
from vtpc.protocol.ids import format_ids, parse_ids
from vtpc.protocol.zenoh_cfg import stop_on_signals
from vtpc.tools.launch import router
from vtpc.tools.launch.fleet import Fleet, FleetSpec, Member, NotReady, agent_name
from vtpc.tools.launch.procs import Proc
from vtpc.world.scenario import path_first

Mode = Literal["router", "peer", "client"]


class ManifestError(ValueError):
    """A manifest that cannot be used; the message names the file and the field."""


class WorldSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    host: str
    scenario: str  # built-in name or a TOML path on the world host
    # the world host's Zenoh mode (router: agents connect to it); None (only in a manifest
    # built in memory: TOML has no null) writes no --mode, so vtpc-world's own default holds
    mode: Mode | None = "router"
    config: str | None = None  # --zenoh-config on the world host
    listen: list[str] = []
    connect: list[str] = []
    clock: Literal["lockstep", "realtime"] = "lockstep"
    rate: float | None = None  # [Hz] realtime
    watchdog: float | None = None  # [s] realtime
    step_timeout: float | None = None  # [s] lockstep
    agent_timeout: float | None = None  # [s]
    record: str | None = None  # run folder on the world host
    args: list[str] = []  # any further vtpc-world flags, verbatim


class RouterSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    host: str
    config: str | None = None  # --config on that host
    listen: list[str] = []
    connect: list[str] = []
    args: list[str] = []


class AgentSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    host: str
    ids: str  # "3", "0-3", "0,3,5": one process hosting these robots
    mode: Mode | None = "client"  # None: no --mode (see WorldSpec.mode)
    config: str | None = None
    connect: list[str] = []
    planner: str | None = None
    args: list[str] = []


class Manifest(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    world: WorldSpec
    agents: list[AgentSpec]
    world_name: str = "default"  # --world on every process
    routers: list[RouterSpec] = []


def loads(text: str, filename: str = "<string>") -> Manifest:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ManifestError(f"{filename}: not valid TOML: {e}") from None
    try:
        man = msgspec.convert(raw, Manifest, strict=True)
    except msgspec.ValidationError as e:
        raise ManifestError(f"{filename}: {path_first(str(e))}") from None
    problems = _check(man)
    if problems:
        raise ManifestError("\n".join(f"{filename}: {p}" for p in problems))
    return man


def load(path: str | Path) -> Manifest:
    p = Path(path)
    try:
        text = p.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ManifestError(f"{p}: cannot read: {e}") from None
    return loads(text, str(p))


def robot_ids(man: Manifest) -> dict[int, int]:
    """robot id -> index of the ``agents`` entry that hosts it (the manifest is valid)."""
    return {rid: k for k, a in enumerate(man.agents) for rid in parse_ids(a.ids)}


def _check(man: Manifest) -> list[str]:
    out: list[str] = []
    try:
        keys.check_world(man.world_name)
    except ValueError as e:
        out.append(f"$.world_name: {e}")
    hosts = [("$.world", man.world.host)]
    hosts += [(f"$.routers[{k}]", r.host) for k, r in enumerate(man.routers)]
    hosts += [(f"$.agents[{k}]", a.host) for k, a in enumerate(man.agents)]
    out += [f"{where}.host: a host name is required" for where, h in hosts if not h.strip()]
    seen: dict[int, int] = {}
    for k, a in enumerate(man.agents):
        try:
            ids = parse_ids(a.ids)
        except ValueError as e:
            out.append(f"$.agents[{k}].ids: {e}")
            continue
        for rid in ids:
            if rid in seen:
                out.append(
                    f"$.agents[{k}].ids: robot {rid} is already hosted by "
                    f"$.agents[{seen[rid]}] (host {man.agents[seen[rid]].host})"
                )
            seen[rid] = k
        if not a.connect and a.config is None:
            out.append(
                f"$.agents[{k}]: give `connect` (the world's router) or a `config` that has it"
            )
    if not man.agents:
        out.append("$.agents: no agents")
    return out


def _flags(flag: str, values: list[str]) -> list[str]:
    return [x for v in values for x in (flag, v)]


def _opt(flag: str, value: object) -> list[str]:
    return [] if value is None else [flag, str(value)]


def commands(man: Manifest) -> dict[str, list[list[str]]]:
    """Each host's commands, in the order to start them (routers, world, agents); hosts in
    the order they first appear (the world's, the routers', the agents')."""
    out: dict[str, list[list[str]]] = {man.world.host: []}
    name = ["--world", man.world_name]
    for r in man.routers:
        out.setdefault(r.host, []).append(
            [
                "vtpc-router",
                *_opt("--config", r.config),
                *_flags("--listen", r.listen),
                *_flags("--connect", r.connect),
                *r.args,
            ]
        )
    w = man.world
    out[w.host].append(
        [
            "vtpc-world",
            "--scenario",
            w.scenario,
            *name,
            "--clock",
            w.clock,
            *_opt("--rate", w.rate),
            *_opt("--watchdog", w.watchdog),
            *_opt("--step-timeout", w.step_timeout),
            *_opt("--agent-timeout", w.agent_timeout),
            # --mode is written whenever a manifest file gives one (it always does, by its
            # default): a config file's mode does not override the flag default
            *_opt("--mode", w.mode),
            *_opt("--zenoh-config", w.config),
            *_flags("--listen", w.listen),
            *_flags("--connect", w.connect),
            *_opt("--record", w.record),
            *w.args,
        ]
    )
    for a in man.agents:
        out.setdefault(a.host, []).append(
            [
                "vtpc-agent",
                "--id",
                a.ids,
                *name,
                *_opt("--mode", a.mode),
                *_opt("--zenoh-config", a.config),
                *_flags("--connect", a.connect),
                *_opt("--planner", a.planner),
                *a.args,
            ]
        )
    # the routers of a host start first, then its world, then its agents
    order = {"vtpc-router": 0, "vtpc-world": 1, "vtpc-agent": 2}
    return {h: sorted(cmds, key=lambda c: order[c[0]]) for h, cmds in out.items() if cmds}


def check_scenario(man: Manifest) -> str | None:
    """If the world's scenario can be read here: an error naming robots with no agent
    host, or agents for robots the scenario does not have. None when it all matches or
    the scenario is only on the world host."""
    from vtpc.world import scenario

    try:
        sc = scenario.load(man.world.scenario)
    except scenario.ScenarioError:
        return None
    have = {r.id for r in sc.robots}
    hosted = set(robot_ids(man))
    problems = []
    if have - hosted:
        problems.append(f"robots {format_ids(have - hosted)} of {sc.name} have no agent host")
    if hosted - have:
        problems.append(
            f"agents for robots {format_ids(hosted - have)} that {sc.name} does not have "
            f"(it has {format_ids(have)})"
        )
    return "; ".join(problems) or None


def members(man: Manifest, host: str) -> list[Member]:
    """``host``'s commands as fleet members, in the order to start them: routers named
    ``router``, ``router-2``, ... (each waited for until it logs that it is up), ``world``,
    and each agent process named for its robots (``fleet.agent_name``)."""
    out: list[Member] = []
    counts: dict[str, int] = {}
    for cmd in commands(man)[host]:
        role = cmd[0].removeprefix("vtpc-")
        n = counts[role] = counts.get(role, 0) + 1
        name = role if n == 1 else f"{role}-{n}"
        if role == "agent":
            name = agent_name(parse_ids(cmd[cmd.index("--id") + 1]))
        ready = router.READY if role == "router" else None
        out.append(Member(name, tuple(cmd), ready=ready))
    return out


def run_host(man: Manifest, host: str, out: Path, stop: threading.Event) -> int:
    """Run ``host``'s commands here, logs in ``out``; wait for them; an exit code.

    A host with the world waits for the world to finish (then gives its agents 10 s to
    exit); a host of agents waits for every agent; a host of routers only runs until
    SIGINT/SIGTERM. Every process started is stopped on return."""

    def echo(m: Member, pr: Proc) -> None:
        print(
            f"vtpc-run: {host}: {m.name} (pid {pr.pid}, log {pr.log}): {shlex.join(m.argv)}",
            flush=True,
        )

    with Fleet(FleetSpec(out, tuple(members(man, host))), on_start=echo) as fleet:
        try:
            fleet.start()
        except NotReady as e:
            print(f"vtpc-run: {host}: {e}", file=sys.stderr)
            return 1
        ended = fleet.wait(stop=stop, every=0.1, fail_fast=True)
        if ended == "stopped":  # a routers-only host's normal end is a signal
            return exit_code(stop) if fleet.leads() else 0
        if ended == "failed":  # a router or agent of this host gave up: stop the rest now
            assert fleet.failed is not None
            print(f"vtpc-run: {host}: {fleet.explain(fleet.failed)}", file=sys.stderr)
            return 1
        for p in fleet.drain("agent", 10.0):
            print(f"vtpc-run: {host}: {p.name} still running; stopping it", file=sys.stderr)
        code = fleet.end(0.0)
        for p in fleet.leads():
            if p.poll() not in (None, 0):  # the world (or an agent) failed: say why, here
                print(f"vtpc-run: {host}: {fleet.explain(p)}", file=sys.stderr)
        return code


def main_manifest(
    path: str | Path, host: str | None = None, run: bool = False, out: Path | None = None
) -> int:
    """``vtpc-run --manifest FILE [--host H] [--print]``: print every host's commands (or
    H's), or with ``run`` start H's share here and wait. Exit codes: 0 done, 1 a process
    failed (its last log lines are printed), 2 a bad manifest or host, 130 / 143 interrupted by
    SIGINT / SIGTERM."""
    try:
        man = load(path)
    except ManifestError as e:
        print(f"vtpc-run: {e}", file=sys.stderr)
        return 2
    problem = check_scenario(man)
    if problem:
        print(f"vtpc-run: {path}: {problem}", file=sys.stderr)
        return 2
    cmds = commands(man)
    if host is not None and host not in cmds:
        print(f"vtpc-run: {path}: no host {host!r}; it has {', '.join(cmds)}", file=sys.stderr)
        return 2
    if not run:
        for h, hcmds in cmds.items():
            if host is None or h == host:
                print(f"# {h}")
                for c in hcmds:
                    print(shlex.join(c))
        return 0
    if host is None:
        print(
            f"vtpc-run: {path}: --host NAME says which host's commands to run here; "
            f"it has {', '.join(cmds)}",
            file=sys.stderr,
        )
        return 2
    stop = stop_on_signals()
    folder = out or Path("runs") / f"{Path(path).stem}-{host}-{datetime.now():%Y%m%d-%H%M%S}"
    try:
        return run_host(man, host, folder, stop)
    except FileNotFoundError as e:
        print(f"vtpc-run: {e}", file=sys.stderr)
        return 1


def main(argv: list[str] | None = None) -> int:
    """``python -m vtpc.tools.launch.manifest FILE [--host H] [--print] [--out DIR]`` (what
    ``vtpc-run --manifest`` calls)."""
    p = argparse.ArgumentParser(prog="vtpc-manifest", description=__doc__.split("\n\n")[0])
    p.add_argument("manifest", type=Path)
    p.add_argument("--host", help="the host whose commands to print or run here")
    p.add_argument("--print", action="store_true", help="print the commands, run nothing")
    p.add_argument("--out", type=Path, help="folder for the processes' logs")
    args = p.parse_args(argv)
    run = args.host is not None and not args.print
    return main_manifest(args.manifest, host=args.host, run=run, out=args.out)


if __name__ == "__main__":
    sys.exit(main())
