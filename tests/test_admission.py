"""Command admission (world/admission.py), pure: one test per reject kind, in the order the
checks run, and the accepts."""

from __future__ import annotations

import math

import msgspec
import pytest

from vtpc.protocol import auth, keys
from vtpc.protocol import messages as msg
from vtpc.world.admission import Accept, Reject, admit
from vtpc.world.bindings import Bindings, Grant

KEY = bytes(range(32))
IDS = [0, 5]  # robot ids; robot 5 is index 1
INDEX = {rid: i for i, rid in enumerate(IDS)}
CMD_KEY = keys.cmd("default", 5)


def _bound() -> tuple[Bindings, auth.BindingMac]:
    """Bindings in which robot 5 is reserved for the holder of KEY (no command yet)."""
    b = Bindings("default", IDS, new_key=lambda: KEY)
    grant = b.request(1, msg.TaskQuery(bytes(16)), now=0.0)
    assert isinstance(grant, Grant)
    return b, grant.binding.mac


def _cmd(mac: auth.BindingMac, tick: int, v_right: float = 0.5) -> bytes:
    return msg.encode(mac.sign_command(tick, v_right, 0.4, (1.0, 2.0), 0.001))


def _admit(
    b: Bindings,
    data: bytes,
    *,
    key: str = CMD_KEY,
    size: int | None = None,
    lockstep: bool = True,
    answered: frozenset[int] = frozenset(),
    newest: dict[int, msg.Command] | None = None,
    resent: dict[int, set[int]] | None = None,
) -> Accept | Reject:
    return admit(
        key,
        data,
        len(data) if size is None else size,
        index=INDEX,
        bindings=b,
        tick=3,  # the world's
        lockstep=lockstep,
        answered=answered,
        newest=newest or {},
        now=1.0,
        resent=resent,
    )


def test_the_first_valid_command_is_kept_and_makes_its_binding_live() -> None:
    b, mac = _bound()
    first = _admit(b, _cmd(mac, 3))
    assert first == Accept(1, mac.sign_command(3, 0.5, 0.4, (1.0, 2.0), 0.001), joined=1)
    assert b.live == {1}
    b2, mac2 = _bound()
    _admit(b2, _cmd(mac2, 2, v_right=0.1), lockstep=False)  # joins (realtime: tick 2 is fine)
    again = _admit(b2, _cmd(mac2, 3), lockstep=False)  # live already: kept, no second join
    assert isinstance(again, Accept) and again.index == 1 and again.joined is None


@pytest.mark.parametrize(
    "key", [keys.cmd("default", 9), "vtpc/@v1/default/robot/x/cmd", "vtpc/@v1/default/robot"]
)
def test_unknown_robot(key: str) -> None:
    b, mac = _bound()
    assert _admit(b, _cmd(mac, 3), key=key) == Reject("unknown_robot", key)


def test_oversized_is_never_read() -> None:
    b, _ = _bound()
    got = _admit(b, b"", size=msg.MAX_PAYLOAD + 1)  # the shell copies nothing that large
    assert got == Reject("oversized", "robot 5: 1048577 bytes > 1048576")


def test_undecodable() -> None:
    b, _ = _bound()
    got = _admit(b, b"\xc1")  # 0xc1: the one byte msgpack never uses
    assert isinstance(got, Reject) and got.kind == "undecodable" and got.joined is None


def test_wrong_shape() -> None:
    b, _ = _bound()
    got = _admit(b, msgspec.msgpack.encode({"tick": 3}))
    assert isinstance(got, Reject) and got.kind == "wrong_shape"
    assert got.detail.startswith("wrong_shape: Expected `array`, got `object`")


def test_bad_mac_leaves_the_binding_as_it_was() -> None:
    b, _ = _bound()
    stranger = auth.BindingMac(bytes(32), "default", 5)
    got = _admit(b, _cmd(stranger, 3))
    assert got == Reject("bad_mac", "robot 5: a command without its binding's tag")
    assert b.live == set()


def test_non_finite_is_dropped_but_its_valid_tag_still_joins() -> None:
    b, mac = _bound()
    got = _admit(b, _cmd(mac, 3, v_right=math.nan))
    assert got == Reject("non_finite", "robot 5", joined=1)
    assert b.live == {1}


def test_future_tick() -> None:
    b, mac = _bound()
    got = _admit(b, _cmd(mac, 4))
    assert got == Reject("future_tick", "robot 5 tick 4 at world tick 3", joined=1)


def test_stale_tick_lockstep_wants_this_tick() -> None:
    b, mac = _bound()
    assert _admit(b, _cmd(mac, 2)) == Reject("stale_tick", "robot 5 tick 2 at 3", joined=1)


def test_stale_tick_realtime_wants_newer_than_the_newest() -> None:
    b, mac = _bound()
    newest = {1: mac.sign_command(3, 0.5, 0.4, (1.0, 2.0), 0.001)}
    got = _admit(b, _cmd(mac, 3), lockstep=False, newest=newest)
    assert got == Reject("stale_tick", "robot 5 tick 3 after 3", joined=1)
    older = {1: mac.sign_command(1, 0.5, 0.4, (1.0, 2.0), 0.001)}
    assert isinstance(_admit(b, _cmd(mac, 2), lockstep=False, newest=older), Accept)


def test_duplicate_in_lockstep() -> None:
    b, mac = _bound()
    cmd = _cmd(mac, 3)
    assert isinstance(_admit(b, cmd), Accept)
    # the same command again (a replay: the binding takes it as old, it joins nothing)
    assert _admit(b, cmd, answered=frozenset({1})) == Reject("duplicate", "robot 5 tick 3")


def test_a_second_answer_to_a_scan_sent_again_is_an_echo() -> None:
    """Lockstep re-sent robot 5's (index 1) scan of tick 3, or of tick 2, and the agent
    answered each copy: the later answer is still dropped, marked as the expected echo."""
    b, mac = _bound()
    cmd = _cmd(mac, 3)
    assert isinstance(_admit(b, cmd), Accept)
    again = _admit(b, cmd, answered=frozenset({1}), resent={3: {1}})
    assert again == Reject("duplicate", "robot 5 tick 3", echo=True)
    late = _admit(b, _cmd(mac, 2), resent={2: {1}})  # tick 2's answer, at world tick 3
    assert late == Reject("stale_tick", "robot 5 tick 2 at 3", echo=True)
    # a scan sent once (or another robot's sent again): a duplicate is not an echo
    assert _admit(b, cmd, answered=frozenset({1}), resent={3: {0}}) == Reject(
        "duplicate", "robot 5 tick 3"
    )
