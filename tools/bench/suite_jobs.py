"""The runs of ``vtpc-bench suite``: one job per (family, seed, planner), each run whole in
one worker of a process pool (``launch.inproc``: world and planners in lockstep without
Zenoh, so the same trajectories as a distributed run), the longest first."""

from __future__ import annotations

import multiprocessing
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from vtpc.world import families
from vtpc.world.scenario import loads


@dataclass(frozen=True)
class Job:
    family: str
    seed: int
    name: str
    planner: str
    text: str  # the scenario's TOML
    cost: float  # robots x max_time: longest first keeps the pool busy to the end


def make_jobs(fams: Sequence[str], seeds: Sequence[int], planner_names: Sequence[str]) -> list[Job]:
    """Every (family, seed, planner), in that order."""
    jobs = []
    for fam in fams:
        for seed in seeds:
            text = families.text(fam, seed)
            sc = loads(text, f"{fam} seed {seed}")
            for pl in planner_names:
                jobs.append(Job(fam, seed, sc.name, pl, text, len(sc.robots) * sc.max_time))
    return jobs


def run_job(job: Job, stop: threading.Event | None = None) -> dict[str, Any]:
    """One in-process run; a planner that raises gives ``{"error": ...}``, never a crash."""
    from vtpc.tools.launch import inproc

    sc = loads(job.text, job.name)
    try:
        return inproc.run(sc, job.planner, stop)
    except Exception as e:  # a planner's bug is this run's result, not the suite's end
        return {"error": f"{type(e).__name__}: {e}", "robots": [], "n": len(sc.robots)}


def _work(item: tuple[int, Job]) -> tuple[int, dict[str, Any]]:
    return item[0], run_job(item[1])


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent, which ends the pool."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_all(
    jobs: Sequence[Job], n_workers: int, stop: threading.Event
) -> tuple[list[dict[str, Any] | None], bool]:
    """Every job's result (None where it never ran) and whether all of them ran; progress
    (done/total) on stderr."""
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    order = sorted(range(len(jobs)), key=lambda i: -jobs[i].cost)
    t0 = time.monotonic()

    def report(i: int, res: dict[str, Any], done: int) -> None:
        results[i] = res
        j = jobs[i]
        robots = res["robots"]
        what = (
            f"ERROR {res['error']}"
            if "error" in res
            else f"{sum(r['reached'] for r in robots)}/{len(robots)} reached, "
            f"{sum(r['collisions'] for r in robots)} collided "
            f"({sum(r['collisions_at_fault'] for r in robots)} at fault), {res['wall_s']:.1f} s"
        )
        print(
            f"suite: {done}/{len(jobs)} {j.name} {j.planner}: {what} "
            f"[{time.monotonic() - t0:.0f} s]",
            file=sys.stderr,
            flush=True,
        )

    if n_workers <= 1:
        for done, i in enumerate(order, 1):
            if stop.is_set():
                return results, False
            report(i, run_job(jobs[i], stop), done)
        return results, not stop.is_set()
    ctx = multiprocessing.get_context("spawn")  # nothing inherited from this process's state
    with ctx.Pool(min(n_workers, len(jobs)), initializer=_ignore_sigint) as pool:
        it = pool.imap_unordered(_work, [(i, jobs[i]) for i in order])
        done = 0
        while done < len(jobs):
            try:
                i, res = it.next(timeout=0.5)
            except multiprocessing.TimeoutError:
                if stop.is_set():
                    pool.terminate()
                    return results, False
                continue
            done += 1
            report(i, res, done)
    return results, True
