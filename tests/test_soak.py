"""A short run of the soak benchmark (issue: faults): agents SIGKILLed and restarted at
random during repeated real runs; every run completes and nothing is left behind."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from tests.conftest import small_fig13
from vtpc.tools.bench.rss import RssSampler
from vtpc.tools.launch.procs import Proc, script


def test_a_process_that_ends_before_it_settles_is_still_measured(tmp_path: Path) -> None:
    # a soak run can be over before its processes are `settle` s old (the first run of the
    # test below, on a fast machine): its RSS is then its last look before
    pr = Proc("short", [sys.executable, "-c", "import time; time.sleep(0.3)"], tmp_path / "log")
    rss = RssSampler(settle=60.0)
    try:
        rss.sample([pr])
        assert pr.wait(10) == 0
    finally:
        pr.stop()
    assert rss.series == {}  # nothing settled
    assert rss.names() == ["short"]
    assert 0.0 < rss.first("short") == rss.last("short") == rss.peak("short") < 1000.0  # [MB]
    assert rss.first("never") == 0.0


def test_short_soak_completes_and_leaves_no_process(tmp_path: Path) -> None:
    out = tmp_path / "soak"
    pr = Proc(
        "soak",
        [
            script("vtpc-bench"),
            "soak",
            "--minutes",
            "0.05",
            "--kill-every",
            "1.0",
            "--scenario",  # the first kill comes as the run starts: its length adds only
            small_fig13(tmp_path),  # more kills (each robot's binding is held 5 s)
            "--out",
            str(out),
        ],
        tmp_path / "soak.log",
    )
    try:
        assert pr.wait(240) == 0, (tmp_path / "soak.log").read_text()
    finally:
        pr.stop()
    summary = json.loads((out / "soak.json").read_text())["summary"]
    assert summary["runs"] >= 1 and summary["completed"] == summary["runs"]
    assert summary["goals_reached"] == summary["goals"]
    assert summary["restarts"] >= 1  # agents really were killed and restarted
    assert summary["left_behind"] == 0
    assert summary["world_rss_first_last_mb"][0] > 0
