"""Shared fixtures: real processes in their own sessions, always stopped by group."""

from __future__ import annotations

import os
import random
from collections.abc import Iterator
from pathlib import Path

import pytest

from vtpc.tools.launch.procs import Proc, free_port, script


@pytest.fixture
def seed() -> int:
    """A random seed printed with the test so a failure can be replayed."""
    s = int(os.environ.get("VTPC_TEST_SEED", random.randrange(1 << 30)))
    print(f"VTPC_TEST_SEED={s}")
    return s


class Launcher:
    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.procs: list[Proc] = []
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"

    def start(self, name: str, *argv: str) -> Proc:
        pr = Proc(name, [script(argv[0]), *argv[1:]], self.tmp / f"{name}.log")
        self.procs.append(pr)
        return pr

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
        for pr in reversed(self.procs):
            pr.stop()


@pytest.fixture
def launcher(tmp_path: Path) -> Iterator[Launcher]:
    la = Launcher(tmp_path)
    try:
        yield la
    finally:
        la.stop_all()
