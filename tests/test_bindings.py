"""The pure parts of "nobody moves a robot but its own agent": the tags (protocol/auth.py)
and the world's binding rules (world/bindings.py), with a hand-driven clock."""

from __future__ import annotations

import hashlib
import struct
from pathlib import Path

import msgspec
import pytest

from vtpc.protocol import auth
from vtpc.protocol import messages as msg
from vtpc.world.bindings import Bindings, Grant, Refusal, State, Verdict

KEY = bytes(range(32))


def test_command_tag_is_keyed_blake2b_over_the_canonical_encoding() -> None:
    mac = auth.BindingMac(KEY, "w", 3)
    # world "w" (uint16 length 1 + b"w"), robot 3 (uint64), then tick and the five floats
    data = b"\x01\x00w" + struct.pack("<Q", 3) + struct.pack("<q5d", 7, 0.5, 0.25, 1.0, 2.0, 1e-4)
    want = hashlib.blake2b(data, key=KEY, digest_size=16, person=b"vtpc/cmd").digest()
    assert mac.command(7, 0.5, 0.25, (1.0, 2.0), 1e-4) == want
    c = mac.sign_command(7, 0.5, 0.25, (1.0, 2.0), 1e-4)
    assert c.mac == want and len(c.mac) == auth.MAC_BYTES and mac.check_command(c)


@pytest.mark.parametrize(
    "change",
    [
        {"tick": 8},  # a sniffed tag replayed for the next tick
        {"v_right": 0.5000001},  # speeds altered
        {"v_left": -0.25},
        {"waypoint": (1.0, 2.5)},
        {"compute_s": 0.0},
        {"mac": b""},
        {"tick": 2**64 - 1},  # cannot even be packed: refused, not raised
    ],
)
def test_any_change_to_a_command_fails_its_tag(change: dict[str, object]) -> None:
    mac = auth.BindingMac(KEY, "w", 3)
    c = mac.sign_command(7, 0.5, 0.25, (1.0, 2.0), 1e-4)
    assert not mac.check_command(msgspec.structs.replace(c, **change))


def test_tags_are_bound_to_world_robot_key_and_kind() -> None:
    c = auth.BindingMac(KEY, "w", 3).sign_command(7, 0.5, 0.25, (1.0, 2.0), 1e-4)
    for other in (
        auth.BindingMac(KEY, "w", 4),
        auth.BindingMac(KEY, "w2", 3),
        auth.BindingMac(bytes(32), "w", 3),
    ):
        assert not other.check_command(c)
    mac = auth.BindingMac(KEY, "w", 3)
    s = mac.sign_scan(7, 0.35, (1.0, 2.0, 0.5), [4.0] * 16)
    assert mac.check_scan(s)
    assert not mac.check_scan(msgspec.structs.replace(s, ranges=[4.0] * 15 + [0.3]))
    assert not mac.check_scan(msgspec.structs.replace(s, tick=8))
    # a scan's tag is never a command's, even over the same numbers
    assert s.mac != mac.command(7, 0.35, 1.0, (2.0, 0.5), 4.0)


def test_finished_verifies_only_under_the_robots_own_key() -> None:
    mac0, mac1 = auth.BindingMac(KEY, "w", 0), auth.BindingMac(bytes(32), "w", 1)
    f = msg.Finished(9, 0.45, True, "all_done", {0: mac0.finished(9, 0.45, True, "all_done")})
    assert mac0.check_finished(f, 0)
    assert not mac1.check_finished(f, 1)  # no tag for robot 1 in it
    assert not mac0.check_finished(msgspec.structs.replace(f, reason="max_time"), 0)
    assert not mac0.check_finished(msg.Finished(9, 0.45, True, "all_done"), 0)  # a forged one


def test_fleet_key_wraps_and_tags_the_task_exchange(tmp_path: Path) -> None:
    f = tmp_path / "fleet.key"
    f.write_text("00" * 32 + "\n")
    with pytest.raises(ValueError, match="readable by others"):
        f.chmod(0o644)
        auth.FleetKey.from_file(f)
    f.chmod(0o600)
    fleet = auth.FleetKey.from_file(f)
    nonce = bytes(16)
    wrapped = fleet.wrap("w", 1, nonce, KEY)
    assert wrapped != KEY and len(wrapped) == 32
    assert fleet.unwrap("w", 1, nonce, wrapped) == KEY
    assert fleet.unwrap("w", 1, b"\x01" * 16, wrapped) != KEY  # another query's nonce
    other = auth.FleetKey(b"x" * 32)
    assert other.unwrap("w", 1, nonce, wrapped) != KEY
    assert fleet.query_tag("w", 1, nonce, b"") != other.query_tag("w", 1, nonce, b"")
    short = tmp_path / "short.key"
    short.write_text("abc")
    short.chmod(0o600)
    with pytest.raises(ValueError, match="at least 16 bytes"):
        auth.FleetKey.from_file(short)


# --- the binding table ------------------------------------------------------------------


class _Keys:
    """Deterministic fresh keys: 1, 2, 3, ... (each 32 bytes)."""

    def __init__(self) -> None:
        self.n = 0

    def __call__(self) -> bytes:
        self.n += 1
        return bytes([self.n]) * 32


def _table(fleet: auth.FleetKey | None = None) -> Bindings:
    return Bindings("w", [0, 1], fleet, grace=5.0, hold=5.0, lease=10.0, new_key=_Keys())


def _q(n: int = 0) -> msg.TaskQuery:
    return msg.TaskQuery(bytes([n]) * 16)


def _cmd(b: Bindings, i: int, tick: int) -> msg.Command:
    return b.table[i].mac.sign_command(tick, 0.5, 0.5, (0.0, 0.0), 1e-4)


def test_first_valid_command_makes_a_reservation_live() -> None:
    b = _table()
    g = b.request(0, _q(1), now=0.0)
    assert isinstance(g, Grant) and not g.kept and g.binding.state is State.RESERVED
    assert b.live == set()
    assert b.command(0, _cmd(b, 0, 0), now=0.1) is Verdict.JOINED
    assert b.live == {0}
    assert b.command(0, _cmd(b, 0, 1), now=0.2) is Verdict.FRESH
    assert b.command(0, _cmd(b, 0, 1), now=0.3) is Verdict.OLD  # a replay refreshes nothing
    forged = msg.Command(2, 0.5, 0.5, (0.0, 0.0), 1e-4, b"\x00" * 16)
    assert b.command(0, forged, now=0.3) is Verdict.BAD_MAC
    assert b.command(1, _cmd(b, 0, 2), now=0.3) is Verdict.BAD_MAC  # robot 1 is unbound


def test_a_reservation_is_its_requesters_for_the_grace_period() -> None:
    b = _table()
    b.request(0, _q(1), now=0.0)
    r = b.request(0, _q(2), now=4.9)  # the start-up window: someone else asks
    assert isinstance(r, Refusal) and r.code == "reserved"
    g = b.request(0, _q(2), now=5.0)  # never commanded for 5 s: the reservation lapses
    assert isinstance(g, Grant) and g.binding.key == bytes([2]) * 32


def test_a_live_binding_is_never_replaced_and_a_lost_one_is_held() -> None:
    b = _table()
    b.request(0, _q(1), now=0.0)
    first = b.table[0]
    b.command(0, _cmd(b, 0, 0), now=1.0)
    for t in (1.0, 60.0):  # live: refused however long it has been
        r = b.request(0, _q(2), now=t)
        assert isinstance(r, Refusal) and r.code == "live" and "already running" in r.reason
    b.command(0, _cmd(b, 0, 1), now=60.0)
    assert b.token_down(0) and b.live == set() and first.state is State.LOST
    r = b.request(0, _q(3), now=64.9)  # 4.9 s after its last valid command
    assert isinstance(r, Refusal) and r.code == "held"
    # its own agent comes back (a cut link): its next valid command revives it
    assert b.command(0, first.mac.sign_command(2, 0.0, 0.0, (0.0, 0.0), 0.0), 64.95) is (
        Verdict.JOINED
    )
    b.token_down(0)
    g = b.request(0, _q(3), now=70.0)  # 5.05 s after: the next requester wins
    assert isinstance(g, Grant) and g.binding is not first
    # the old key's commands now fail
    assert b.command(0, first.mac.sign_command(3, 0.0, 0.0, (0.0, 0.0), 0.0), 70.1) is (
        Verdict.BAD_MAC
    )


def test_silence_for_the_lease_loses_a_robot_whatever_its_token() -> None:
    b = _table()
    b.request(0, _q(1), now=0.0)
    b.command(0, _cmd(b, 0, 0), now=1.0)
    assert not b.silent(0, now=10.9)  # 9.9 s after its last valid command
    assert b.silent(0, now=11.0) and b.live == set()
    assert not b.silent(0, now=20.0)  # lost once


def test_the_holders_proof_keeps_its_binding() -> None:
    b = _table()
    b.request(0, _q(1), now=0.0)
    first = b.table[0]
    b.command(0, _cmd(b, 0, 0), now=0.1)
    nonce = bytes([9]) * 16
    g = b.request(0, msg.TaskQuery(nonce, first.mac.proof(nonce)), now=0.2)
    assert isinstance(g, Grant) and g.kept and g.binding is first
    wrong = b.request(0, msg.TaskQuery(nonce, b"\x00" * 16), now=0.2)
    assert isinstance(wrong, Refusal) and wrong.code == "live"


def test_with_a_fleet_key_only_tagged_queries_bind_and_replays_get_nothing_new() -> None:
    fleet = auth.FleetKey(b"f" * 32)
    b = _table(fleet)
    nonce = bytes([1]) * 16
    r = b.request(0, msg.TaskQuery(nonce), now=0.0)  # a stranger without the key
    assert isinstance(r, Refusal) and r.code == "unauthenticated"
    assert b.table == {}
    q = msg.TaskQuery(nonce, b"", fleet.query_tag("w", 0, nonce, b""))
    g = b.request(0, q, now=0.0)
    assert isinstance(g, Grant)
    # the same query replayed (it beat the agent's own, say): the same reservation again
    again = b.request(0, q, now=0.1)
    assert isinstance(again, Grant) and again.binding is g.binding
    b.command(0, _cmd(b, 0, 0), now=0.2)
    r = b.request(0, q, now=0.3)  # replayed once the binding is live
    assert isinstance(r, Refusal) and r.code == "replayed"
    # a tag for robot 0 is not one for robot 1
    r = b.request(1, q, now=0.3)
    assert isinstance(r, Refusal) and r.code == "unauthenticated"


def test_finished_carries_one_tag_per_bound_robot() -> None:
    b = _table()
    b.request(1, _q(1), now=0.0)
    macs = b.finished_macs(9, 0.45, False, "max_time")
    assert list(macs) == [1]
    f = msg.Finished(9, 0.45, False, "max_time", macs)
    assert b.table[1].mac.check_finished(f, 1)


def test_a_reply_tag_survives_the_trip_through_msgpack() -> None:
    """The world tags the Task as the agent decodes it: an int where a float is due (1 for
    1.0) would otherwise encode differently on the two sides."""
    fleet = auth.FleetKey(b"f" * 32)
    # ints where floats are due, as a careless world would send them
    sent = msg.Task(1, (0, 0, 0), (5, 5), 1, 1, 1, [], 4, 1, 1, "t", binding_key=KEY)
    assert msg.encode(sent) != msg.encode(msg.decode(msg.encode(sent), msg.Task))  # the pitfall
    canonical = msg.decode(msg.encode(sent), msg.Task)
    tagged = msgspec.structs.replace(canonical, auth=fleet.reply_tag("w", 1, bytes(16), canonical))
    got = msg.decode(msg.encode(tagged), msg.Task)
    assert auth.same(got.auth, fleet.reply_tag("w", 1, bytes(16), got))
