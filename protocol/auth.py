"""Binding MACs and the optional fleet key: all the cryptography vtpc does, from the standard
library only (``hashlib``, ``hmac``, ``secrets``). Pure: no I/O but ``FleetKey.from_file``.

**Binding key.** The world makes a fresh random key (``KEY_BYTES`` = 32) each time it binds a
robot to an agent and sends it only inside the task reply. Every ``Command`` carries the
agent's tag under it, every ``Scan`` and every ``Finished`` the world's. A tag is keyed
BLAKE2b truncated to ``MAC_BYTES`` = 16 (128 bits), with one personalisation per message kind
(a scan's tag is never a valid command's), over a canonical encoding:

    world name (uint16 length + UTF-8) | robot id (uint64) | the message's fields, packed
    little-endian with ``struct``: ints as int64, floats as float64, in field order

- command: tick, v_right, v_left, waypoint x, waypoint y, compute_s
- scan: tick, t, pose x, y, theta, number of ranges (uint32), the ranges
- Finished: tick, t, all_reached (one byte), reason (UTF-8, last)
- task query proof: the query's nonce (a holder asking again proves it has the key)

Tags are compared with ``hmac.compare_digest``. The tick is inside every tag and the key is
fresh per binding, so a sniffed tag is worth nothing for another tick, another speed or
another binding; replaying a message verbatim gives its sender's own tick back, which the
world already drops as a duplicate or stale tick.

**Fleet key** (``--fleet-key-file``, pre-shared, optional). It tags the task query and the
task reply (and the world's refusals), so a session without it can neither bind a robot nor
answer an agent's query in the world's place, and it wraps the binding key in the reply:
``binding key XOR BLAKE2b(fleet key, world | robot | query nonce)``, so an eavesdropper of
the reply does not learn it. The query nonce is fresh per query; the world refuses one it
has seen (a replayed query gets nothing). Without a fleet key the task reply carries the
binding key in the clear: whoever can read that reply can forge that robot's commands.

Why BLAKE2b and not HMAC-SHA256: keyed natively (one pass), a personalisation parameter for
the domain separation, and the faster of the two in CPython; both are in ``hashlib``.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
import struct
from pathlib import Path

import msgspec

from vtpc.protocol import messages as msg
from vtpc.protocol.types import Point, Pose

KEY_BYTES = 32  # [bytes] a binding key (256 bits)
MAC_BYTES = 16  # [bytes] a tag (128 bits)
NONCE_BYTES = 16  # [bytes] a task query's nonce
MIN_FLEET_KEY = 16  # [bytes] shortest fleet key accepted

_CMD = struct.Struct("<q5d")
_SCAN_HEAD = struct.Struct("<q4dI")
_FIN = struct.Struct("<qd?")


def new_key() -> bytes:
    """A fresh binding key."""
    return secrets.token_bytes(KEY_BYTES)


def new_nonce() -> bytes:
    return secrets.token_bytes(NONCE_BYTES)


def _head(world: str, robot: int) -> bytes:
    w = world.encode()
    return struct.pack("<H", len(w)) + w + struct.pack("<Q", robot)


def _keyed(key: bytes, person: bytes, size: int = MAC_BYTES) -> hashlib.blake2b:
    return hashlib.blake2b(key=key[:64], digest_size=size, person=person)


def _tag(base: hashlib.blake2b, data: bytes) -> bytes:
    h = base.copy()
    h.update(data)
    return h.digest()


def same(tag: bytes, expected: bytes) -> bool:
    """Constant-time comparison of two tags (False for any length mismatch)."""
    return hmac.compare_digest(tag, expected)


class BindingMac:
    """The tags of one binding: its key, its world and its robot are fixed here, so the
    per-message cost is one ``struct.pack`` and one BLAKE2b of ~50-200 bytes (~1 µs)."""

    def __init__(self, key: bytes, world: str, robot: int) -> None:
        if len(key) < 16:
            raise ValueError(f"a binding key has at least 16 bytes, got {len(key)}")
        head = _head(world, robot)
        self._base: dict[bytes, hashlib.blake2b] = {}
        for person in (b"vtpc/cmd", b"vtpc/scan", b"vtpc/finished", b"vtpc/proof"):
            h = _keyed(key, person)
            h.update(head)
            self._base[person] = h

    # --- tags ----------------------------------------------------------------------------

    def command(
        self, tick: int, v_right: float, v_left: float, waypoint: Point, compute_s: float
    ) -> bytes:
        data = _CMD.pack(tick, v_right, v_left, waypoint[0], waypoint[1], compute_s)
        return _tag(self._base[b"vtpc/cmd"], data)

    def scan(self, tick: int, t: float, pose: Pose, ranges: list[float]) -> bytes:
        n = len(ranges)
        data = _SCAN_HEAD.pack(tick, t, pose[0], pose[1], pose[2], n) + struct.pack(
            f"<{n}d", *ranges
        )
        return _tag(self._base[b"vtpc/scan"], data)

    def finished(self, tick: int, t: float, all_reached: bool, reason: str) -> bytes:
        data = _FIN.pack(tick, t, all_reached) + reason.encode()
        return _tag(self._base[b"vtpc/finished"], data)

    def proof(self, nonce: bytes) -> bytes:
        """A holder's proof in a task query: it asks again for the binding it has."""
        return _tag(self._base[b"vtpc/proof"], nonce)

    # --- checks (False for any value that cannot be packed: a hostile tick of 2**64) -------

    def check_command(self, c: msg.Command) -> bool:
        try:
            want = self.command(c.tick, c.v_right, c.v_left, c.waypoint, c.compute_s)
        except (struct.error, OverflowError, TypeError, IndexError):
            return False
        return same(c.mac, want)

    def check_scan(self, s: msg.Scan) -> bool:
        try:
            want = self.scan(s.tick, s.t, s.pose, s.ranges)
        except (struct.error, OverflowError, TypeError, IndexError):
            return False
        return same(s.mac, want)

    def check_finished(self, f: msg.Finished, robot: int) -> bool:
        tag = f.macs.get(robot)
        if tag is None:
            return False
        try:
            want = self.finished(f.tick, f.t, f.all_reached, f.reason)
        except (struct.error, OverflowError, TypeError):
            return False
        return same(tag, want)

    def check_proof(self, nonce: bytes, proof: bytes) -> bool:
        return same(proof, self.proof(nonce))

    # --- messages ------------------------------------------------------------------------

    def sign_command(
        self, tick: int, v_right: float, v_left: float, waypoint: Point, compute_s: float
    ) -> msg.Command:
        mac = self.command(tick, v_right, v_left, waypoint, compute_s)
        return msg.Command(tick, v_right, v_left, waypoint, compute_s, mac)

    def sign_scan(self, tick: int, t: float, pose: Pose, ranges: list[float]) -> msg.Scan:
        return msg.Scan(tick, t, pose, ranges, self.scan(tick, t, pose, ranges))


class FleetKey:
    """The pre-shared fleet key: tags the task exchange and wraps the binding key in it."""

    def __init__(self, secret: bytes) -> None:
        if len(secret) < MIN_FLEET_KEY:
            raise ValueError(f"a fleet key has at least {MIN_FLEET_KEY} bytes, got {len(secret)}")
        # BLAKE2b takes keys of up to 64 bytes: a longer file is hashed down to one
        self._key = secret if len(secret) <= 64 else hashlib.blake2b(secret).digest()

    @classmethod
    def from_file(cls, path: str | Path) -> FleetKey:
        """Read a fleet key file (its bytes, surrounding whitespace stripped; e.g. made with
        ``openssl rand -hex 32``). Raises ValueError with one line: unreadable, too short,
        or readable by group/others (it must be mode 0600 or stricter)."""
        p = Path(path)
        try:
            mode = p.stat().st_mode
            data = p.read_bytes().strip()
        except OSError as e:
            raise ValueError(f"--fleet-key-file {p}: {e.strerror or e}") from None
        if mode & 0o077:
            raise ValueError(
                f"--fleet-key-file {p}: readable by others (mode {oct(mode & 0o777)}); "
                f"chmod 600 {p}"
            )
        try:
            return cls(data)
        except ValueError as e:
            raise ValueError(f"--fleet-key-file {p}: {e}") from None

    def _tag(
        self, person: bytes, world: str, robot: int, *parts: bytes, size: int = MAC_BYTES
    ) -> bytes:
        h = _keyed(self._key, person, size)
        h.update(_head(world, robot))
        for part in parts:  # each part length-prefixed: no two tuples encode alike
            h.update(struct.pack("<I", len(part)))
            h.update(part)
        return h.digest()

    def query_tag(self, world: str, robot: int, nonce: bytes, proof: bytes) -> bytes:
        return self._tag(b"vtpc/task-query", world, robot, nonce, proof)

    def reply_tag(self, world: str, robot: int, nonce: bytes, task: msg.Task) -> bytes:
        """Over the reply's Task as encoded with ``auth`` empty (msgspec's encoding of a
        Struct is canonical: same fields, same bytes; a field this version does not know is
        not covered, so a newer world's reply fails here and is ignored — fail closed)."""
        unsigned = msg.encode(msgspec.structs.replace(task, auth=b""))
        return self._tag(b"vtpc/task-reply", world, robot, nonce, unsigned)

    def refusal_tag(self, world: str, robot: int, nonce: bytes, code: str, reason: str) -> bytes:
        return self._tag(b"vtpc/task-refuse", world, robot, nonce, code.encode(), reason.encode())

    def wrap(self, world: str, robot: int, nonce: bytes, key: bytes) -> bytes:
        """``key`` XOR a keystream only the fleet can make; its own inverse."""
        if not 0 < len(key) <= 64:
            raise ValueError("a wrapped key has 1 to 64 bytes")
        stream = self._tag(b"vtpc/task-wrap", world, robot, nonce, size=len(key))
        return bytes(a ^ b for a, b in zip(key, stream, strict=True))

    unwrap = wrap
