"""The world's Zenoh declarations (DESIGN.md, "Zenoh keys"): every key it publishes on
(with its QoS profile from ``protocol.qos``), subscribes to, answers or holds, and the typed
events its callbacks enqueue.

The callbacks only copy bytes and enqueue — no Zenoh call ever happens inside a callback;
the server's loop drains the inbox and replies to queries from there (``QueryIn.reply``).
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

from vtpc.protocol import keys, qos
from vtpc.protocol import messages as msg


@dataclass(frozen=True)
class CmdIn:
    """A sample on ``robot/K/cmd``."""

    key: str
    data: bytes  # empty when oversized: such a payload is never copied
    size: int  # [bytes] on the wire
    t_recv: float  # [s] perf_counter when it came


@dataclass(frozen=True)
class LiveIn:
    """An agent token (``@vtpc/W/agent/K``) declared or gone."""

    key: str
    up: bool


@dataclass(frozen=True)
class QueryIn:
    """A query on ``srv/task/K`` or ``srv/scenario``, to answer from the loop."""

    key: str
    data: bytes  # empty when oversized (or no payload)
    size: int  # [bytes] on the wire
    reply: Callable[[bytes], None]
    reply_err: Callable[[bytes], None]


InboxItem = CmdIn | LiveIn | QueryIn


def _query_in(q: zenoh.Query) -> QueryIn:
    n = len(q.payload) if q.payload is not None else 0
    data = q.payload.to_bytes() if q.payload is not None and n <= msg.MAX_PAYLOAD else b""
    return QueryIn(
        str(q.key_expr), data, n, lambda b: q.reply(q.key_expr, b), lambda b: q.reply_err(b)
    )


class WorldBus:
    """One world's declarations on ``session``; typed events go to ``inbox``. Every
    declaration is held as long as this object (a token is undeclared when dropped);
    closing the session (``zenoh_cfg.close_session``) undeclares them all."""

    def __init__(
        self, session: zenoh.Session, world: str, ids: list[int], inbox: queue.Queue[InboxItem]
    ) -> None:
        def on_cmd(s: zenoh.Sample) -> None:
            n = len(s.payload)  # before any copy: an oversized payload is never copied
            data = s.payload.to_bytes() if n <= msg.MAX_PAYLOAD else b""
            inbox.put(CmdIn(str(s.key_expr), data, n, time.perf_counter()))

        def on_live(s: zenoh.Sample) -> None:
            inbox.put(LiveIn(str(s.key_expr), s.kind == zenoh.SampleKind.PUT))

        def on_query(q: zenoh.Query) -> None:
            # the payload is copied here, the reply is sent from the loop (under the inbox)
            inbox.put(_query_in(q))

        self._scans = [
            session.declare_publisher(keys.scan(world, rid), **qos.SCAN) for rid in ids
        ]  # by robot index
        self._state = session.declare_publisher(keys.state(world), **qos.STATE)
        self._events = session.declare_publisher(keys.events(world), **qos.EVENTS)
        live = session.liveliness()
        self._held: list[Any] = [
            session.declare_subscriber(keys.all_cmds(world), on_cmd),
            live.declare_subscriber(keys.all_agent_tokens(world), on_live, history=True),
            session.declare_queryable(keys.all_tasks(world), on_query),
            session.declare_queryable(keys.scenario(world), on_query),
            live.declare_token(keys.world_token(world)),
        ]

    def scan(self, i: int, scan: msg.Scan) -> None:
        self._scans[i].put(msg.encode(scan))

    def state(self, ws: msg.WorldState) -> None:
        self._state.put(msg.encode(ws))

    def event(self, ev: msg.Event) -> None:
        self._events.put(msg.encode(ev))
