"""The batch runs of ``vtpc-bench suite`` and ``sweep``: one job per (scenario, planner), each
run whole by one worker (``launch.inproc``: world and planners in lockstep without Zenoh, so
the same trajectories as a distributed run), the longest first, on a local process pool or,
given a scheduler address, on a Dask cluster (``dask_jobs``). Progress: ``progress``."""

from __future__ import annotations

import multiprocessing
import signal
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from vtpc.tools.bench.progress import Progress
from vtpc.world import families
from vtpc.world.scenario import loads

Result = dict[str, Any]  # inproc.run's, or {"error": ..., "robots": [], "n": N}
OnResult = Callable[[int, Result], None]  # (index into the jobs, its result), as each ends


@dataclass(frozen=True)
class Job:
    family: str  # the suite's family; the sweep's scenario argument
    seed: int
    name: str
    planner: str  # "" = each robot's own (the scenario's)
    text: str  # the scenario's TOML: exactly what runs
    cost: float  # robots x max_time: longest first keeps the pool busy to the end
    note: str = ""  # more words for the progress line (a sweep's settings)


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


def run_job(job: Job, stop: threading.Event | None = None) -> Result:
    """One in-process run; a planner that raises gives ``{"error": ...}``, never a crash."""
    from vtpc.tools.launch import inproc

    sc = loads(job.text, job.name)
    try:
        return inproc.run(sc, job.planner, stop)
    except Exception as e:  # a planner's bug is this run's result, not the suite's end
        return {"error": f"{type(e).__name__}: {e}", "robots": [], "n": len(sc.robots)}


def outcome(res: Result) -> str:
    """A run's result in a few words, for the progress line."""
    if "error" in res:
        return f"ERROR {res['error']}"
    robots = res["robots"]
    return (
        f"{sum(r['reached'] for r in robots)}/{len(robots)} reached, "
        f"{sum(r['collisions'] for r in robots)} collided "
        f"({sum(r['collisions_at_fault'] for r in robots)} at fault), {res['wall_s']:.1f} s"
    )


def _work(item: tuple[int, Job]) -> tuple[int, Result]:
    return item[0], run_job(item[1])


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent, which ends the pool."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_all(
    jobs: Sequence[Job],
    n_workers: int,
    stop: threading.Event,
    *,
    label: str = "suite",
    skipped: int = 0,
    total: int | None = None,
    on_result: OnResult | None = None,
    scheduler: str | None = None,
) -> tuple[list[Result | None], bool]:
    """Every job's result (None where it never ran) and whether all of them ran. Each
    result goes to ``on_result`` as it arrives (a sweep journals it there); progress
    (``LABEL: done/total``; ``skipped`` runs done before, of ``total``, by default all of
    them and these) on stderr. ``scheduler``
    (``tcp://HOST:8786``): on that Dask cluster instead of ``n_workers`` local processes."""
    results: list[Result | None] = [None] * len(jobs)
    if not jobs:
        return results, True
    order = sorted(range(len(jobs)), key=lambda i: -jobs[i].cost)
    with Progress(label, total or skipped + len(jobs), initial=skipped) as bar:

        def done(i: int, res: Result) -> None:
            results[i] = res
            j = jobs[i]
            bar.advance(" ".join(w for w in (j.name, j.note, j.planner) if w) + ": " + outcome(res))
            if on_result is not None:
                on_result(i, res)

        if scheduler is not None:
            from vtpc.tools.bench import dask_jobs

            complete = dask_jobs.run_all(scheduler, jobs, order, stop, done)
        elif n_workers <= 1:
            complete = _serial(jobs, order, stop, done)
        else:
            complete = _pool(jobs, order, n_workers, stop, done)
    return results, complete


def _serial(
    jobs: Sequence[Job], order: Sequence[int], stop: threading.Event, done: OnResult
) -> bool:
    for i in order:
        if stop.is_set():
            return False
        res = run_job(jobs[i], stop)
        if stop.is_set():  # cut short: not this run's result
            return False
        done(i, res)
    return True


def _pool(
    jobs: Sequence[Job], order: Sequence[int], n_workers: int, stop: threading.Event, done: OnResult
) -> bool:
    ctx = multiprocessing.get_context("spawn")  # nothing inherited from this process's state
    with ctx.Pool(min(n_workers, len(jobs)), initializer=_ignore_sigint) as pool:
        it = pool.imap_unordered(_work, [(i, jobs[i]) for i in order])
        for _ in order:
            while True:
                try:
                    i, res = it.next(timeout=0.5)
                    break
                except multiprocessing.TimeoutError:
                    if stop.is_set():
                        pool.terminate()
                        return False
            done(i, res)
    return True
