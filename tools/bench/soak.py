"""``vtpc-bench soak --minutes M``: repeated runs while agents are killed and restarted.

Each run is one ``vtpc-world`` and one ``vtpc-agent`` process per robot (the real entry
points, in their own sessions). While it runs, a seeded schedule SIGKILLs a random agent
and starts a new one for the same id a moment later. Reported: runs completed, goals
reached, restarts, each process's RSS shortly after start and at its end (growth would
show as end >> start), and processes left behind after each run (must be zero).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import random
import signal
import time
from pathlib import Path
from typing import Any

import psutil  # type: ignore[import-untyped]  # psutil ships no type stubs

from vtpc.tools.launch.procs import Proc, free_port, script
from vtpc.world.scenario import load


def _rss_mb(pid: int) -> float:
    try:
        return float(psutil.Process(pid).memory_info().rss) / 2**20
    except psutil.Error:
        return 0.0


def soak_run(scenario: str, out: Path, rng: random.Random, kill_every: float) -> dict[str, Any]:
    sc = load(scenario)
    out.mkdir(parents=True, exist_ok=True)
    ep = f"tcp/127.0.0.1:{free_port()}"
    procs: list[Proc] = []
    rss: dict[str, list[float]] = {}
    restarts = 0

    def agent(rid: int, n: int) -> Proc:
        pr = Proc(
            f"agent-{rid}-{n}",
            [script("vtpc-agent"), "--id", str(rid), "--connect", ep, "--world-timeout", "15"],
            out / f"agent-{rid}-{n}.log",
        )
        procs.append(pr)
        return pr

    world = Proc(
        "world",
        [
            script("vtpc-world"),
            "--scenario",
            scenario,
            "--listen",
            ep,
            "--record",
            str(out),
            "--agent-timeout",
            "30",
        ],
        out / "world.log",
    )
    procs.append(world)
    agents = {r.id: agent(r.id, 0) for r in sc.robots}
    t_start = time.monotonic()
    next_kill = t_start + rng.uniform(0.5, 1.5) * kill_every
    born: dict[str, float] = {}
    try:
        while world.poll() is None and time.monotonic() - t_start < 300:
            now = time.monotonic()
            if now >= next_kill and (out / "trajectory.jsonl").exists():  # once under way
                rid = rng.choice(list(agents))
                agents[rid].signal(signal.SIGKILL)
                agents[rid].wait(5)
                time.sleep(rng.uniform(0.05, 0.3))
                restarts += 1
                agents[rid] = agent(rid, restarts)
                next_kill = now + rng.uniform(0.5, 1.5) * kill_every
            for pr in procs:
                born.setdefault(pr.name, now)
                # sampled once imports and the session are done (1.5 s after start)
                if pr.poll() is None and now - born[pr.name] > 1.5:
                    r = _rss_mb(pr.pid)
                    if r:
                        rss.setdefault(pr.name, []).append(r)
            time.sleep(0.05)
        world.wait(30)
        for pr in agents.values():
            with contextlib.suppress(Exception):
                pr.wait(10)
    finally:
        pids = [pr.pid for pr in procs]
        for pr in procs:
            pr.stop()
    left = [p for p in pids if psutil.pid_exists(p) and psutil.Process(p).status() != "zombie"]
    m = json.loads((out / "metrics.json").read_text()) if (out / "metrics.json").exists() else {}
    return {
        "completed": world.poll() == 0 and bool(m),
        "reached": sum(1 for r in m.get("robots", []) if r["reached"]),
        "robots": len(sc.robots),
        "restarts": restarts,
        # (first sample, last sample) [MB]: growth within a process shows as last >> first
        "rss_world_mb": (rss.get("world", [0.0])[0], rss.get("world", [0.0])[-1]),
        "rss_agent_mb": max((v[0] for k, v in rss.items() if k.startswith("agent")), default=0.0),
        "rss_agent_peak_mb": max(
            (v[-1] for k, v in rss.items() if k.startswith("agent")), default=0.0
        ),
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


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("soak", help="repeated runs while killing and restarting agents")
    p.add_argument("--minutes", type=float, default=5.0)
    p.add_argument("--scenario", default="fig13_crossing")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument(
        "--kill-every",
        type=float,
        default=1.5,
        metavar="S",
        help="mean seconds between agent kills (default 1.5)",
    )
    p.add_argument("--out", type=Path, default=Path("runs/soak"))
    p.set_defaults(func=cmd_soak)
