"""Keys and messages: names validated before they enter a key; codecs round-trip; bad
bytes become a counted ``BadMessage`` kind, never an exception of another type."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import msgspec
import pytest
import zenoh
from hypothesis import given
from hypothesis import strategies as st

from vtpc.protocol import keys, qos
from vtpc.protocol import messages as msg
from vtpc.protocol.zenoh_cfg import add_zenoh_args, config_from_args


def test_keys_follow_design() -> None:
    assert keys.scan("default", 3) == "vtpc/@v1/default/robot/3/scan"
    assert keys.cmd("w-1", 0) == "vtpc/@v1/w-1/robot/0/cmd"
    assert keys.trace("w", 12) == "vtpc/@v1/w/robot/12/trace"
    assert keys.state("w") == "vtpc/@v1/w/state"
    assert keys.events("w") == "vtpc/@v1/w/events"
    assert keys.task("w", 5) == "vtpc/@v1/w/srv/task/5"
    assert keys.scenario("w") == "vtpc/@v1/w/srv/scenario"
    assert keys.world_token("w") == "@vtpc/w/world"
    assert keys.agent_token("w", 7) == "@vtpc/w/agent/7"


@pytest.mark.parametrize("bad", ["*", "**", "a/b", "$x", "", "a b", "w*"])
def test_world_names_are_never_wildcards(bad: str) -> None:
    with pytest.raises(keys.InvalidName, match=f"invalid world name {re.escape(repr(bad))}"):
        keys.scan(bad, 0)


@pytest.mark.parametrize("name", ["robot", "task", "agent", "srv", "cmd", "scan", "world"])
def test_world_names_that_are_key_segments_are_refused_in_one_line(name: str) -> None:
    with pytest.raises(keys.InvalidName, match=f"invalid world name '{name}': it is a segment"):
        keys.check_world(name)


def test_robot_of_reads_the_id_at_its_fixed_place() -> None:
    # a world may be called like a leaf ("scan") no more, but any name still parses right
    assert keys.robot_of("vtpc/@v1/Robot/robot/4/cmd") == 4
    assert keys.robot_of("vtpc/@v1/w/srv/task/12") == 12
    assert keys.robot_of("@vtpc/agent-x/agent/5") == 5
    # (the bug this replaces: the first "robot" segment was taken for the marker)
    assert keys.robot_of("vtpc/@v1/robot/robot/4/cmd") == 4
    assert keys.robot_of("vtpc/@v1/w/robot/4/cmd/x") is None
    assert keys.robot_of("@vtpc/w/agent/*") is None
    assert keys.robot_of("@vtpc/**") is None
    assert keys.robot_of("vtpc/@v1/w/robot/\u0663/cmd") is None  # a non-ASCII digit


@pytest.mark.parametrize("bad", [-1, True, 1.5, "3"])
def test_robot_ids_are_validated(bad: object) -> None:
    with pytest.raises(keys.InvalidName, match="must be a non-negative integer"):
        keys.cmd("w", bad)  # type: ignore[arg-type]


def test_robot_of_parses_only_digits() -> None:
    assert keys.robot_of("vtpc/@v1/w/robot/42/cmd") == 42
    assert keys.robot_of("vtpc/@v1/w/srv/task/3") == 3
    assert keys.robot_of("@vtpc/w/agent/9") == 9
    assert keys.robot_of("vtpc/@v1/w/robot/x/cmd") is None
    assert keys.robot_of("vtpc/@v1/w/robot/-1/cmd") is None
    assert keys.robot_of("vtpc/@v1/w/state") is None


def test_messages_round_trip() -> None:
    s = msg.Scan(7, 0.35, (1.0, 2.0, 0.5), [4.0] * 16)
    assert msg.decode(msg.encode(s), msg.Scan) == s
    c = msg.Command(7, 0.5, 0.25, (3.0, 4.0), 1e-4, b"\x01" * 16)
    assert msg.decode(msg.encode(c), msg.Command) == c
    q = msg.TaskQuery(b"\x02" * 16, b"", b"\x03" * 16)
    assert msg.decode(msg.encode(q), msg.TaskQuery) == q
    for ev in (
        msg.Started(0, 0.0, [0, 1]),
        msg.Reached(3, 0.15, 1),
        msg.Collided(2, 0.1, 0, "robot 1"),
        msg.AgentLost(1, 0.05, 0),
        msg.Finished(9, 0.45, True, "all_done"),
        msg.Finished(9, 0.45, True, "all_done", {0: b"\x00" * 16, 3: b"\x01" * 16}),
    ):
        assert msg.decode(msg.encode(ev), msg.Event) == ev


def test_scan_with_numpy_floats_must_be_converted() -> None:
    # msgspec cannot encode numpy arrays: the shells convert with .tolist()
    import numpy as np

    with pytest.raises(TypeError, match=r"numpy\.ndarray is unsupported"):
        msg.encode(msg.Scan(0, 0.0, (0.0, 0.0, 0.0), np.zeros(16)))  # type: ignore[arg-type]


@given(st.binary(max_size=512))
def test_random_bytes_are_a_bad_message(data: bytes) -> None:
    for typ in (msg.Scan, msg.Command, msg.Task, msg.Event):
        try:
            msg.decode(data, typ)
        except msg.BadMessage as e:
            assert e.kind in ("undecodable", "wrong_shape")


def test_wrong_shape_and_oversize_kinds() -> None:
    with pytest.raises(msg.BadMessage, match="Expected `array`, got `object`") as e:
        msg.decode(msgspec.msgpack.encode({"tick": 1}), msg.Command)
    assert e.value.kind == "wrong_shape"
    with pytest.raises(
        msg.BadMessage, match=f"{msg.MAX_PAYLOAD + 1} bytes > {msg.MAX_PAYLOAD}"
    ) as e:
        msg.decode(b"\x00" * (msg.MAX_PAYLOAD + 1), msg.Command)
    assert e.value.kind == "oversized"


def _args(role: str, *argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    add_zenoh_args(p, role=role)
    return p.parse_args(list(argv))


def test_zenoh_flags_defaults_and_overrides() -> None:
    world = config_from_args(_args("listen"))
    assert world.get_json("listen/endpoints") == '["tcp/127.0.0.1:7447"]'
    assert world.get_json("scouting/multicast/enabled") == "false"
    agent = config_from_args(_args("connect"))
    assert agent.get_json("connect/endpoints") == '["tcp/127.0.0.1:7447"]'
    c = config_from_args(_args("connect", "--mode", "client", "--connect", "tcp/127.0.0.1:9000"))
    assert c.get_json("mode") == '"client"'
    assert c.get_json("connect/endpoints") == '["tcp/127.0.0.1:9000"]'
    with pytest.raises(ValueError, match="KEY:VALUE"):
        config_from_args(_args("connect", "--cfg", "novalue"))


def test_real_time_queue_is_deep_enough_for_a_lockstep_burst(tmp_path: Path) -> None:
    q = "transport/link/tx/queue/size/real_time"
    wait = "transport/link/tx/queue/congestion_control/drop/wait_before_drop"
    c = config_from_args(_args("listen"))
    assert (c.get_json(q), c.get_json(wait)) == ("16", "10000")  # ours, not Zenoh's 2 / 1000
    assert config_from_args(_args("listen", "--cfg", f"{q}:4")).get_json(q) == "4"  # --cfg wins
    # a config file that chose its own value keeps it; one that says nothing gets ours
    own = tmp_path / "own.json5"
    own.write_text("{ transport: { link: { tx: { queue: { size: { real_time: 3 } } } } } }")
    assert config_from_args(_args("listen", "--zenoh-config", str(own))).get_json(q) == "3"
    bare = tmp_path / "bare.json5"
    bare.write_text("{ mode: 'peer' }")
    assert config_from_args(_args("listen", "--zenoh-config", str(bare))).get_json(q) == "16"


def test_a_message_of_the_nonce_protocol_no_longer_decodes() -> None:
    # [tick, v_right, v_left, waypoint, compute_s, nonce]: an int where the tag is due
    old = msgspec.msgpack.encode([7, 0.5, 0.25, [3.0, 4.0], 1e-4, 123456789])
    with pytest.raises(msg.BadMessage, match=r"Expected `bytes`, got `int` - at `\$\[5\]`") as e:
        msg.decode(old, msg.Command)
    assert e.value.kind == "wrong_shape"


def test_zenoh_refuses_messages_above_the_largest_legitimate_one(tmp_path: Path) -> None:
    key = "transport/link/rx/max_message_size"
    limit = (1 << 20) + (64 << 10)  # MAX_PAYLOAD + 64 KiB of key and headers
    assert config_from_args(_args("listen")).get_json(key) == str(limit)  # not Zenoh's 1 GiB
    bare = tmp_path / "bare.json5"
    bare.write_text("{ mode: 'peer' }")
    assert config_from_args(_args("connect", "--zenoh-config", str(bare))).get_json(key) == str(
        limit
    )
    # every deployment config says so itself, the secure profile's included
    deploy = Path(__file__).resolve().parents[1] / "deployments"
    for f in sorted([*deploy.glob("*.json5"), *deploy.glob("secure/*.json5")]):
        assert zenoh.Config.from_file(str(f)).get_json(key) == str(limit), f.name


# DESIGN.md's key table, column QoS: (profile, priority, congestion control, express)
_QOS_TABLE = [
    (qos.SCAN, zenoh.Priority.REAL_TIME, zenoh.CongestionControl.DROP, True),
    (qos.CMD, zenoh.Priority.REAL_TIME, zenoh.CongestionControl.DROP, True),
    (qos.TRACE, zenoh.Priority.DATA_LOW, zenoh.CongestionControl.DROP, False),
    (qos.STATE, zenoh.Priority.DATA, zenoh.CongestionControl.DROP, False),
    (qos.EVENTS, zenoh.Priority.INTERACTIVE_HIGH, zenoh.CongestionControl.BLOCK, False),
]


def test_qos_profiles_are_the_design_table_and_publishers_take_them() -> None:
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    with zenoh.open(conf) as s:
        for profile, priority, congestion, express in _QOS_TABLE:
            assert profile.get("express", False) is express
            pub = s.declare_publisher("vtpc/@v1/test/qos", **profile)
            assert (pub.priority, pub.congestion_control) == (priority, congestion)
            pub.undeclare()
    assert qos.EVENTS["reliability"] == zenoh.Reliability.RELIABLE  # Finished must arrive


def test_a_status_or_finish_reason_outside_its_literal_is_a_wrong_shape() -> None:
    state = msg.WorldState(1, 0.05, [msg.RobotState(0, (0.0, 0.0, 0.0), 0.0, 0.0, "driving")])
    bad = msg.encode(state).replace(b"driving", b"parking")
    where = re.escape("`$.robots[0][4]`")  # robot 0, field 4 (status) of the array-like struct
    with pytest.raises(
        msg.BadMessage, match=f"wrong_shape: Invalid enum value 'parking' - at {where}"
    ):
        msg.decode(bad, msg.WorldState)
    fin = msg.encode(msg.Finished(9, 0.45, True, "max_time")).replace(b"max_time", b"too_long")
    where = re.escape("`$.reason`")
    with pytest.raises(
        msg.BadMessage, match=f"wrong_shape: Invalid enum value 'too_long' - at {where}"
    ):
        msg.decode(fin, msg.Event)
