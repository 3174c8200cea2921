"""Shared fixtures: real processes in their own sessions (the launcher's ``Fleet``), always
stopped by group; and ``wait_for``, the one way a test waits for something to happen."""

from __future__ import annotations

import multiprocessing
import os
import random
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, TypeVar

import pytest

from vtpc.tools.launch import inproc
from vtpc.tools.launch.fleet import Fleet, FleetSpec, Member
from vtpc.tools.launch.procs import Proc, free_port, wait_all
from vtpc.world.scenario import load
from vtpc.world.scenario_types import Scenario

T = TypeVar("T")


def wait_for(
    predicate: Callable[[], T],
    timeout: float,  # [s]
    what: str | Callable[[], str] = "the condition",
    poll: float = 0.01,  # [s]
) -> T:
    """Poll ``predicate`` until it returns a truthy value, and return that value; fail the
    test after ``timeout`` naming ``what`` (a callable is read then, e.g. a process's log).
    Tests wait on an outcome, never for a fixed time; an assertion inside ``predicate``
    (a process that died) ends the wait at once."""
    deadline = time.monotonic() + timeout
    while not (value := predicate()):
        if time.monotonic() > deadline:
            pytest.fail(f"not within {timeout} s: {what() if callable(what) else what}")
        time.sleep(poll)  # the poll interval, not a synchronisation
    return value


def small_fig13(tmp: Path) -> str:
    """Fig. 13's room and robots with goals 2.8 m away (both reach them in 141 ticks), as
    a TOML file in ``tmp``: a short real run where the crossing's length proves nothing."""
    text = load("fig13_crossing").source
    for old, new in (
        ("max_time = 120.0", "max_time = 20.0"),
        ("goal = [17.5, 17.5]", "goal = [4.5, 4.5]"),
        ("goal = [17.0, 3.0]", "goal = [4.0, 16.0]"),
    ):
        assert old in text
        text = text.replace(old, new)
    path = tmp / "small.toml"
    path.write_text(text)
    return str(path)


def inproc_runs(scenarios: Sequence[Scenario]) -> list[dict[str, Any]]:
    """``inproc.run`` of each scenario (its default planners), as many at a time as the
    machine has cores, each in a worker process of its own (spawned, not forked: the test
    process may hold Zenoh's threads); the results in order. A run is a function of its
    scenario alone, wherever it runs."""
    ctx = multiprocessing.get_context("spawn")
    workers = max(1, min(len(scenarios), os.cpu_count() or 1))
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        return list(pool.map(inproc.run, scenarios))


@pytest.fixture
def seed() -> int:
    """A random seed printed with the test so a failure can be replayed."""
    s = int(os.environ.get("VTPC_TEST_SEED", random.randrange(1 << 30)))
    print(f"VTPC_TEST_SEED={s}")
    return s


class Launcher:
    """The processes a test starts, in a ``Fleet`` (logs in the test's folder; the fixture
    stops them all together: ``Fleet.stop``), and the argv of a world and its agents on a
    free loopback port."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.fleet = Fleet(FleetSpec(tmp))
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"

    @property
    def procs(self) -> list[Proc]:
        """Every process started (tests add their own, or keep only some)."""
        return self.fleet.procs

    @procs.setter
    def procs(self, procs: list[Proc]) -> None:
        self.fleet.procs[:] = procs

    def start(self, name: str, *argv: str) -> Proc:
        """Start console script ``argv[0]`` with its arguments; its log is TMP/NAME.log."""
        return self.fleet.launch(Member(name, argv))

    def world(self, scenario: str, *extra: str, record: Path | None = None) -> Proc:
        args = ["vtpc-world", "--scenario", scenario, "--listen", self.endpoint, *extra]
        if record is not None:
            args += ["--record", str(record)]
        return self.start("world", *args)

    def agent(self, ids: str, *extra: str) -> Proc:
        return self.start(
            f"agent-{ids}", "vtpc-agent", "--id", ids, "--connect", self.endpoint, *extra
        )

    def log(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text(errors="replace")

    def stop_all(self) -> None:
        self.fleet.stop()


@pytest.fixture
def launcher(tmp_path: Path) -> Iterator[Launcher]:
    la = Launcher(tmp_path)
    try:
        yield la
    finally:
        la.stop_all()


def run_fig13(la: Launcher, out: Path) -> None:
    """Fig. 13 in lockstep: vtpc-world recording to ``out`` and vtpc-agent --id 0 and --id 1
    connected to it; asserts the world and both agents exit 0, the agents by themselves
    within 5 s of the world's Finished."""
    world = la.world("fig13_crossing", record=out)
    a0 = la.agent("0")
    a1 = la.agent("1")
    assert world.wait(120) == 0, la.log("world")
    assert wait_all([a0, a1], 5.0), "agents did not exit after the world finished"
    assert a0.wait() == 0 and a1.wait() == 0


@pytest.fixture(scope="session")
def fig13_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The record folder of one uninterrupted ``run_fig13``, made once for the session: the
    reference run tests/test_e2e.py checks and that other runs (routed, a second one) are
    compared with tick by tick."""
    tmp = tmp_path_factory.mktemp("fig13")
    la = Launcher(tmp)
    try:
        run_fig13(la, tmp / "run")
    finally:
        la.stop_all()
    return tmp / "run"
