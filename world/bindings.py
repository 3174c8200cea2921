"""Who commands which robot: the world's binding table. Pure — the shell passes the clock
(``now``, monotonic seconds) and the messages; nothing here reads a clock or does I/O.

A *binding* ties robot K to the one agent that holds its key (``protocol/auth.py``). The world
alone decides it, from its task answers and the commands it verifies; liveliness tokens are
forgeable and decide nothing but how fast a crash is noticed.

    reserved  handed out in a task reply, no valid command yet. It is its requester's for
              ``grace`` (5 s): other queries are refused ("reserved", retry), so whoever asks
              in the gap between an agent's query and its first command gets nothing.
    live      its first valid command confirmed it (a valid command of a reserved or lost
              binding makes it live: ``JOINED``). Lockstep waits for live robots only.
    lost      its exact token went down, or it sent no valid command for ``lease`` (10 s)
              while the world waited for one (a shadow token hides nothing). The robot
              stops; the binding stays its holder's (its next valid command revives it) and
              is held from other requesters for ``hold`` (5 s) after its last valid command.

A task query for robot K, in order (``request``):

    1. with a fleet key, a query without its valid tag is refused ("unauthenticated"); a
       nonce seen before gets the same reservation again if it is still that (a replay of
       an agent's query that beat the agent's own gets only the wrapped key, and the agent
       still gets its binding), else it is refused ("replayed");
    2. the holder's proof (its tag over the query's nonce) gets the same binding back;
    3. a live binding is never replaced ("live": a second agent, final);
    4. a reserved one is its requester's for ``grace`` ("reserved");
    5. a lost one is held for ``hold`` after its last valid command ("held");
    6. otherwise a fresh key: a new reservation (the old key's commands now fail the MAC).

So without a fleet key the first valid binding wins until it is lost, and after that the
next requester wins — a restarted agent and a stranger look the same. With a fleet key only
fleet members can bind at all; a restarted agent takes its robot over ``hold`` after its
predecessor's last command. Why wall seconds and not ticks for ``grace`` and ``hold``: a
lockstep tick lasts 2 ms or, with its clock held for want of agents, forever.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from enum import Enum

from vtpc.protocol import auth
from vtpc.protocol import messages as msg

GRACE_S = 5.0  # [s] a reservation without a valid command lapses after this
HOLD_S = 5.0  # [s] a lost binding is refused to others this long after its last valid command
LEASE_S = 10.0  # [s] no valid command this long while awaited: lost (Zenoh's lease here)
_SEEN_MAX = 1 << 16  # task query nonces remembered (replays of older ones reserve ~grace)


class State(Enum):
    RESERVED = "reserved"
    LIVE = "live"
    LOST = "lost"


class Verdict(Enum):
    BAD_MAC = "bad_mac"  # no binding, or the tag does not verify: drop, count
    OLD = "old"  # valid, but not newer than the last valid one (a replay, a duplicate)
    FRESH = "fresh"  # valid and newer: liveliness refreshed
    JOINED = "joined"  # valid and newer, and the binding became live with it


@dataclass
class Binding:
    key: bytes
    mac: auth.BindingMac
    handed_at: float  # [s] when its task reply went out
    state: State = State.RESERVED
    last_tick: int = -1  # newest tick of a valid command
    last_valid: float | None = None  # [s] when that command came


@dataclass(frozen=True)
class Grant:
    binding: Binding
    kept: bool  # the holder asked again: the reply carries no key ("keep yours")


@dataclass(frozen=True)
class Refusal:
    code: str  # messages.TaskRefusal.code
    reason: str
    kind: str  # the world's rejection counter


@dataclass
class Bindings:
    world: str
    ids: list[int]  # robot id per index
    fleet: auth.FleetKey | None = None
    grace: float = GRACE_S
    hold: float = HOLD_S
    lease: float = LEASE_S
    new_key: Callable[[], bytes] = auth.new_key
    table: dict[int, Binding] = field(default_factory=dict)  # robot index -> its binding
    live: set[int] = field(default_factory=set)  # indices whose binding is live
    _seen: dict[bytes, Binding | None] = field(default_factory=dict)  # fleet: nonce -> grant

    def get(self, i: int) -> Binding | None:
        return self.table.get(i)

    # --- task queries ----------------------------------------------------------------------

    def request(self, i: int, q: msg.TaskQuery, now: float) -> Grant | Refusal:
        rid = self.ids[i]
        if self.fleet is not None:
            tag = self.fleet.query_tag(self.world, rid, q.nonce, q.proof)
            if not auth.same(q.auth, tag):
                return Refusal(
                    "unauthenticated",
                    "task query not authenticated: this world needs the fleet key",
                    "bad_task_auth",
                )
            if q.nonce in self._seen:
                prev = self._seen[q.nonce]
                if prev is not None and prev is self.table.get(i) and prev.state is State.RESERVED:
                    return Grant(prev, kept=False)
                return Refusal("replayed", "task query nonce used before", "bad_task_auth")
            self._seen[q.nonce] = None
            if len(self._seen) > _SEEN_MAX:
                del self._seen[next(iter(self._seen))]
        # (without a fleet key a repeated nonce is just another query: the key travels in the
        # clear then, and handing the same one out again would give it to whoever replays)
        b = self.table.get(i)
        if b is not None and q.proof and b.mac.check_proof(q.nonce, q.proof):
            return Grant(b, kept=True)
        if b is not None:
            if b.state is State.LIVE:
                return Refusal(
                    "live", f"already running: robot {rid} has a live agent", "task_refused"
                )
            if b.state is State.RESERVED and now - b.handed_at < self.grace:
                left = self.grace - (now - b.handed_at)
                return Refusal(
                    "reserved",
                    f"robot {rid} was just bound to another requester (free in {left:.1f} s "
                    "unless it commands)",
                    "task_refused",
                )
            last = b.last_valid if b.last_valid is not None else b.handed_at
            if b.state is State.LOST and now - last < self.hold:
                left = self.hold - (now - last)
                return Refusal(
                    "held",
                    f"robot {rid}'s lost agent holds it {left:.1f} s more",
                    "task_refused",
                )
        key = self.new_key()
        nb = Binding(key, auth.BindingMac(key, self.world, rid), handed_at=now)
        self.table[i] = nb
        self.live.discard(i)
        if self.fleet is not None:
            self._seen[q.nonce] = nb
        return Grant(nb, kept=False)

    # --- commands and liveliness -----------------------------------------------------------

    def command(self, i: int, c: msg.Command, now: float) -> Verdict:
        """Verify ``c`` (robot index ``i``); a valid newer one refreshes its liveliness."""
        b = self.table.get(i)
        if b is None or not b.mac.check_command(c):
            return Verdict.BAD_MAC
        if c.tick <= b.last_tick:
            return Verdict.OLD  # a replayed tag revives nothing and refreshes nothing
        b.last_tick, b.last_valid = c.tick, now
        if b.state is State.LIVE:
            return Verdict.FRESH
        b.state = State.LIVE
        self.live.add(i)
        return Verdict.JOINED

    def token_down(self, i: int) -> bool:
        """Robot ``i``'s exact token went down; True if that made a live binding lost."""
        return self._lose(i)

    def silent(self, i: int, now: float) -> bool:
        """The world awaited robot ``i``'s command in vain (a tick's wait ran out, a
        watchdog tripped); True if that made it lost: no valid command for the lease."""
        b = self.table.get(i)
        if b is None or b.state is not State.LIVE or b.last_valid is None:
            return False
        return now - b.last_valid >= self.lease and self._lose(i)

    def _lose(self, i: int) -> bool:
        b = self.table.get(i)
        if b is None or b.state is not State.LIVE:
            return False
        b.state = State.LOST
        self.live.discard(i)
        return True

    def bound(self, indices: Iterable[int]) -> list[int]:
        """Those of ``indices`` with a binding (any state): the robots that get scans."""
        return [i for i in indices if i in self.table]

    def finished_macs(
        self, tick: int, t: float, all_reached: bool, reason: str
    ) -> dict[int, bytes]:
        """``Finished``'s tags: one per bound robot, under its key."""
        return {
            self.ids[i]: b.mac.finished(tick, t, all_reached, reason) for i, b in self.table.items()
        }
