"""The world's answers on ``srv/scenario`` and ``srv/task/K``.

Pure: the shell passes the query's key and payload, the bindings and the clock (``now``,
monotonic seconds) and sends back the ``Answer``; ``world.bindings`` decides who gets a
binding. ``srv/scenario`` gets the scenario's TOML text; ``srv/task/K`` gets robot K's
``Task`` with a binding key, or a ``TaskRefusal``. With a fleet key both are tagged under it
and the binding key is wrapped.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import msgspec

from vtpc.protocol import auth, keys
from vtpc.protocol import messages as msg
from vtpc.world.bindings import Bindings, Grant
from vtpc.world.scenario import task_for
from vtpc.world.scenario_types import Scenario


@dataclass(frozen=True)
class Answer:
    """What to reply: ``payload`` as a reply (``ok``) or as an error reply; ``rejects``:
    (kind, detail) pairs for the world's counters; ``note``: a debug line, or empty."""

    ok: bool
    payload: bytes
    rejects: tuple[tuple[str, str], ...] = ()
    note: str = ""


@dataclass(frozen=True)
class TaskService:
    """Everything an answer depends on that does not change during a run."""

    sc: Scenario
    world: str
    index: Mapping[int, int]  # robot id -> index
    fleet: auth.FleetKey | None
    planner_override: str | None
    ids_text: str  # the scenario's robot ids, for a refusal's reason

    def answer(self, key: str, data: bytes, size: int, bindings: Bindings, now: float) -> Answer:
        """The answer to a query on ``key`` carrying ``data`` (``size`` bytes on the wire;
        ``data`` is empty when oversized)."""
        if key == keys.scenario(self.world):
            return Answer(True, self.sc.source.encode())
        rejects: list[tuple[str, str]] = []
        try:
            if size > msg.MAX_PAYLOAD:
                raise msg.BadMessage("oversized", f"{size} bytes > {msg.MAX_PAYLOAD}")
            tq: msg.TaskQuery | None = msg.decode(data, msg.TaskQuery)
        except msg.BadMessage as e:
            rejects.append(("bad_task_query", f"{key}: {e}"))
            tq = None
        rid = keys.robot_of(key)
        i = self.index.get(rid) if rid is not None else None
        if i is None or rid is None or key != keys.task(self.world, rid):
            rejects.append(("unknown_robot", key))
            reason = f"no robot {rid} in scenario {self.sc.name}; it has ids {self.ids_text}"
            return self._refuse(rid, tq, "no_robot", reason, rejects)
        if tq is None:
            return self._refuse(rid, None, "bad_query", "a task query carries a TaskQuery", rejects)
        decision = bindings.request(i, tq, now)
        if not isinstance(decision, Grant):
            rejects.append((decision.kind, f"robot {rid}: {decision.reason}"))
            return self._refuse(rid, tq, decision.code, decision.reason, rejects)
        fleet, world = self.fleet, self.world
        bkey = b"" if decision.kept else decision.binding.key
        if fleet is not None and bkey:
            bkey = fleet.wrap(world, rid, tq.nonce, bkey)
        task = msgspec.structs.replace(
            task_for(self.sc, i, self.planner_override), binding_key=bkey
        )
        if fleet is not None:
            # tagged as the agent will see it: decoded (an int where a float is due comes
            # back a float, and would encode differently)
            task = msg.decode(msg.encode(task), msg.Task)
            task = msgspec.structs.replace(task, auth=fleet.reply_tag(world, rid, tq.nonce, task))
        note = f"robot {rid}: binding {'kept' if decision.kept else 'handed out'}"
        return Answer(True, msg.encode(task), tuple(rejects), note)

    def _refuse(
        self,
        rid: int | None,
        tq: msg.TaskQuery | None,
        code: str,
        reason: str,
        rejects: list[tuple[str, str]],
    ) -> Answer:
        """A ``TaskRefusal``. With a fleet key it is tagged only for a query that was itself
        authenticated: a tag the world made for anyone's nonce would let a rogue queryable
        relay it as an answer to a real agent's query ("unauthenticated") and end it."""
        tag = b""
        fleet = self.fleet
        if fleet is not None and tq is not None and rid is not None and code != "unauthenticated":
            want = fleet.query_tag(self.world, rid, tq.nonce, tq.proof)
            if auth.same(tq.auth, want):
                tag = fleet.refusal_tag(self.world, rid, tq.nonce, code, reason)
        return Answer(False, msg.encode(msg.TaskRefusal(code, reason, tag)), tuple(rejects))
