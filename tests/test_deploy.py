"""deployments/: the configs Zenoh reads, the launch manifest, and vtpc-router in a real run.

The multi-host runs (network namespaces) are in test_netns.py, the secure profile's TLS,
authentication and access control in test_secure.py.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
from functools import partial
from pathlib import Path
from typing import Any

import pytest
import zenoh

from tests.conftest import wait_for
from vtpc.protocol import keys
from vtpc.tools.launch import manifest, router
from vtpc.tools.launch.procs import Proc, free_port

DEPLOY = Path(__file__).resolve().parents[1] / "deployments"
CONFIGS = sorted(DEPLOY.rglob("*.json5"))
MODES = {
    "world-router.json5": "router",
    "site-router.json5": "router",
    "agent-client.json5": "client",
    "secure/router.json5": "router",
    "secure/world.json5": "client",
    "secure/agent.json5": "client",
}


def test_every_config_is_listed() -> None:
    assert sorted(str(p.relative_to(DEPLOY)) for p in CONFIGS) == sorted(MODES)


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: str(p.relative_to(DEPLOY)))
def test_config_parses_with_zenoh(path: Path) -> None:
    conf = zenoh.Config.from_file(str(path))

    def get(key: str) -> object:
        return json.loads(conf.get_json(key))

    assert get("mode") == MODES[str(path.relative_to(DEPLOY))]
    assert get("scouting/multicast/enabled") is False  # endpoints are explicit
    if get("mode") == "client":
        assert get("connect/endpoints"), "a client must name its router"
    else:
        assert get("listen/endpoints")
    # the lease is written out, equal everywhere (it bounds how long a cut link is survived)
    assert get("transport/link/tx/lease") == 10000


def _acl() -> dict[str, Any]:
    conf = zenoh.Config.from_file(str(DEPLOY / "secure" / "router.json5"))
    acl: dict[str, Any] = json.loads(conf.get_json("access_control"))
    return acl


def _allowed(acl: dict[str, Any], cn: str, message: str, flow: str, key: str) -> bool:
    """What the secure router's ACL grants the certificate named ``cn`` for ``message`` on
    ``key``, read the way Zenoh reads it: an allow rule of one of its subject's policies, the
    message and flow listed, and a rule key expression that includes the key (default deny,
    no deny rules)."""
    subjects = {s["id"] for s in acl["subjects"] if cn in s.get("cert_common_names", [])}
    rules = {r["id"]: r for r in acl["rules"]}
    for pol in acl["policies"]:
        if not subjects & set(pol["subjects"]):
            continue
        for rid in pol["rules"]:
            r = rules[rid]
            if (
                r["permission"] == "allow"
                and message in r["messages"]
                and flow in r.get("flows", ["ingress", "egress"])
                and any(zenoh.KeyExpr(ke).includes(zenoh.KeyExpr(key)) for ke in r["key_exprs"])
            ):
                return True
    return False


def test_secure_acl_grants_each_robot_its_own_keys_only() -> None:
    acl = _acl()
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert all(r["permission"] == "allow" for r in acl["rules"])
    for w in ("default", "site-b"):
        for k, other in ((0, 1), (1, 0)):
            ok = partial(_allowed, acl, f"robot{k}")
            # what the agent of robot k does (agents/node.py), key by key from protocol/keys
            assert ok("put", "ingress", keys.cmd(w, k))
            assert ok("put", "ingress", keys.trace(w, k))
            assert ok("declare_subscriber", "ingress", keys.scan(w, k))
            assert ok("put", "egress", keys.scan(w, k))
            assert ok("declare_subscriber", "ingress", keys.events(w))
            assert ok("put", "egress", keys.events(w))
            assert ok("query", "ingress", keys.task(w, k))
            assert ok("reply", "egress", keys.task(w, k))
            assert ok("liveliness_token", "ingress", keys.agent_token(w, k))
            assert ok("liveliness_query", "ingress", keys.agent_token(w, k))
            assert ok("declare_liveliness_subscriber", "ingress", keys.world_token(w))
            assert ok("liveliness_token", "egress", keys.world_token(w))
            # ... and nothing of the other robot's, nor the world's outputs
            for key in (
                keys.cmd(w, other),
                keys.trace(w, other),
                keys.scan(w, other),
                keys.scan(w, k),
                keys.state(w),
                keys.events(w),
            ):
                assert not ok("put", "ingress", key), key
            for key in (keys.scan(w, other), keys.state(w), keys.all_cmds(w), keys.all_scans(w)):
                assert not ok("declare_subscriber", "ingress", key), key
                assert not ok("put", "egress", key.replace("*", str(other))), key
            assert not ok("query", "ingress", keys.task(w, other))
            assert not ok("query", "ingress", keys.scenario(w))
            assert not ok("liveliness_token", "ingress", keys.agent_token(w, other))
            assert not ok("liveliness_token", "ingress", keys.world_token(w))
            assert not ok("declare_queryable", "ingress", keys.task(w, k))
    # observers watch and never write; the world may do everything under vtpc
    assert _allowed(acl, "viz", "declare_subscriber", "ingress", keys.state("default"))
    assert _allowed(acl, "viz", "query", "ingress", keys.scenario("default"))
    assert not _allowed(acl, "viz", "query", "ingress", keys.task("default", 0))
    assert not _allowed(acl, "viz", "put", "ingress", keys.cmd("default", 0))
    assert _allowed(acl, "world", "put", "ingress", keys.scan("default", 3))
    assert not _allowed(acl, "nobody", "put", "ingress", keys.cmd("default", 0))


# --- the launch manifest --------------------------------------------------------------------


def test_fleet_manifest_gives_each_host_its_exact_commands() -> None:
    cmds = manifest.commands(manifest.load(DEPLOY / "fleet.toml"))
    assert cmds == {
        "world-host": [
            [
                "vtpc-world",
                "--scenario",
                "fig13_crossing",
                "--world",
                "default",
                "--clock",
                "lockstep",
                "--step-timeout",
                "2.0",
                "--mode",
                "router",
                "--zenoh-config",
                "deployments/world-router.json5",
                "--listen",
                "tcp/192.0.2.10:7447",
                "--record",
                "runs/fleet",
            ],
        ],
        "site-b-gw": [
            [
                "vtpc-router",
                "--config",
                "deployments/site-router.json5",
                "--listen",
                "tcp/192.0.2.20:7447",
                "--connect",
                "tcp/192.0.2.10:7447",
            ],
        ],
        "robot-a": [
            [
                "vtpc-agent",
                "--id",
                "0",
                "--world",
                "default",
                "--mode",
                "client",
                "--zenoh-config",
                "deployments/agent-client.json5",
                "--connect",
                "tcp/192.0.2.10:7447",
            ],
        ],
        "robot-b": [
            [
                "vtpc-agent",
                "--id",
                "1",
                "--world",
                "default",
                "--mode",
                "client",
                "--zenoh-config",
                "deployments/agent-client.json5",
                "--connect",
                "tcp/192.0.2.20:7447",
            ],
        ],
    }


def test_manifest_print_lists_every_host_or_one(capsys: pytest.CaptureFixture[str]) -> None:
    assert manifest.main_manifest(DEPLOY / "fleet.toml") == 0
    lines = capsys.readouterr().out.splitlines()
    assert [x for x in lines if x.startswith("#")] == [
        "# world-host",
        "# site-b-gw",
        "# robot-a",
        "# robot-b",
    ]
    assert lines[1].startswith("vtpc-world --scenario fig13_crossing ")
    assert manifest.main_manifest(DEPLOY / "fleet.toml", host="robot-b") == 0
    assert capsys.readouterr().out.splitlines() == [
        "# robot-b",
        "vtpc-agent --id 1 --world default --mode client --zenoh-config "
        "deployments/agent-client.json5 --connect tcp/192.0.2.20:7447",
    ]


_BASE = """
[world]
host = "w"
scenario = "fig13_crossing"
[[agents]]
host = "a"
ids = "0"
connect = ["tcp/127.0.0.1:7447"]
"""


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (_BASE.replace('ids = "0"', 'idz = "0"'), "$.agents[0]"),  # typo: unknown field
        (_BASE.replace('host = "a"', 'host = "a"\nmode = "bridge"'), "$.agents[0].mode"),
        (
            _BASE + '[[agents]]\nhost = "b"\nids = "0-1"\nconnect = ["tcp/x:1"]\n',
            "robot 0 is already hosted by $.agents[0] (host a)",
        ),
        (_BASE.replace('connect = ["tcp/127.0.0.1:7447"]', ""), "give `connect`"),
        (_BASE.replace('ids = "0"', 'ids = "0,x"'), "$.agents[0].ids"),
        ('world_name = "a/b"\n' + _BASE, "$.world_name"),
        ("[world\n", "not valid TOML"),
    ],
)
def test_bad_manifests_name_the_field(tmp_path: Path, text: str, needle: str) -> None:
    f = tmp_path / "m.toml"
    f.write_text(text)
    with pytest.raises(manifest.ManifestError, match=re.escape(needle)) as e:
        manifest.load(f)
    assert str(e.value).startswith(f"{f}: ")


def test_manifest_must_host_every_robot_of_the_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = tmp_path / "m.toml"
    f.write_text(_BASE)  # fig13 has robots 0 and 1; only 0 has a host
    assert manifest.main_manifest(f) == 2
    assert "robots 1 of fig13_crossing have no agent host" in capsys.readouterr().err
    f.write_text(_BASE.replace('ids = "0"', 'ids = "0-2"'))
    assert manifest.main_manifest(f) == 2
    assert "agents for robots 2 that fig13_crossing does not have" in capsys.readouterr().err
    f.write_text(_BASE.replace('ids = "0"', 'ids = "0-1"'))
    assert manifest.main_manifest(f, host="nope", run=True) == 2
    assert "no host 'nope'; it has w, a" in capsys.readouterr().err


# --- vtpc-router ----------------------------------------------------------------------------


def test_router_runs_until_sigterm_and_bad_configs_are_one_line(tmp_path: Path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    pr = Proc(
        "router",
        [*router.command(), "--config", str(DEPLOY / "world-router.json5"), "--listen", ep],
        tmp_path / "router.log",
    )
    try:

        def up() -> bool:
            assert pr.poll() is None, (tmp_path / "router.log").read_text()
            return "up: zid" in (tmp_path / "router.log").read_text()

        wait_for(up, 60, "the router's up line", poll=0.05)
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps([ep]))
        with zenoh.open(conf) as s:  # a client gets a session through it
            assert s.info.routers_zid()
        pr.signal(signal.SIGTERM)
        assert pr.wait(10) == 143  # 128 + SIGTERM
    finally:
        pr.stop()
    log = (tmp_path / "router.log").read_text()
    assert f"listening on {ep}" in log and "session opened: client" in log and "stopped" in log
    for argv, needle in (
        (["--config", str(tmp_path / "nope.json5")], "--config "),
        (["--cfg", "nocolon"], "expected KEY:VALUE"),
    ):
        r = subprocess.run([*router.command(), *argv], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr


# --- a real run through two routers, launched from a manifest ------------------------------


def _trajectory(path: Path) -> list[dict[str, Any]]:
    return [json.loads(x) for x in path.read_text().splitlines()]


def test_manifest_run_fig13_through_two_routers_matches_a_direct_run(
    fig13_run: Path, tmp_path: Path
) -> None:
    """One host ("local") running the fleet.toml topology on loopback: vtpc-router A
    (world-router.json5), the world as a client of A, site router B (site-router.json5)
    connected to A, agent 0 a client of A and agent 1 a client of B — every message crosses
    one or two routers. Lockstep: the trajectory is bit-identical to a direct run (agents
    connected to the world itself), hops and all."""
    pa, pb = free_port(), free_port()
    a, b = f"tcp/127.0.0.1:{pa}", f"tcp/127.0.0.1:{pb}"
    out = tmp_path / "routed"
    client = str(DEPLOY / "agent-client.json5")
    (tmp_path / "m.toml").write_text(f"""
[world]
host = "local"
scenario = "fig13_crossing"
mode = "client"
config = "{client}"
connect = ["{a}"]
record = "{out}"
[[routers]]
host = "local"
config = "{DEPLOY / "world-router.json5"}"
listen = ["{a}"]
[[routers]]
host = "local"
config = "{DEPLOY / "site-router.json5"}"
listen = ["{b}"]
connect = ["{a}"]
[[agents]]
host = "local"
ids = "0"
config = "{client}"
connect = ["{a}"]
[[agents]]
host = "local"
ids = "1"
config = "{client}"
connect = ["{b}"]
""")
    logs = tmp_path / "logs"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "vtpc.tools.launch.manifest",
            str(tmp_path / "m.toml"),
            "--host",
            "local",
            "--out",
            str(logs),
        ],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert run.returncode == 0, run.stdout + run.stderr + (logs / "world.log").read_text()
    assert [x.split(": ")[2].split()[0] for x in run.stdout.splitlines()] == [
        "router",
        "router-2",
        "world",
        "agent-0",
        "agent-1",
    ]
    m = json.loads((out / "metrics.json").read_text())
    assert m["all_reached"] and m["collisions"] == 0 and m["finish_reason"] == "all_done"
    assert all(r["missed_ticks"] == 0 for r in m["robots"])
    site = (logs / "router-2.log").read_text()
    assert "session opened: router" in site and "session opened: client" in site

    # the direct run (world listening, agents connected to it): conftest's fig13_run
    assert _trajectory(out / "trajectory.jsonl") == _trajectory(fig13_run / "trajectory.jsonl")
