"""``vtpc-bench soak --minutes M``: repeated runs while agents are killed and restarted.

Each run is one ``vtpc-world`` and one ``vtpc-agent`` process per robot (the real entry
points, in their own sessions). While it runs, a seeded schedule SIGKILLs a random agent
and starts a new one for the same id a moment later. Reported: runs completed, goals
reached, restarts, each process's RSS shortly after start and at its end (growth would
show as end >> start), and processes left behind after each run (must be zero).
"""

from __future__ import annotations

import argparse
import json
import random
import signal
import time
from pathlib import Path
from typing import Any

import psutil  # type: ignore[import-untyped]  # psutil ships no type stubs

from vtpc.tools.bench.rss import RssSampler
from vtpc.tools.launch.fleet import Fleet, FleetSpec, Member, agent_name
from vtpc.tools.launch.manifest import members
from vtpc.tools.launch.procs import free_port
from vtpc.tools.launch.run import HOST, one_host
from vtpc.world.scenario import load

HELP = "repeated runs while killing and restarting agents"
KILL_AFTER = (0.5, 1.5)  # the gap to the next kill: this times --kill-every, uniform
RESTART_AFTER = (0.05, 0.3)  # [s] a killed agent's successor starts this long after, uniform
RUN_LIMIT = 300.0  # [s] wall time of one run at most
SETTLE = 1.5  # [s] a process's RSS is sampled once its imports and session are done


def soak_run(scenario: str, out: Path, rng: random.Random, kill_every: float) -> dict[str, Any]:
    """One run of ``scenario`` (a one-host launch, logs and record in ``out``) while a random
    agent is SIGKILLed every ``kill_every`` [s] or so and a new one started for its robot."""
    sc = load(scenario)
    out.mkdir(parents=True, exist_ok=True)
    man = one_host(
        scenario,
        out,
        [r.id for r in sc.robots],
        f"tcp/127.0.0.1:{free_port()}",
        agent_timeout=30.0,
        agent_args=["--world-timeout", "15"],
    )
    cast = members(man, HOST)
    agent_argv = {int(m.argv[m.argv.index("--id") + 1]): m.argv for m in cast[1:]}
    rss = RssSampler(settle=SETTLE)
    restarts = 0
    with Fleet(FleetSpec(out, tuple(cast))) as fleet:
        fleet.start()
        agents = {rid: fleet[agent_name([rid])] for rid in agent_argv}
        next_kill = time.monotonic() + rng.uniform(*KILL_AFTER) * kill_every

        def faults() -> None:
            nonlocal next_kill, restarts
            now = time.monotonic()
            if now >= next_kill and (out / "trajectory.jsonl").exists():  # once under way
                rid = rng.choice(list(agents))
                agents[rid].signal(signal.SIGKILL)
                agents[rid].wait(5)
                time.sleep(rng.uniform(*RESTART_AFTER))  # the fault's schedule, not a sync
                restarts += 1
                agents[rid] = fleet.launch(Member(f"agent-{rid}-{restarts}", agent_argv[rid]))
                next_kill = now + rng.uniform(*KILL_AFTER) * kill_every
            rss.sample(fleet.procs)

        fleet.wait(RUN_LIMIT, on_poll=faults)
        world = fleet["world"]
        world.wait(30)
        fleet.drain("agent", 10.0)
    pids = [pr.pid for pr in fleet.procs]
    left = [p for p in pids if psutil.pid_exists(p) and psutil.Process(p).status() != "zombie"]
    m = json.loads((out / "metrics.json").read_text()) if (out / "metrics.json").exists() else {}
    agent_series = [k for k in rss.names() if k.startswith("agent")]
    return {
        "completed": world.poll() == 0 and bool(m),
        "reached": sum(1 for r in m.get("robots", []) if r["reached"]),
        "robots": len(sc.robots),
        "restarts": restarts,
        # (first sample, last sample) [MB]: growth within a process shows as last >> first
        "rss_world_mb": (rss.first("world"), rss.last("world")),
        "rss_agent_mb": max((rss.first(k) for k in agent_series), default=0.0),
        "rss_agent_peak_mb": max((rss.last(k) for k in agent_series), default=0.0),
        "left_behind": left,
    }


def cmd_soak(args: argparse.Namespace) -> int:
    rng = random.Random(args.seed)
    out: Path = args.out
    deadline = time.monotonic() + 60 * args.minutes
    rows = []
    k = 0
    while time.monotonic() < deadline or k == 0:
        rows.append(soak_run(args.scenario, out / f"run{k:03d}", rng, args.kill_every))
        k += 1
    total_left = sum(len(r["left_behind"]) for r in rows)
    print(
        f"{'run':>4} {'done':>5} {'reached':>8} {'restarts':>8} {'world MB start/end':>20} "
        f"{'agent MB start/end':>20} {'left':>4}"
    )
    for i, r in enumerate(rows):
        w0, w1 = r["rss_world_mb"]
        print(
            f"{i:>4} {'yes' if r['completed'] else 'NO':>5} {r['reached']:>4}/{r['robots']:<3} "
            f"{r['restarts']:>8} {w0:>9.1f}/{w1:<10.1f} "
            f"{r['rss_agent_mb']:>9.1f}/{r['rss_agent_peak_mb']:<10.1f} "
            f"{len(r['left_behind']):>4}"
        )
    summary = {
        "runs": len(rows),
        "completed": sum(r["completed"] for r in rows),
        "goals_reached": sum(r["reached"] for r in rows),
        "goals": sum(r["robots"] for r in rows),
        "restarts": sum(r["restarts"] for r in rows),
        "left_behind": total_left,
        "world_rss_first_last_mb": [rows[0]["rss_world_mb"][1], rows[-1]["rss_world_mb"][1]],
        "agent_rss_first_last_mb": [rows[0]["rss_agent_peak_mb"], rows[-1]["rss_agent_peak_mb"]],
    }
    print(json.dumps(summary))
    out.mkdir(parents=True, exist_ok=True)
    (out / "soak.json").write_text(json.dumps({"summary": summary, "runs": rows}, indent=1))
    ok = summary["completed"] == summary["runs"] and total_left == 0
    return 0 if ok else 1


def configure(p: argparse.ArgumentParser) -> None:
    """The arguments of ``vtpc-bench soak``."""
    p.add_argument(
        "--minutes", type=float, default=5.0, metavar="M", help="how long to go on [min]"
    )
    p.add_argument("--scenario", default="fig13_crossing", help="built-in name or TOML file")
    p.add_argument("--seed", type=int, default=1, help="seed of the kill schedule")
    p.add_argument(
        "--kill-every",
        type=float,
        default=1.5,
        metavar="S",
        help="mean seconds between agent kills (default 1.5)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("runs/soak"),
        metavar="DIR",
        help="one run folder per run, and soak.json",
    )
