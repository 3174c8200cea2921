"""Command admission: may this message on ``robot/K/cmd`` steer robot K this tick?

Pure: the shell passes the bytes as they came, the world's bindings and the tick's state,
and the clock (``now``, monotonic seconds); nothing here does I/O or reads a clock. The
checks run in this order, each with its reject kind (metrics.json ``rejected``):

    unknown_robot   the key names no robot of the scenario (or is malformed)
    oversized       more than ``messages.MAX_PAYLOAD`` bytes (never copied, never read)
    undecodable     not msgpack            } ``messages.decode``
    wrong_shape     not a ``Command``      }
    bad_mac         no binding, or not its agent's tag (``world.bindings``)
    non_finite      a NaN or inf speed or compute time
    future_tick     a tick the world has not reached
    stale_tick      lockstep: not this tick; realtime: not newer than the newest kept
    duplicate       lockstep: a second command for this tick

A command that passes the tag check refreshes its binding even when a later check drops
it; if it made the binding live (``JOINED``), the verdict says so (``joined``), accepted or
not, and the shell announces the agent.

An *echo* is expected, not an attack: lockstep re-sends a scan whose command is late
(``clocks.RESEND_S``), and the agent answers the repeated scan with the command it already
computed, so the first answer, once it arrives, makes the second a ``duplicate`` (or a
``stale_tick`` once the world has moved on). A duplicate or stale command that answers a
scan the world sent more than once (``resent``) is rejected as before, with ``echo`` set:
the shell counts it but does not warn.
"""

from __future__ import annotations

from collections.abc import Container, Mapping
from dataclasses import dataclass

from vtpc.protocol import keys
from vtpc.protocol import messages as msg
from vtpc.world.bindings import Bindings, Verdict


@dataclass(frozen=True)
class Accept:
    """Keep ``cmd`` as robot ``index``'s command (index 0..N-1, not the scenario id)."""

    index: int
    cmd: msg.Command
    joined: int | None = None  # == index when this command made the binding live


@dataclass(frozen=True)
class Reject:
    """Drop the message; count it under ``kind`` and log ``detail`` the first time."""

    kind: str
    detail: str
    joined: int | None = None  # robot index whose binding this (tagged) command made live
    echo: bool = False  # a second answer to a scan sent again (see the module docstring)


def admit(
    key: str,
    data: bytes,
    size: int,
    *,
    index: Mapping[int, int],
    bindings: Bindings,
    tick: int,
    lockstep: bool,
    answered: Container[int],
    newest: Mapping[int, msg.Command],
    now: float,
    resent: Mapping[int, Container[int]] | None = None,
) -> Accept | Reject:
    """The verdict on ``data`` (``size`` bytes on the wire; ``data`` is empty when oversized)
    received on ``key``. ``index``: robot id -> index; ``tick``: the world's; ``answered``:
    indices with a command for this tick already (lockstep); ``newest``: index -> the newest
    command kept (realtime); ``now``: monotonic seconds, for the binding's liveliness;
    ``resent``: tick -> indices whose scan of that tick was sent more than once."""
    rid = keys.robot_of(key)
    i = index.get(rid) if rid is not None else None
    if i is None or rid is None:
        return Reject("unknown_robot", key)
    if size > msg.MAX_PAYLOAD:
        return Reject("oversized", f"robot {rid}: {size} bytes > {msg.MAX_PAYLOAD}")
    try:
        c: msg.Command = msg.decode(data, msg.Command)
    except msg.BadMessage as e:
        return Reject(e.kind, str(e))
    verdict = bindings.command(i, c, now)
    if verdict is Verdict.BAD_MAC:
        return Reject("bad_mac", f"robot {rid}: a command without its binding's tag")
    joined = i if verdict is Verdict.JOINED else None
    if not msg.finite(c.v_right, c.v_left, c.compute_s):
        return Reject("non_finite", f"robot {rid}", joined)
    if c.tick > tick:
        return Reject("future_tick", f"robot {rid} tick {c.tick} at world tick {tick}", joined)
    if lockstep:
        echo = resent is not None and i in resent.get(c.tick, ())
        if c.tick != tick:
            return Reject("stale_tick", f"robot {rid} tick {c.tick} at {tick}", joined, echo)
        if i in answered:
            return Reject("duplicate", f"robot {rid} tick {c.tick}", joined, echo)
    else:  # realtime: the newest command per robot wins
        prev = newest.get(i)
        if prev is not None and c.tick <= prev.tick:
            return Reject("stale_tick", f"robot {rid} tick {c.tick} after {prev.tick}", joined)
    return Accept(i, c, joined)
