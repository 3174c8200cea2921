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
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import msgspec
import numpy as np
import zenoh

from vtpc.agents import planners
from vtpc.protocol import auth, keys, qos
from vtpc.protocol import messages as m
from vtpc.protocol.ids import format_ids

log = logging.getLogger("vtpc.agent")

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_DUPLICATE = 0, 1, 2, 3
RETRY_S = 0.25  # [s] between task queries the world did not grant yet (reserved, held)


class AgentCore:
    """One robot's planning state. ``on_scan`` is the whole per-pulse pipeline.

    ``task.binding_key`` is the key in the clear (``_fetch_task`` unwraps it): every scan
    must carry the world's tag under it, and every command carries ours."""

    def __init__(
        self,
        task: m.Task,
        planner: str | None = None,
        trace: bool = True,
        world: str = "default",
    ) -> None:
        self.task = task
        self.world = world
        self.mac = auth.BindingMac(task.binding_key, world, task.robot)
        self.planner = planners.make(planner or task.planner, task)
        self.n_sonars = len(task.sonar_poses)
        self.last_tick = -1
        self._last: m.Command | None = None
        self.trace = trace  # build PlanTraces (off: --no-trace, no per-pulse conversions)
        self.bad_macs = 0  # scans dropped for a tag that did not verify

    def rebind(self, task: m.Task) -> None:
        """A new binding (a resumed world): its key and tick count, the same planner."""
        self.task = task
        self.mac = auth.BindingMac(task.binding_key, self.world, task.robot)
        self.last_tick = -1
        self._last = None

    def finished(self, ev: m.Finished) -> bool:
        """Whether ``ev`` is our world's: it carries a valid tag for our robot."""
        return self.mac.check_finished(ev, self.task.robot)

    def on_scan(
        self, scan: m.Scan, want_trace: bool = True
    ) -> tuple[m.Command, m.PlanTrace | None] | None:
        """Plan for one scan: its command and, if traces are on and `want_trace` (someone
        subscribes to them), its PlanTrace. None (and nothing sent) for a scan without the
        world's tag, a stale or a malformed one; a repeated scan gets the command it already
        got and no trace (the viewer has it)."""
        if not self.mac.check_scan(scan):
            self.bad_macs += 1
            return None  # not from the world that bound us: forged, or another binding's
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
        cmd = self.mac.sign_command(scan.tick, float(vr), float(vl), wp, compute_s)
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
    # [s] wait this long for the world (counted from the start, the session's opening
    # included), and exit when its token has been gone this long
    world_timeout: float = 30.0
    trace: bool = True
    fleet: auth.FleetKey | None = None  # authenticates the task exchange (--fleet-key-file)


class AgentStartError(Exception):
    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


def _wait_world(
    inbox: queue.Queue[tuple[Any, ...]], stop: threading.Event, deadline: float
) -> bool:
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


_FINAL = {"no_robot": EXIT_USAGE, "live": EXIT_DUPLICATE, "unauthenticated": EXIT_ERROR}


def _fetch_task(
    session: zenoh.Session,
    cfg: AgentConfig,
    rid: int,
    stop: threading.Event,
    deadline: float,
    holder: auth.BindingMac | None = None,
) -> m.Task:
    """Ask the world for robot ``rid``'s task until it grants one or ``deadline`` passes.
    Returns the Task with its binding key in the clear (``b""`` when the world answered the
    ``holder``'s proof: keep the key it has). A refusal is final for an unknown robot, a
    live binding (a second agent) or a missing fleet key; the others (reserved, held) are
    asked again. With a fleet key, a reply or refusal without the world's tag is ignored: a
    rogue queryable can delay the agent until its deadline, never bind or end it."""
    w, fleet = cfg.world, cfg.fleet
    key = keys.task(w, rid)
    note = ""  # the last answer that was not a grant, for the final error
    while not stop.is_set() and time.monotonic() < deadline:
        nonce = auth.new_nonce()
        proof = holder.proof(nonce) if holder is not None else b""
        tag = fleet.query_tag(w, rid, nonce, proof) if fleet is not None else b""
        query = m.encode(m.TaskQuery(nonce, proof, tag))
        left = deadline - time.monotonic()
        # to every queryable on the key, not Zenoh's "best matching" one (which may be a
        # rogue's alone), and every reply as it comes (consolidated by key, Zenoh would keep
        # one of the world's and a rogue's, once every queryable is done)
        replies = session.get(
            key,
            payload=query,
            timeout=max(0.05, min(1.0, left)),
            target=zenoh.QueryTarget.ALL,
            consolidation=zenoh.ConsolidationMode.NONE,
        )
        for reply in replies:
            sample = reply.ok if reply.ok is not None else reply.err
            if sample is None or len(sample.payload) > m.MAX_PAYLOAD:
                continue
            data = sample.payload.to_bytes()
            if reply.ok is not None:
                task, why = _granted(data, cfg, rid, nonce, holder)
                if task is not None:
                    return task
                note = why
                continue
            try:
                ref: m.TaskRefusal = m.decode(data, m.TaskRefusal)
            except m.BadMessage:
                note = f"an unreadable refusal ({data[:60]!r})"
                continue
            if fleet is not None and not auth.same(
                ref.auth, fleet.refusal_tag(w, rid, nonce, ref.code, ref.reason)
            ):
                note = f"a refusal without the fleet's tag, ignored: {ref.reason}"
                continue
            if ref.code in _FINAL:
                raise AgentStartError(_FINAL[ref.code], f"robot {rid}: {ref.reason}")
            note = ref.reason
            log.debug("robot %d: task query refused (%s); asking again", rid, ref.reason)
        stop.wait(RETRY_S)
    if not note:
        raise AgentStartError(
            EXIT_ERROR,
            f"robot {rid}: the world did not answer the task query within --world-timeout "
            f"{cfg.world_timeout:g} s (or access control denied it)",
        )
    raise AgentStartError(
        EXIT_ERROR, f"robot {rid}: no task granted within {cfg.world_timeout:g} s; last: {note}"
    )


def _granted(
    data: bytes, cfg: AgentConfig, rid: int, nonce: bytes, holder: auth.BindingMac | None
) -> tuple[m.Task | None, str]:
    """The Task in a task reply, its binding key unwrapped, or (None, why it was ignored)."""
    try:
        task: m.Task = m.decode(data, m.Task)
    except m.BadMessage as e:
        return None, f"an unreadable task ({e.kind})"
    if task.robot != rid:
        return None, f"a task for robot {task.robot}"
    bkey = task.binding_key
    if cfg.fleet is not None:
        if not auth.same(task.auth, cfg.fleet.reply_tag(cfg.world, rid, nonce, task)):
            return None, "a task without the fleet's tag (another world, or a rogue one)"
        if bkey:
            bkey = cfg.fleet.unwrap(cfg.world, rid, nonce, bkey)
    if not bkey and holder is None:
        return None, "a task without a binding key (a world of an older protocol?)"
    if bkey and len(bkey) < 16:
        return None, "a task with a short binding key"
    return msgspec.structs.replace(task, binding_key=bkey), ""


def _has_subscribers(pub: zenoh.Publisher) -> bool:
    """Whether anyone subscribes to ``pub`` now (zenoh-python 1.x returns a MatchingStatus
    whose ``matching`` says so; its type stub says bool)."""
    status: Any = pub.matching_status
    return bool(getattr(status, "matching", status))


def run_agents(
    session: zenoh.Session,
    ids: Sequence[int],
    cfg: AgentConfig,
    stop: threading.Event,
    started: float | None = None,
) -> int:
    """Host one agent per id on ``session`` until the world finishes. Returns an exit code.
    ``started`` (monotonic) is when the process began waiting for the world: the world
    timeout counts from then (the opening of a client session is part of the wait)."""
    w = cfg.world
    inbox: queue.Queue[tuple[Any, ...]] = queue.Queue()
    world_key = keys.world_token(w)
    deadline = (started if started is not None else time.monotonic()) + cfg.world_timeout

    def on_world(s: zenoh.Sample) -> None:
        if str(s.key_expr) == world_key:  # a wildcard token (@vtpc/**) matches, but is not it
            inbox.put(("world", s.kind == zenoh.SampleKind.PUT))

    def on_scan(s: zenoh.Sample) -> None:
        n = len(s.payload)  # before any copy: an oversized payload is never copied
        inbox.put(("scan", str(s.key_expr), s.payload.to_bytes() if n <= m.MAX_PAYLOAD else n))

    def on_event(s: zenoh.Sample) -> None:
        n = len(s.payload)
        inbox.put(("event", s.payload.to_bytes() if n <= m.MAX_PAYLOAD else n))

    # every declaration is held as long as the session lives (a token is undeclared when
    # dropped); closing the session (zenoh_cfg.close_session) undeclares them all
    held: list[Any] = [session.liveliness().declare_subscriber(world_key, on_world, history=True)]
    if not _wait_world(inbox, stop, deadline):
        if stop.is_set():
            return EXIT_OK
        log.error("no world %r seen within %.1f s (--world-timeout)", w, cfg.world_timeout)
        return EXIT_ERROR

    # The world's answer decides who is a duplicate, never a token count: tokens can be
    # forged, or be wildcards. A token (a fake world's) only brought us here; the task query
    # is retried until the deadline, so a fake world token makes nobody give up early.
    cores: dict[int, AgentCore] = {}
    for rid in ids:
        task = _fetch_task(session, cfg, rid, stop, deadline)
        try:
            cores[rid] = AgentCore(task, cfg.planner, cfg.trace, w)
        except ValueError as e:
            raise AgentStartError(EXIT_USAGE, str(e)) from None
    if stop.is_set():
        return EXIT_OK

    cmd_pubs = {rid: session.declare_publisher(keys.cmd(w, rid), **qos.CMD) for rid in ids}
    trace_pubs = {rid: session.declare_publisher(keys.trace(w, rid), **qos.TRACE) for rid in ids}
    # tokens first: the world learns of our crash from them
    held += [session.liveliness().declare_token(keys.agent_token(w, rid)) for rid in ids]
    held += [session.declare_subscriber(keys.scan(w, rid), on_scan) for rid in ids]
    held.append(session.declare_subscriber(keys.events(w), on_event))
    log.info(
        "agents %s up in world %r (planner %s)",
        format_ids(ids),
        w,
        ",".join(sorted({c.planner.name for c in cores.values()})),
    )
    rejected: dict[str, int] = {}

    def reject(kind: str, detail: str, what: str = "scan") -> None:
        """Count a dropped scan or event; log the first of each kind of each."""
        key = f"{what}:{kind}"
        if rejected.setdefault(key, 0) == 0:
            log.warning("dropped a message: %s (%s); further ones are only counted", kind, detail)
        rejected[key] += 1

    world_gone_at: float | None = None
    code = EXIT_OK
    while not stop.is_set():
        try:
            item = inbox.get(timeout=0.1)
        except queue.Empty:
            if world_gone_at is not None and time.monotonic() - world_gone_at > cfg.world_timeout:
                log.error("world %r gone for more than %.1f s: exiting", w, cfg.world_timeout)
                code = EXIT_ERROR
                break
            continue
        kind = item[0]
        if kind == "scan":
            scan_rid = keys.robot_of(item[1])
            core = cores.get(scan_rid) if scan_rid is not None else None
            if isinstance(item[2], int):
                reject("oversized", f"a scan of {item[2]} bytes")
                continue
            try:
                scan: m.Scan = m.decode(item[2], m.Scan)
            except m.BadMessage as e:
                reject(e.kind, str(e))
                continue
            if core is None:
                continue
            # a trace is built and sent only while someone subscribes to it (a viewer):
            # at 256 robots, traces nobody reads were half of an agent's Zenoh puts;
            # with --no-trace the per-pulse matching query is skipped too
            trace_pub = trace_pubs[core.task.robot]
            bad = core.bad_macs
            out = core.on_scan(scan, core.trace and _has_subscribers(trace_pub))
            if core.bad_macs > bad:
                reject("bad_mac", f"robot {core.task.robot}: a scan without the world's tag")
            if out is None:
                continue
            cmd_pubs[core.task.robot].put(m.encode(out[0]))
            if out[1] is not None:
                trace_pub.put(m.encode(out[1]))
        elif kind == "event":
            if isinstance(item[1], int):
                reject("oversized", f"an event of {item[1]} bytes", "event")
                continue
            try:
                ev: m.Event = m.decode(item[1], m.Event)
            except m.BadMessage:
                continue
            if isinstance(ev, m.Finished):
                if any(c.finished(ev) for c in cores.values()):
                    log.info("world finished (%s) at t=%.2f s", ev.reason, ev.t)
                    break
                reject("bad_mac", "a Finished without the world's tag for our robots", "event")
        elif kind == "world":
            if item[1]:
                if world_gone_at is not None:
                    log.info("world is back: asking for the tasks again")
                    again = time.monotonic() + cfg.world_timeout
                    for rid, core in list(cores.items()):
                        # with the proof of our key: the same world (after a cut longer than
                        # the lease) keeps our binding; a resumed one has none and binds anew
                        task = _fetch_task(session, cfg, rid, stop, again, core.mac)
                        if task.binding_key:
                            core.rebind(task)
                world_gone_at = None
            else:
                log.warning("world token lost; waiting up to %.1f s", cfg.world_timeout)
                world_gone_at = time.monotonic()
    return code
