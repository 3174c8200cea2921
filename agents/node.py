"""``vtpc-agent``: the Zenoh shell around one or more robots' planners.

``AgentCore`` is the node logic with no transport (scan in -> command and trace out), so
it can be tested with scripted inputs. ``run_agents`` wires cores to a Zenoh session:
callbacks only enqueue bytes; the main loop decodes, plans, publishes. An agent learns
everything from the world's ``srv/task/K`` queryable and from its own scans: it never
sees the scenario file, the state key, or another robot's keys.
"""

from __future__ import annotations

import logging
import queue
import secrets
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import zenoh

from agents import planners
from protocol import keys
from protocol import messages as m

log = logging.getLogger("vtpc.agent")

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_DUPLICATE = 0, 1, 2, 3


class AgentCore:
    """One robot's planning state. ``on_scan`` is the whole per-pulse pipeline."""

    def __init__(
        self, task: m.Task, planner: str | None = None, nonce: int = 0, trace: bool = True
    ) -> None:
        self.task = task
        self.planner = planners.make(planner or task.planner, task)
        self.n_sonars = len(task.sonar_poses)
        self.last_tick = -1
        self.nonce = nonce
        self._last: m.Command | None = None
        self.trace = trace  # build PlanTraces (off: --no-trace, no per-pulse conversions)

    def rebind(self, task: m.Task, nonce: int) -> None:
        """A new world session (a resumed world): its nonce and tick count, same planner."""
        self.task = task
        self.nonce = nonce
        self.last_tick = -1
        self._last = None

    def on_scan(
        self, scan: m.Scan, want_trace: bool = True
    ) -> tuple[m.Command, m.PlanTrace | None] | None:
        """Plan for one scan: its command and, if traces are on and `want_trace` (someone
        subscribes to them), its PlanTrace. None (and nothing sent) for a stale or malformed
        scan; a repeated scan gets the command it already got and no trace (the viewer has
        it)."""
        if scan.nonce != self.task.world_nonce:
            return None  # not from the world this agent was given its task by
        if scan.tick == self.last_tick and self._last is not None:
            return self._last, None  # the world re-sent it: our command was lost or late
        if scan.tick <= self.last_tick or len(scan.ranges) != self.n_sonars:
            return None
        if not m.finite(*scan.pose, *scan.ranges):
            return None
        self.last_tick = scan.tick
        t0 = time.perf_counter()
        pose = np.array(scan.pose, dtype=float)
        ranges = np.array(scan.ranges, dtype=float)
        vr, vl, res = self.planner.step(pose, ranges)
        compute_s = time.perf_counter() - t0
        wp = (float(res.waypoint[0]), float(res.waypoint[1]))
        cmd = m.Command(scan.tick, float(vr), float(vl), wp, compute_s, self.nonce)
        self._last = cmd
        if not (self.trace and want_trace):
            return cmd, None
        trace = m.PlanTrace(
            tick=scan.tick,
            t=scan.t,
            pose=scan.pose,
            goal=self.task.goal,
            waypoint=wp,
            points=[(float(x), float(y)) for x, y in res.points.tolist()],
            relevant=[bool(b) for b in res.relevant.tolist()],
            f_att=(float(res.f_att[0]), float(res.f_att[1])),
            f_rep=(float(res.f_rep[0]), float(res.f_rep[1])),
            f_total=(float(res.f_total[0]), float(res.f_total[1])),
            perception_radius=self.task.params.perception_radius,
            v_right=float(vr),
            v_left=float(vl),
            compute_s=compute_s,
            planner=self.planner.name,
        )
        return cmd, trace


@dataclass(frozen=True)
class AgentConfig:
    world: str = "default"
    planner: str | None = None
    world_timeout: float = 10.0  # [s] exit if the world's token stays away this long
    trace: bool = True


class AgentStartError(Exception):
    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


def _wait_world(inbox: queue.Queue[tuple[Any, ...]], stop: threading.Event, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not stop.is_set():
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        try:
            item = inbox.get(timeout=min(left, 0.1))
        except queue.Empty:
            continue
        if item[0] == "world" and item[1]:
            return True
    return False


def _fetch_task(
    session: zenoh.Session, world: str, rid: int, nonce: int, stop: threading.Event
) -> m.Task:
    """Ask the world for robot ``rid``'s task, binding ``nonce`` to it."""
    for _attempt in range(5):
        if stop.is_set():
            break
        for reply in session.get(keys.task(world, rid), payload=str(nonce).encode(), timeout=1.0):
            if reply.ok is not None:
                try:
                    return m.decode(reply.ok.payload.to_bytes(), m.Task)
                except m.BadMessage as e:
                    raise AgentStartError(
                        EXIT_ERROR, f"robot {rid}: bad task from world: {e}"
                    ) from None
            if reply.err is not None:
                text = reply.err.payload.to_bytes().decode(errors="replace")
                if text.startswith("no robot"):  # the world's answer, final
                    raise AgentStartError(EXIT_USAGE, f"robot {rid}: {text}")
                if text.startswith("already running"):
                    raise AgentStartError(EXIT_DUPLICATE, f"robot {rid}: {text}")
                log.warning("robot %d: task query failed (%s); retrying", rid, text)
    raise AgentStartError(
        EXIT_ERROR,
        f"robot {rid}: the world did not answer the task query (or access control denied it)",
    )


def _has_subscribers(pub: zenoh.Publisher) -> bool:
    """Whether anyone subscribes to ``pub`` now (zenoh-python 1.x returns a MatchingStatus
    whose ``matching`` says so; its type stub says bool)."""
    status: Any = pub.matching_status
    return bool(getattr(status, "matching", status))


def _already_running(session: zenoh.Session, world: str, rid: int) -> bool:
    return any(
        r.ok is not None
        for r in session.liveliness().get(keys.agent_token(world, rid), timeout=0.5)
    )


def run_agents(
    session: zenoh.Session, ids: Sequence[int], cfg: AgentConfig, stop: threading.Event
) -> int:
    """Host one agent per id on ``session`` until the world finishes. Returns an exit code."""
    w = cfg.world
    inbox: queue.Queue[tuple[Any, ...]] = queue.Queue()

    def on_world(s: zenoh.Sample) -> None:
        inbox.put(("world", s.kind == zenoh.SampleKind.PUT))

    def on_scan(s: zenoh.Sample) -> None:
        inbox.put(("scan", str(s.key_expr), s.payload.to_bytes()))

    def on_event(s: zenoh.Sample) -> None:
        inbox.put(("event", s.payload.to_bytes()))

    world_sub = session.liveliness().declare_subscriber(keys.world_token(w), on_world, history=True)
    if not _wait_world(inbox, stop, cfg.world_timeout):
        if stop.is_set():
            return EXIT_OK
        log.error("no world %r seen within %.1f s (--world-timeout)", w, cfg.world_timeout)
        return EXIT_ERROR

    cores: dict[int, AgentCore] = {}
    for rid in ids:
        if _already_running(session, w, rid):
            raise AgentStartError(
                EXIT_DUPLICATE, f"an agent for robot {rid} is already running in world {w!r}"
            )
        nonce = secrets.randbelow(2**m.NONCE_BITS - 1) + 1
        task = _fetch_task(session, w, rid, nonce, stop)
        try:
            cores[rid] = AgentCore(task, cfg.planner, nonce, cfg.trace)
        except ValueError as e:
            raise AgentStartError(EXIT_USAGE, str(e)) from None

    cmd_pubs = {
        rid: session.declare_publisher(
            keys.cmd(w, rid),
            congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.REAL_TIME,
            express=True,
        )
        for rid in ids
    }
    trace_pubs = {
        rid: session.declare_publisher(
            keys.trace(w, rid),
            priority=zenoh.Priority.DATA_LOW,
            congestion_control=zenoh.CongestionControl.DROP,
        )
        for rid in ids
    }
    subs = [session.declare_subscriber(keys.scan(w, rid), on_scan) for rid in ids]
    subs.append(session.declare_subscriber(keys.events(w), on_event))
    tokens = [session.liveliness().declare_token(keys.agent_token(w, rid)) for rid in ids]
    log.info(
        "agents %s up in world %r (planner %s)",
        ",".join(map(str, ids)),
        w,
        ",".join(sorted({c.planner.name for c in cores.values()})),
    )
    rejected: dict[str, int] = {}
    world_gone_at: float | None = None
    code = EXIT_OK
    try:
        while not stop.is_set():
            try:
                item = inbox.get(timeout=0.1)
            except queue.Empty:
                if (
                    world_gone_at is not None
                    and time.monotonic() - world_gone_at > cfg.world_timeout
                ):
                    log.error("world %r gone for more than %.1f s: exiting", w, cfg.world_timeout)
                    code = EXIT_ERROR
                    break
                continue
            kind = item[0]
            if kind == "scan":
                scan_rid = keys.robot_of(item[1])
                core = cores.get(scan_rid) if scan_rid is not None else None
                try:
                    scan: m.Scan = m.decode(item[2], m.Scan)
                except m.BadMessage as e:
                    if rejected.setdefault(e.kind, 0) == 0:
                        log.warning("dropped a scan: %s", e)
                    rejected[e.kind] += 1
                    continue
                if core is None:
                    continue
                # a trace is built and sent only while someone subscribes to it (a viewer):
                # at 256 robots, traces nobody reads were half of an agent's Zenoh puts;
                # with --no-trace the per-pulse matching query is skipped too
                trace_pub = trace_pubs[core.task.robot]
                out = core.on_scan(scan, core.trace and _has_subscribers(trace_pub))
                if out is None:
                    continue
                cmd_pubs[core.task.robot].put(m.encode(out[0]))
                if out[1] is not None:
                    trace_pub.put(m.encode(out[1]))
            elif kind == "event":
                try:
                    ev: m.Event = m.decode(item[1], m.Event)
                except m.BadMessage:
                    continue
                if isinstance(ev, m.Finished) and ev.nonce in {
                    c.task.world_nonce for c in cores.values()
                }:
                    log.info("world finished (%s) at t=%.2f s", ev.reason, ev.t)
                    break
            elif kind == "world":
                if item[1]:
                    if world_gone_at is not None:
                        # a restarted (resumed) world: new nonces, ticks from its checkpoint
                        log.info("world is back: fetching the tasks again")
                        for rid, core in list(cores.items()):
                            # the same nonce: after a cut longer than the lease the same
                            # world sees our token again and must not take us for a second
                            # agent; a resumed world has no binding and takes it anew
                            core.rebind(_fetch_task(session, w, rid, core.nonce, stop), core.nonce)
                    world_gone_at = None
                else:
                    log.warning("world token lost; waiting up to %.1f s", cfg.world_timeout)
                    world_gone_at = time.monotonic()
    finally:
        for t in tokens:
            t.undeclare()
        for s in subs:
            s.undeclare()
        world_sub.undeclare()
    return code
