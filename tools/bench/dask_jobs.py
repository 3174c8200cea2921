"""The batch runs on a Dask cluster (``vtpc-bench sweep --scheduler tcp://HOST:8786``, the
``distributed`` extra): each job is one Dask task calling ``suite_jobs.run_job`` on a worker,
the longest first (Dask runs higher priorities first), so the cluster's own scheduler is the
job queue. Every worker needs vtpc installed (the same version: the scenario travels as
TOML, the planner by name).

Imported only when a scheduler is given: ``dask`` is an optional dependency.
"""

from __future__ import annotations

import threading
import uuid
from collections.abc import Sequence

from vtpc.tools.bench.suite_jobs import Job, OnResult, Result, run_job

POLL_S = 0.5  # [s] how often an idle wait looks at the stop event
CONNECT_S = 10  # [s] to reach the scheduler before giving up


class SchedulerError(RuntimeError):
    """The cluster cannot be used: distributed is not installed, or no scheduler answers."""


def run_all(
    address: str,
    jobs: Sequence[Job],
    order: Sequence[int],
    stop: threading.Event,
    done: OnResult,
) -> bool:
    """Submit ``jobs`` (``order``: first = highest priority) to the scheduler at ``address``
    and hand each result to ``done`` as it ends; False if ``stop`` cut it short (the rest
    are cancelled). A task that fails on its worker (a worker killed, say) is that run's
    ``{"error": ...}``. SchedulerError if the cluster cannot be reached."""
    try:
        from distributed import Client, wait
    except ImportError:
        raise SchedulerError(
            "--scheduler needs the distributed extra: pip install 'vtpc[distributed]'"
        ) from None
    try:
        client = Client(address, timeout=f"{CONNECT_S}s")
    except (OSError, TimeoutError) as e:
        raise SchedulerError(f"no Dask scheduler answers at {address}: {e}") from None
    tag = uuid.uuid4().hex[:8]  # keys unique to this call on a shared cluster
    with client:
        futures = {
            client.submit(
                run_job,
                jobs[i],
                key=f"vtpc-{tag}-{i}-{jobs[i].name}",
                priority=len(order) - rank,
                pure=False,
            ): i
            for rank, i in enumerate(order)
        }
        pending = set(futures)
        while pending:
            if stop.is_set():
                client.cancel(list(pending))
                return False
            try:
                finished = wait(list(pending), timeout=POLL_S, return_when="FIRST_COMPLETED").done
            except TimeoutError:
                continue
            for fut in finished:
                pending.discard(fut)
                try:
                    res: Result = fut.result()
                except Exception as e:  # the task's failure is this run's result
                    res = {"error": f"{type(e).__name__}: {e}", "robots": [], "n": 0}
                done(futures[fut], res)
    return True
