"""Hostile input from a separate Zenoh session while a lockstep run is under way: random
bytes, valid msgpack of the wrong shape, NaN/inf/huge speeds, negative and future ticks,
unknown robots, multi-MB payloads and a flood, on every key and queryable. Nothing crashes,
nothing but a robot's own agent moves it (the tags: tests/test_attacks.py forges them
with sniffed values), every kind of rejection is counted, and the
trajectories equal those of a clean run."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import msgspec
import zenoh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.conftest import Launcher, small_fig13, wait_for
from vtpc.protocol import keys
from vtpc.protocol import messages as msg

floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 50.0]),
)
ticks = st.one_of(st.integers(-(2**63), 2**63 - 1), st.integers(-5, 3000))
commands = st.builds(
    msg.Command,
    ticks,
    floats,
    floats,
    st.tuples(floats, floats),
    floats,
    st.binary(max_size=20),  # a tag of the right size or not, never the right one
).map(msg.encode)
scans = st.builds(
    msg.Scan,
    ticks,
    floats,
    st.tuples(floats, floats, floats),
    st.lists(floats, max_size=20),
    st.binary(max_size=20),
).map(msg.encode)
finishes = st.builds(
    msg.Finished,
    ticks,
    floats,
    st.booleans(),
    st.text(max_size=5),
    st.dictionaries(st.integers(0, 3), st.binary(max_size=20), max_size=3),
).map(msg.encode)
json_like = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**63 - 1) | st.floats() | st.text(),
    lambda c: st.lists(c, max_size=5) | st.dictionaries(st.text(max_size=5), c, max_size=5),
    max_leaves=10,
).map(msgspec.msgpack.encode)
payloads = st.one_of(st.binary(max_size=256), json_like, commands, scans, finishes)


def _collect(n_examples: int) -> list[bytes]:
    out: list[bytes] = []

    @settings(
        max_examples=n_examples,
        database=None,
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(st.lists(payloads, min_size=1, max_size=40))
    def collect(batch: list[bytes]) -> None:
        out.extend(batch)

    collect()
    return out


def _run(la: Launcher, out: Path, attack: bool) -> tuple[dict[str, Any], dict[str, int]]:
    stats = {"sent": 0, "queries": 0}
    junk = _collect(60) if attack else []  # before the run: a lockstep run is over in seconds
    # a short crossing: the flood slows the world ~10x (51 s for the full one's 1015 ticks,
    # 1.5 M messages), and every kind is sent within its first few thousand
    world = la.world(small_fig13(la.tmp), record=out)
    if not attack:
        agents = la.agent("0,1")
    else:
        # 4 MB: Zenoh drops it while it arrives (transport/link/rx/max_message_size); just
        # over MAX_PAYLOAD: Zenoh lets it through and the world drops it unread (oversized)
        big = [
            b"\x00" * (4 << 20),
            msgspec.msgpack.encode([0] * 600_000),
            b"\x00" * (msg.MAX_PAYLOAD + 1),
        ]
        conf = zenoh.Config()
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("connect/endpoints", json.dumps([la.endpoint]))
        w = "default"
        targets = [
            keys.cmd(w, 0),
            keys.cmd(w, 1),
            keys.cmd(w, 99),
            keys.scan(w, 0),
            keys.scan(w, 1),
            keys.events(w),
            keys.state(w),
            keys.trace(w, 0),
            "vtpc/@v1/default/robot/x/cmd",
        ]
        # the session connects to the world once it listens (else Zenoh would retry later),
        # and the agents start once it has heard of the world's command subscriber (the
        # world's clock waits for them): the flood reaches the world from the run's start
        wait_for(lambda: "world 'default' up" in la.log("world"), 60, lambda: la.log("world"))
        with zenoh.open(conf) as session:
            pubs = [session.declare_publisher(k) for k in targets]

            def heard(pub: zenoh.Publisher) -> bool:
                # matching_status is a MatchingStatus (its stub says bool)
                return bool(getattr(pub.matching_status, "matching", False))

            wait_for(lambda: heard(pubs[0]), 30, "the world's command subscriber")
            agents = la.agent("0,1")
            wait_for(lambda: heard(pubs[3]), 30, "agent 0's scan subscriber")
            traj = out / "trajectory.jsonl"
            wait_for(
                lambda: traj.exists() and traj.read_text().count("\n") > 2,
                60,
                lambda: "three ticks recorded:\n" + la.log("world"),
            )

            # one loop, no threads: the attack lasts exactly as long as the run
            qkeys = [keys.task(w, 0), keys.task(w, 1), keys.task(w, 99), keys.scenario(w)]
            i = 0
            while world.poll() is None:
                pubs[i % len(pubs)].put(junk[i % len(junk)])
                if i % 500 == 0:
                    for p in pubs[:3]:
                        p.put(big[(i // 500) % 3])
                if i % 50 == 0 and stats["queries"] < 40:  # every queryable, junk payloads
                    k = stats["queries"]
                    for _ in session.get(qkeys[k % 4], payload=junk[k], timeout=1.0):
                        pass
                    stats["queries"] += 1
                i += 1
                stats["sent"] += 1
            assert world.wait(5) == 0, la.log("world")
    if not attack:
        assert world.wait(90) == 0
    assert agents.wait(10) == 0, la.log("agent-0,1")
    return json.loads((out / "metrics.json").read_text()), stats


def test_hostile_session_changes_nothing(tmp_path: Path) -> None:
    results = {}
    for name, attack in (("clean", False), ("attacked", True)):
        (tmp_path / name).mkdir()
        la = Launcher(tmp_path / name)
        try:
            results[name] = _run(la, tmp_path / f"{name}-run", attack)
            if attack:
                world_log = la.log("world")
        finally:
            la.stop_all()
    (clean, _), (attacked, stats) = results["clean"], results["attacked"]
    assert stats["sent"] > 1000 and stats["queries"] == 40
    assert attacked["all_reached"] and attacked["collisions"] == 0
    rej = attacked["rejected"]
    for kind in ("undecodable", "wrong_shape", "bad_mac", "unknown_robot", "oversized"):
        assert rej.get(kind, 0) > 0, rej
        # logged once per kind, not once per message
        assert world_log.count(f"dropped a message: {kind} ") == 1
    lines = {n: (tmp_path / f"{n}-run" / "trajectory.jsonl").read_text() for n in results}
    assert lines["clean"] == lines["attacked"]  # bit-identical: no robot moved by the attacker
    assert clean["ticks"] == attacked["ticks"]
    # the counters tell attack from noise: a clean run drops none of the hostile kinds (a
    # loaded machine may still make the world re-send a scan and get a command twice)
    assert clean["all_reached"] and clean["collisions"] == 0
    assert set(clean["rejected"]) <= {"duplicate", "stale_tick"}, clean["rejected"]
