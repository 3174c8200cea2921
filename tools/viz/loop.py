"""The viewer's logic with no transport: the inbox events the Zenoh callbacks enqueue
(``StateIn``, ``TraceIn``, ``EventIn``, ``WorldIn``); ``TickGrouper``, which pairs each
WorldState with the PlanTraces of its tick; and ``Bridge``, the main loop's state — decode,
group, paint, decide when to stop. ``tools/viz/bridge.py`` is the Zenoh shell that fills the
inbox (its docstring lists the entity paths and the choices made, the grouping among them);
tests drive ``Bridge`` with scripted items and a stand-in painter.
"""

from __future__ import annotations

import argparse
import logging
import queue
import sys
import threading
import time
from dataclasses import dataclass

from vtpc.protocol import keys
from vtpc.protocol import messages as msg
from vtpc.tools.viz.paint import Painter, Scene

log = logging.getLogger("vtpc.viz")

FINISH_GRACE = 2.0  # [s] after Finished, wait this long past the last message for state N
HOLD_MAX = 0.5  # [s] longest a state waits for its traces (e.g. agents run --no-trace)

Ready = tuple[msg.WorldState, dict[int, msg.PlanTrace]]


# --- inbox events: what the Zenoh callbacks enqueue ---------------------------------------


@dataclass(frozen=True)
class StateIn:
    """A sample on ``state``."""

    data: bytes


@dataclass(frozen=True)
class TraceIn:
    """A sample on ``robot/K/trace``."""

    key: str
    data: bytes


@dataclass(frozen=True)
class EventIn:
    """A sample on ``events``."""

    data: bytes


@dataclass(frozen=True)
class WorldIn:
    """The world's exact token was declared (``up``) or went down."""

    up: bool


VizInbox = StateIn | TraceIn | EventIn | WorldIn


class TickGrouper:
    """Pairs each WorldState with the PlanTraces of the same tick (the rule: "Grouping" in
    tools/viz/bridge.py's docstring).

    At most one state is held. ``add_*`` return the ticks that became ready, oldest first.
    Stale or duplicate states (tick not after the last released one) are dropped.
    """

    def __init__(self) -> None:
        self.pending: msg.WorldState | None = None
        self.held_since = 0.0  # [s] monotonic, when ``pending`` started waiting
        self.traces: dict[int, dict[int, msg.PlanTrace]] = {}  # tick -> robot id -> trace
        self.latest: dict[int, msg.PlanTrace] = {}  # robot id -> newest trace released
        self.last_tick = -1  # last released tick

    def add_state(self, ws: msg.WorldState, now: float = 0.0) -> list[Ready]:
        floor = self.pending.tick if self.pending is not None else self.last_tick
        if ws.tick <= floor:
            return []
        out = [self._release()] if self.pending is not None else []
        self.pending, self.held_since = ws, now
        if self._complete():
            out.append(self._release())
        return out

    def add_trace(self, robot: int, tr: msg.PlanTrace) -> list[Ready]:
        if tr.tick <= self.last_tick:
            old = self.latest.get(robot)
            if old is None or tr.tick > old.tick:
                self.latest[robot] = tr
            return []
        self.traces.setdefault(tr.tick, {})[robot] = tr
        if len(self.traces) > 32:  # ticks no state claims (a peer far ahead): bounded
            del self.traces[min(self.traces)]
        if self.pending is not None and tr.tick == self.pending.tick and self._complete():
            return [self._release()]
        return []

    def flush(self) -> list[Ready]:
        """Release the held state with whatever traces it has (Finished, or held too long)."""
        return [self._release()] if self.pending is not None else []

    def _complete(self) -> bool:
        assert self.pending is not None
        got = self.traces.get(self.pending.tick, {})
        return all(r.id in got for r in self.pending.robots if r.status == "driving")

    def _release(self) -> Ready:
        ws = self.pending
        assert ws is not None
        self.pending = None
        got = self.traces.pop(ws.tick, {})
        for k in [k for k in self.traces if k < ws.tick]:
            for rid, tr in self.traces.pop(k).items():
                old = self.latest.get(rid)
                if old is None or tr.tick > old.tick:
                    self.latest[rid] = tr
        chosen: dict[int, msg.PlanTrace] = {}
        for r in ws.robots:
            if r.status != "driving":
                continue
            found = got.get(r.id) or self.latest.get(r.id)
            if found is not None:
                chosen[r.id] = found
                self.latest[r.id] = found
        self.last_tick = ws.tick
        return ws, chosen


# --- the main loop's state ---------------------------------------------------------------


def _finite_trace(tr: msg.PlanTrace) -> bool:
    flat = [v for p in tr.points for v in p]
    vec = (*tr.pose, *tr.goal, *tr.waypoint, *tr.f_att, *tr.f_rep, *tr.f_total)
    return msg.finite(*vec, *flat, tr.perception_radius, tr.v_right, tr.v_left, tr.compute_s)


class Bridge:
    """The main loop's state: decode, group by tick, paint; decides when to stop."""

    def __init__(self, painter: Painter, scene: Scene, args: argparse.Namespace) -> None:
        self.painter = painter
        self.scene = scene
        self.args = args
        self.grouper = TickGrouper()
        self.rejected: dict[str, int] = {}
        self.finished: msg.Finished | None = None
        self.finish_by = 0.0  # [s] monotonic
        self.world_gone_at: float | None = None
        self.backlog = 0  # largest inbox size seen [messages]
        self.lingering = False

    def _reject(self, kind: str, detail: str) -> None:
        if self.rejected.setdefault(kind, 0) == 0:
            log.warning("dropped a message: %s (%s); further ones are only counted", kind, detail)
        self.rejected[kind] += 1

    def _emit(self, ready: list[Ready]) -> None:
        for ws, traces in ready:
            self.painter.tick(ws, traces)

    def handle(self, item: VizInbox, now: float) -> None:
        if self.finished is not None:  # still draining: the grace runs from the last message
            self.finish_by = now + FINISH_GRACE
        try:
            match item:
                case StateIn(data=data):
                    self._emit(self.grouper.add_state(msg.decode(data, msg.WorldState), now))
                case TraceIn(key=key, data=data):
                    rid = keys.robot_of(key)
                    if rid is None or rid not in self.scene.index:
                        self._reject("unknown_robot", key)
                        return
                    tr: msg.PlanTrace = msg.decode(data, msg.PlanTrace)
                    if not _finite_trace(tr):
                        self._reject("non_finite", f"trace of robot {rid}")
                        return
                    self._emit(self.grouper.add_trace(rid, tr))
                case EventIn(data=data):
                    ev: msg.Event = msg.decode(data, msg.Event)
                    self.painter.event(ev)
                    if isinstance(ev, msg.Finished):
                        self.finished, self.finish_by = ev, now + FINISH_GRACE
                case WorldIn(up=up):
                    self.world_gone_at = None if up else now
        except msg.BadMessage as e:
            self._reject(e.kind, str(e))

    def check(self, now: float) -> int | None:
        """None to go on, else the exit code."""
        g, fin = self.grouper, self.finished
        # Finished at tick N means no scan N was sent: state N gets no traces
        last_state = fin is not None and g.pending is not None and g.pending.tick >= fin.tick
        if g.pending is not None and (last_state or now - g.held_since > HOLD_MAX):
            self._emit(g.flush())
        if fin is not None:
            last = self.painter.last_tick
            if (last is not None and last >= fin.tick) or now > self.finish_by:
                self._emit(g.flush())  # state N itself was lost: keep what came
                if self.args.serve is None:
                    return 0
                if not self.lingering:
                    print(
                        "vtpc-viz: run finished; still serving (Ctrl-C to stop)",
                        file=sys.stderr,
                        flush=True,
                    )
                    self.lingering = True
        elif self.world_gone_at is not None and now - self.world_gone_at > self.args.world_timeout:
            log.error(
                "world %r gone for more than %.1f s: exiting",
                self.args.world,
                self.args.world_timeout,
            )
            self._emit(g.flush())
            return 1
        return None

    def loop(
        self,
        inbox: queue.SimpleQueue[VizInbox],
        early: list[VizInbox],
        stop: threading.Event,
    ) -> int:
        code: int | None = None
        while code is None and not stop.is_set():
            item: VizInbox | None
            if early:
                item = early.pop(0)
            else:
                try:
                    item = inbox.get(timeout=0.1)
                except queue.Empty:
                    item = None
            now = time.monotonic()
            if item is not None:
                self.backlog = max(self.backlog, inbox.qsize())
                self.handle(item, now)
            code = self.check(now)
        if code is None:  # a signal: keep what has arrived
            self._emit(self.grouper.flush())
            code = 0 if self.lingering else 130
        if self.rejected:
            log.warning("rejected messages: %s", dict(sorted(self.rejected.items())))
        return code
