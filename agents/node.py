"""``vtpc-agent``: the Zenoh shell around one or more robots' planners.

The logic with no transport is ``agents/loop.py`` (``AgentCore``: one robot's pulse;
``AgentLoop``: the process's main loop). ``run_agents`` wires them to a Zenoh session:
callbacks only enqueue typed events; the loop decodes, plans and publishes through
``ZenohTransport``. An agent learns everything from the world's ``srv/task/K`` queryable
and from its own scans: it never sees the scenario file, the state key, or another robot's
keys.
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
import zenoh

from vtpc.agents.loop import (
    EXIT_DUPLICATE,
    EXIT_ERROR,
    EXIT_OK,
    EXIT_USAGE,
    AgentCore,
    AgentInbox,
    AgentLoop,
    EventIn,
    ScanIn,
    WorldLive,
)
from vtpc.protocol import auth, keys, qos
from vtpc.protocol import messages as msg
from vtpc.protocol.ids import format_ids

log = logging.getLogger("vtpc.agent")

RETRY_S = 0.25  # [s] between task queries the world did not grant yet (reserved, held)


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


def _wait_world(inbox: queue.Queue[AgentInbox], stop: threading.Event, deadline: float) -> bool:
    while not stop.is_set():
        left = deadline - time.monotonic()
        if left <= 0:
            return False
        try:
            item = inbox.get(timeout=min(left, 0.1))
        except queue.Empty:
            continue
        if item == WorldLive(up=True):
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
) -> msg.Task:
    """Ask the world for robot ``rid``'s task until it grants one or ``deadline`` passes.
    Returns the Task with its binding key in the clear (``b""`` when the world answered the
    ``holder``'s proof: keep the key it has). A refusal is final for an unknown robot, a
    live binding (a second agent) or a missing fleet key; the others (reserved, held) are
    asked again. With a fleet key, a reply or refusal without the world's tag is ignored: a
    rogue queryable can delay the agent until its deadline, never bind or end it."""
    world, fleet = cfg.world, cfg.fleet
    key = keys.task(world, rid)
    note = ""  # the last answer that was not a grant, for the final error
    while not stop.is_set() and time.monotonic() < deadline:
        nonce = auth.new_nonce()
        proof = holder.proof(nonce) if holder is not None else b""
        tag = fleet.query_tag(world, rid, nonce, proof) if fleet is not None else b""
        query = msg.encode(msg.TaskQuery(nonce, proof, tag))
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
            if sample is None or len(sample.payload) > msg.MAX_PAYLOAD:
                continue
            data = sample.payload.to_bytes()
            if reply.ok is not None:
                task, why = _granted(data, cfg, rid, nonce, holder)
                if task is not None:
                    return task
                note = why
                continue
            try:
                ref: msg.TaskRefusal = msg.decode(data, msg.TaskRefusal)
            except msg.BadMessage:
                note = f"an unreadable refusal ({data[:60]!r})"
                continue
            if fleet is not None and not auth.same(
                ref.auth, fleet.refusal_tag(world, rid, nonce, ref.code, ref.reason)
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
) -> tuple[msg.Task | None, str]:
    """The Task in a task reply, its binding key unwrapped, or (None, why it was ignored)."""
    try:
        task: msg.Task = msg.decode(data, msg.Task)
    except msg.BadMessage as e:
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


class ZenohTransport:
    """``Transport`` on a Zenoh session: one command and one trace publisher per robot."""

    def __init__(
        self, session: zenoh.Session, cfg: AgentConfig, ids: Sequence[int], stop: threading.Event
    ) -> None:
        self.session, self.cfg, self.stop = session, cfg, stop
        world = cfg.world
        self.cmd_pubs = {
            rid: session.declare_publisher(keys.cmd(world, rid), **qos.CMD) for rid in ids
        }
        self.trace_pubs = {
            rid: session.declare_publisher(keys.trace(world, rid), **qos.TRACE) for rid in ids
        }

    def send_cmd(self, cmd: msg.Command, robot: int) -> None:
        self.cmd_pubs[robot].put(msg.encode(cmd))

    def send_trace(self, trace: msg.PlanTrace, robot: int) -> None:
        self.trace_pubs[robot].put(msg.encode(trace))

    def traced(self, robot: int) -> bool:
        return _has_subscribers(self.trace_pubs[robot])

    def fetch_task(self, robot: int, deadline: float, holder: auth.BindingMac) -> msg.Task:
        return _fetch_task(self.session, self.cfg, robot, self.stop, deadline, holder)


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
    world = cfg.world
    inbox: queue.Queue[AgentInbox] = queue.Queue()
    world_key = keys.world_token(world)
    deadline = (started if started is not None else time.monotonic()) + cfg.world_timeout

    def on_world(s: zenoh.Sample) -> None:
        if str(s.key_expr) == world_key:  # a wildcard token (@vtpc/**) matches, but is not it
            inbox.put(WorldLive(s.kind == zenoh.SampleKind.PUT))

    def on_scan(s: zenoh.Sample) -> None:
        n = len(s.payload)  # before any copy: an oversized payload is never copied
        inbox.put(ScanIn(str(s.key_expr), s.payload.to_bytes() if n <= msg.MAX_PAYLOAD else b"", n))

    def on_event(s: zenoh.Sample) -> None:
        n = len(s.payload)
        inbox.put(EventIn(s.payload.to_bytes() if n <= msg.MAX_PAYLOAD else b"", n))

    # every declaration is held as long as the session lives (a token is undeclared when
    # dropped); closing the session (zenoh_cfg.close_session) undeclares them all
    held: list[Any] = [session.liveliness().declare_subscriber(world_key, on_world, history=True)]
    if not _wait_world(inbox, stop, deadline):
        if stop.is_set():
            return EXIT_OK
        log.error("no world %r seen within %.1f s (--world-timeout)", world, cfg.world_timeout)
        return EXIT_ERROR

    # The world's answer decides who is a duplicate, never a token count: tokens can be
    # forged, or be wildcards. A token (a fake world's) only brought us here; the task query
    # is retried until the deadline, so a fake world token makes nobody give up early.
    cores: dict[int, AgentCore] = {}
    for rid in ids:
        task = _fetch_task(session, cfg, rid, stop, deadline)
        try:
            cores[rid] = AgentCore(task, cfg.planner, cfg.trace, world)
        except ValueError as e:
            raise AgentStartError(EXIT_USAGE, str(e)) from None
    if stop.is_set():
        return EXIT_OK

    transport = ZenohTransport(session, cfg, ids, stop)
    # tokens first: the world learns of our crash from them
    held += [session.liveliness().declare_token(keys.agent_token(world, rid)) for rid in ids]
    held += [session.declare_subscriber(keys.scan(world, rid), on_scan) for rid in ids]
    held.append(session.declare_subscriber(keys.events(world), on_event))
    log.info(
        "agents %s up in world %r (planner %s)",
        format_ids(ids),
        world,
        ",".join(sorted({c.planner.name for c in cores.values()})),
    )
    return AgentLoop(cores, transport, stop, world, cfg.world_timeout).run(inbox)
