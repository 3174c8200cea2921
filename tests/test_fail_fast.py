"""Fail fast and visibly (issue 15, item 6): each failure a user can cause is one line (or a
process's last log lines) with its exit code, at once — with the real vtpc-* processes."""

from __future__ import annotations

import io
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil  # type: ignore[import-untyped]  # psutil ships no type stubs
import pytest

from tests.conftest import Launcher, wait_for
from vtpc.protocol.zenoh_cfg import zenoh_error
from vtpc.tools.launch.fleet import Fleet, FleetSpec, Member
from vtpc.tools.launch.procs import free_port, script
from vtpc.tools.launch.progress import Progress, last_line
from vtpc.tools.launch.run import RunFailed, run_scenario
from vtpc.tools.viz.display import viewer_problem


def _alive(p: psutil.Process) -> bool:
    """Running, not a zombie waiting for a reaper."""
    try:
        return bool(p.status() != psutil.STATUS_ZOMBIE)
    except psutil.NoSuchProcess:
        return False


FOREVER = "import signal\nprint('up', flush=True)\nwhile True:\n    signal.pause()"


def _py(code: str) -> tuple[str, ...]:
    return (sys.executable, "-c", code)


def _run(*argv: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [script(argv[0]), *argv[1:]], capture_output=True, text=True, timeout=120, env=env
    )


# --- the launcher ---------------------------------------------------------------------------


def test_a_failing_member_ends_a_fail_fast_wait_with_its_last_log_lines(tmp_path: Path) -> None:
    world = Member("world", _py(FOREVER), ready="up", role="world")
    agent = Member("agent-0", _py("print('a'); print('boom', flush=True); raise SystemExit(2)"))
    viewer = Member("viz", _py("raise SystemExit(1)"), optional=True)
    with Fleet(FleetSpec(tmp_path, (world, viewer))) as fleet:
        fleet.start()
        wait_for(lambda: fleet["viz"].poll() is not None, 30.0, "the viewer's exit")
        assert fleet.early_exits() == [fleet["viz"]]
        assert fleet.wait(limit=0.3, fail_fast=True) == "limit"  # an optional one may fail
        fleet.launch(agent)
        assert fleet.wait(limit=30, fail_fast=True) == "failed"
        assert fleet.failed is fleet["agent-0"]
        assert fleet.explain(fleet["agent-0"]) == (
            f"agent-0 exited with 2; see {tmp_path / 'agent-0.log'}:\n    a\n    boom"
        )
        assert fleet.wait(limit=0.2) == "limit"  # without fail_fast it waits for the world


def test_an_unknown_planner_fails_the_run_at_once_with_the_agents_line(tmp_path: Path) -> None:
    t0 = time.monotonic()
    # whichever agent gets its task first fails first
    with pytest.raises(RunFailed, match=r"agent-(\d) exited with 2; see .*agent-\1\.log:\n") as e:
        run_scenario("fig13_crossing", tmp_path / "run", planner="nosuch")
    took = time.monotonic() - t0
    assert "vtpc-agent: unknown planner 'nosuch'; known planners: apf, " in str(e.value)
    assert took < 15.0, took  # not the world's 30 s --agent-timeout (~2 s here)


def test_vtpc_run_checks_planners_before_it_starts_anything(tmp_path: Path) -> None:
    t0 = time.monotonic()
    r = _run("vtpc-run", "fig13_crossing", "--planner", "nosuch", "--out", str(tmp_path / "r"))
    assert time.monotonic() - t0 < 10.0
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.startswith("vtpc-run: --planner: unknown planner 'nosuch'; known planners: ")
    assert len(r.stderr.splitlines()) == 1
    assert not (tmp_path / "r").exists()  # nothing was started
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'name = "bad"\nbounds = [0.0, 0.0, 5.0, 5.0]\n[[robots]]\nid = 0\n'
        'start = [1.0, 1.0, 0.0]\ngoal = [4.0, 4.0]\nplanner = "vtcp"\n'
    )
    r = _run("vtpc-scenario", "validate", str(bad))
    assert r.returncode == 1
    assert r.stdout.splitlines() == [
        f"{bad}: $.robots[0].planner: unknown planner 'vtcp'; known planners: "
        + r.stdout.split("known planners: ")[1].strip()
    ]


# --- Zenoh: one line with a hint, exit 2 ----------------------------------------------------

REAL = {  # eclipse-zenoh 1.10's messages, as zenoh.open raised them
    "in use": "Can not create a new TCP listener bound to tcp/127.0.0.1:56757: [127.0.0.1:56757:"
    " Address already in use (os error 98) at /root/.cargo/git/checkouts/zenoh-9c599d5ef3e0480e"
    "/cc83980/io/zenoh-link-commons/src/tcp.rs:61.] at /root/.cargo/git/checkouts/zenoh-9c599d5"
    "ef3e0480e/cc83980/io/zenoh-links/zenoh-link-tcp/src/unicast.rs:338.",
    "unreachable": "Unable to connect to any of [Single(tcp/127.0.0.1:1)]. Timeout! at /root/."
    "cargo/git/checkouts/zenoh-9c599d5ef3e0480e/cc83980/zenoh/src/net/runtime/orchestrator.rs:388.",
}


def test_zenoh_errors_become_one_line_with_a_hint() -> None:
    assert zenoh_error("vtpc-world", REAL["in use"]) == (
        "vtpc-world: cannot open the Zenoh session on tcp/127.0.0.1:56757: the address is in "
        "use; hint: another vtpc-world or router listens there: stop it or pick another port "
        "(--listen tcp/HOST:PORT)"
    )
    line = zenoh_error("vtpc-agent", REAL["unreachable"])
    assert line.startswith(
        "vtpc-agent: cannot open the Zenoh session on tcp/127.0.0.1:1: no router or peer "
        "answered; hint: start the world or router there first"
    )
    odd = zenoh_error("vtpc-viz", "something new at /root/.cargo/x/src/lib.rs:9.")
    assert odd == (
        "vtpc-viz: cannot open the Zenoh session: something new; hint: check --listen, "
        "--connect, --mode and --zenoh-config"
    )


def test_a_port_in_use_and_an_unreachable_router_exit_2_with_one_line() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        ep = f"tcp/127.0.0.1:{s.getsockname()[1]}"
        r = _run("vtpc-world", "--scenario", "fig13_crossing", "--listen", ep)
    assert r.returncode == 2
    assert r.stderr.splitlines() == [
        f"vtpc-world: cannot open the Zenoh session on {ep}: the address is in use; hint: "
        "another vtpc-world or router listens there: stop it or pick another port "
        "(--listen tcp/HOST:PORT)"
    ]
    nobody = f"tcp/127.0.0.1:{free_port()}"
    r = _run(
        "vtpc-agent", "--id", "0", "--mode", "client", "--connect", nobody, "--world-timeout", "1"
    )
    assert r.returncode == 2 and ".rs:" not in r.stderr
    assert r.stderr.splitlines()[-1].startswith(
        f"vtpc-agent: cannot open the Zenoh session on {nobody}: no router or peer answered; hint:"
    )


# --- signals: 128 + the signal, for every process -------------------------------------------


def test_sigterm_exits_143_for_world_agent_and_viewer(launcher: Launcher, tmp_path: Path) -> None:
    world = launcher.world("fig13_crossing")  # robot 1's agent never comes: it holds tick 0
    viz = launcher.start(
        "viz", "vtpc-viz", "--connect", launcher.endpoint, "--out", str(tmp_path / "r.rrd")
    )
    wait_for(lambda: "vtpc-viz: ready" in launcher.log("viz"), 30.0, "the viewer")
    agent = launcher.agent("0")
    wait_for(lambda: "agent 0 is up" in launcher.log("world"), 30.0, "agent 0")
    for p in (agent, viz, world):
        p.signal(signal.SIGTERM)
    assert [p.wait(10) for p in (agent, viz, world)] == [143, 143, 143]


def test_vtpc_run_exits_143_on_sigterm_and_stops_what_it_started(
    launcher: Launcher, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    run = launcher.start("run", "vtpc-run", "fig13_crossing", "--out", str(out))
    wait_for(lambda: last_line(out / "trajectory.jsonl") is not None, 30.0, "the first tick")
    children = psutil.Process(run.pid).children(recursive=True)
    run.signal(signal.SIGTERM)
    # the second signal's moment: vtpc-run is stopping its fleet (a first child has ended)
    wait_for(lambda: not all(map(_alive, children)), 5.0, "a child's end", poll=0.002)
    run.signal(signal.SIGINT)  # an impatient second Ctrl-C changes nothing
    assert run.wait(10) == 143  # the first signal's code
    _gone, alive = psutil.wait_procs(children, timeout=1.0)
    assert not alive, f"left behind: {alive}"
    assert json.loads((out / "metrics.json").read_text())["finish_reason"] == "interrupted"
    assert "Traceback" not in launcher.log("run")


# --- a viewer that cannot open ---------------------------------------------------------------


def test_viewer_problem_names_what_is_missing() -> None:
    assert viewer_problem({}, "linux", "/bin/rerun") == (
        "no display (DISPLAY and WAYLAND_DISPLAY are unset)"
    )
    assert viewer_problem({"DISPLAY": ":0"}, "linux", "/bin/rerun") is None
    assert viewer_problem({"WAYLAND_DISPLAY": "wayland-0"}, "linux", "/bin/rerun") is None
    assert viewer_problem({}, "darwin", "/bin/rerun") is None  # no X11 needed there
    assert viewer_problem({"DISPLAY": ":0"}, "linux", None) == (
        "no Rerun viewer installed (the rerun executable of rerun-sdk)"
    )


def test_viz_without_a_display_is_one_line_and_the_run_goes_on(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.pop("WAYLAND_SOCKET", None)
    out = tmp_path / "run"
    t0 = time.monotonic()
    r = _run("vtpc-run", "fig13_crossing", "--viz", "--out", str(out), env=env)
    took = time.monotonic() - t0
    assert r.returncode == 0, r.stderr
    assert r.stderr.splitlines() == [
        "vtpc-run: --viz: no display (DISPLAY and WAYLAND_DISPLAY are unset): running without "
        "a viewer; --rrd FILE records the run"
    ]
    assert not (out / "logs" / "viz.log").exists()  # no bridge waiting on a dead viewer
    assert took < 60.0
    assert "WARNING" not in (out / "logs" / "world.log").read_text()  # a clean run


# --- the live status line -------------------------------------------------------------------


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_shows_sim_time_robots_reached_and_ticks_per_second(tmp_path: Path) -> None:
    traj = tmp_path / "trajectory.jsonl"
    tick = {"tick": 2, "t": 0.1, "robots": [{"status": "reached"}, {"status": "driving"}]}
    traj.write_text(json.dumps(tick) + "\n" + '{"tick": 3, "t"')  # a torn last line
    term = _Terminal()
    shown = Progress(traj, 120.0, term, every=0.0)
    shown()
    assert term.getvalue() == "\rsim 0.1 / 120 s  robots reached 1/2"
    with traj.open("a") as f:
        f.write(": 0.15}\n" + json.dumps({**tick, "tick": 12, "t": 0.6}) + "\n")
    shown()
    last = term.getvalue().split("\r")[-1]
    assert last.startswith("sim 0.6 / 120 s  robots reached 1/2  ") and last.endswith(" ticks/s")
    shown.close()
    assert term.getvalue().endswith("\r" + " " * len(last) + "\r")  # cleared for the table
    piped = io.StringIO()  # not a terminal: nothing at all
    quiet = Progress(traj, 120.0, piped, every=0.0)
    quiet()
    quiet.close()
    assert piped.getvalue() == ""


def test_a_manifest_world_that_cannot_bind_its_port_says_why_on_the_console(
    tmp_path: Path,
) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        ep = f"tcp/127.0.0.1:{s.getsockname()[1]}"
        man = tmp_path / "fleet.toml"
        man.write_text(
            f'[world]\nhost = "w"\nscenario = "fig13_crossing"\nlisten = ["{ep}"]\n'
            f'[[agents]]\nhost = "a"\nids = "0-1"\nconnect = ["{ep}"]\n'
        )
        r = _run("vtpc-run", "--manifest", str(man), "--host", "w", "--out", str(tmp_path / "w"))
    assert r.returncode == 2, r.stderr  # the world's own exit code
    assert f"vtpc-run: w: world exited with 2; see {tmp_path / 'w' / 'world.log'}:" in r.stderr
    assert f"    vtpc-world: cannot open the Zenoh session on {ep}: the address is in use" in (
        r.stderr
    )
