"""``vtpc-bench sweep`` (tools/bench/sweep*.py): the product and its settings, the journal,
the progress line, then real sweeps: one whole, one stopped by --limit and one interrupted,
both resumed to the same runs.csv, and one on a Dask LocalCluster with the same rows."""

from __future__ import annotations

import csv
import io
import json
import signal
import subprocess
import threading
from pathlib import Path

import pytest

from vtpc.tools.bench.cli import main
from vtpc.tools.bench.progress import Progress
from vtpc.tools.bench.sweep_grid import Run, apply_settings, grid, parse_set
from vtpc.tools.bench.sweep_store import JOURNAL, Journal, read
from vtpc.tools.launch.procs import script
from vtpc.world.scenario import ScenarioError, load

# fig12_dynamic3: one robot among three random movers, so the seed changes the run;
# 2 speeds x 2 seeds = 4 runs of about 1 s each
SWEEP = [
    "sweep",
    "fig12_dynamic3",
    "--planners",
    "vtpc",
    "--seeds",
    "1-2",
    "--set",
    "robot.max_wheel_speed=0.3,0.5",
]


# --- settings and the product --------------------------------------------------------------


def test_apply_settings_sets_every_robot_and_the_scenario() -> None:
    sc = load("fig13_crossing")  # two robots at 0.5 m/s, max_time 120 s
    out = apply_settings(sc, {"robot.max_wheel_speed": "0.3", "robot.traffic": "true"})
    assert [r.max_wheel_speed for r in out.robots] == [0.3, 0.3]
    assert [r.traffic for r in out.robots] == [True, True]
    assert out.source == "" and out.robots[0].start == sc.robots[0].start
    assert apply_settings(sc, {"max_time": 30}).max_time == 30.0


def test_apply_settings_says_what_is_wrong_in_one_line() -> None:
    sc = load("fig13_crossing")
    with pytest.raises(ScenarioError, match=r"^--set robot\.speed: unknown setting; settings: "):
        apply_settings(sc, {"robot.speed": "0.3"})
    with pytest.raises(ScenarioError, match=r"^--set seed: unknown setting"):
        apply_settings(sc, {"seed": "3"})  # seeds are --seeds
    with pytest.raises(ScenarioError, match=r"^--set robot\.max_wheel_speed=fast: .*`float`"):
        apply_settings(sc, {"robot.max_wheel_speed": "fast"})
    with pytest.raises(
        ScenarioError,
        match=r"^--set robot\.max_wheel_speed=-1: \$\.robots\[0\]\.max_wheel_speed: must be "
        r"positive, got -1$",
    ):
        apply_settings(sc, {"robot.max_wheel_speed": "-1"})


def test_parse_set() -> None:
    assert parse_set(["robot.max_wheel_speed=0.3, 0.5", "dt=0.05"]) == [
        ("robot.max_wheel_speed", ["0.3", "0.5"]),
        ("dt", ["0.05"]),
    ]
    with pytest.raises(ValueError, match=r"--set 'robot.radius': expected KEY=V1,V2"):
        parse_set(["robot.radius"])
    with pytest.raises(ValueError, match=r"--set dt: given twice"):
        parse_set(["dt=0.05", "dt=0.1"])


def test_the_grid_is_the_product_in_order() -> None:
    axes = [("robot.max_wheel_speed", ["0.3", "0.5"])]
    points = grid(["fig13_crossing", "family:door"], [1, 2], axes, ["vtpc", "dstar"])
    # 2 scenarios x 2 speeds x 2 seeds x 2 planners = 16 runs: scenario, settings, seed, planner
    assert len(points) == 16
    assert [(r.scenario, r.settings[0][1], r.seed, r.planner) for r, _ in points[:5]] == [
        ("fig13_crossing", "0.3", 1, "vtpc"),
        ("fig13_crossing", "0.3", 1, "dstar"),
        ("fig13_crossing", "0.3", 2, "vtpc"),
        ("fig13_crossing", "0.3", 2, "dstar"),
        ("fig13_crossing", "0.5", 1, "vtpc"),
    ]
    run, job = points[0]
    assert run.values == (("robot.max_wheel_speed", 0.3),)
    # the job's text is the scenario that runs: the seed field replaced, the speed set
    assert "seed = 1\n" in job.text and "max_wheel_speed = 0.3\n" in job.text
    assert job.name == "fig13_crossing" and job.cost == 2 * 120.0  # robots x max_time [s]
    fam_run, fam_job = points[8]
    assert (fam_run.scenario, fam_job.name, fam_run.seed) == ("family:door", "door_s1", 1)
    assert len({r.key("d") for r, _ in points}) == 16
    # without --seeds a file keeps its own seed (fig13's is 13); a family cannot
    ((own, _),) = grid(["fig13_crossing"], None, [], [])
    assert own == Run("fig13_crossing", 13, (), "")
    with pytest.raises(ValueError, match=r"family:door: a family is one scenario per seed"):
        grid(["family:door"], None, [], [])
    with pytest.raises(ValueError, match=r"family:nope: unknown family; families: clutter"):
        grid(["family:nope"], [1], [], [])


# --- the journal and the progress line ---------------------------------------------------------


def test_the_journal_skips_a_torn_line_and_does_not_let_it_swallow_the_next(
    tmp_path: Path,
) -> None:
    with Journal(tmp_path) as j:
        j.add("a", {"robots": []})
    with (tmp_path / JOURNAL).open("a") as f:
        f.write('{"key": "b", "resu')  # killed mid-write
    assert read(tmp_path) == {"a": {"robots": []}}
    with Journal(tmp_path) as j:
        j.add("c", {"robots": [1]})
    assert read(tmp_path) == {"a": {"robots": []}, "c": {"robots": [1]}}


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_shows_done_of_total_and_the_eta() -> None:
    log = io.StringIO()  # not a terminal: one line per run
    with Progress("sweep", 3, initial=1, stream=log) as p:
        p.advance("fig13 vtpc: 2/2 reached")
    (line,) = log.getvalue().splitlines()
    assert line.startswith("sweep: 2/3 fig13 vtpc: 2/2 reached [00:00<00:0")  # elapsed<ETA
    tty = _Terminal()  # a terminal: tqdm's bar
    with Progress("sweep", 3, stream=tty) as p:
        p.advance("a")
        p.advance("b")
    assert "2/3" in tty.getvalue() and "<" in tty.getvalue() and "b" in tty.getvalue()


# --- real sweeps -------------------------------------------------------------------------------


def _sweep(out: Path, *extra: str, check: int | None = 0) -> subprocess.CompletedProcess[str]:
    done = subprocess.run(
        [script("vtpc-bench"), *SWEEP, "--out", str(out), *extra],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if check is not None:
        assert done.returncode == check, done.stderr
    return done


def _progress(stderr: str) -> list[str]:
    return [ln.split()[1] for ln in stderr.splitlines() if ln.startswith("sweep: ") and "/4 " in ln]


@pytest.fixture(scope="module")
def whole(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The 4-run sweep run once, uninterrupted, on 2 local workers."""
    out = tmp_path_factory.mktemp("whole")
    done = _sweep(out, "--jobs", "2")
    assert _progress(done.stderr) == ["1/4", "2/4", "3/4", "4/4"]
    return out


def _rows(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(path.read_text().splitlines()))


def test_a_sweep_writes_one_row_per_run_and_robot(whole: Path) -> None:
    rows = _rows(whole / "runs.csv")
    # one robot per run: 4 rows, in the sweep's order (speed, then seed)
    assert [(r["robot.max_wheel_speed"], r["seed"]) for r in rows] == [
        ("0.3", "1"),
        ("0.3", "2"),
        ("0.5", "1"),
        ("0.5", "2"),
    ]
    assert {(r["scenario"], r["name"], r["planner"], r["robot"]) for r in rows} == {
        ("fig12_dynamic3", "fig12_dynamic3", "vtpc", "0")
    }
    assert "wall_s" not in rows[0]  # only what the run decides
    # the seed is the movers' motion: the same speed, another seed, another path
    assert rows[2]["path_length_m"] != rows[3]["path_length_m"]
    import pyarrow.parquet as pq  # type: ignore[import-untyped]  # pyarrow ships no type hints

    table = pq.read_table(whole / "runs.parquet").to_pylist()
    assert [t["path_length_m"] for t in table] == [float(r["path_length_m"]) for r in rows]
    assert [t["robot.max_wheel_speed"] for t in table] == [0.3, 0.3, 0.5, 0.5]
    summary = _rows(whole / "sweep.csv")
    assert [(s["settings"], s["planner"], s["runs"]) for s in summary] == [
        ("robot.max_wheel_speed=0.3", "vtpc", "2"),
        ("robot.max_wheel_speed=0.5", "vtpc", "2"),
    ]
    for s, speed in zip(summary, ("0.3", "0.5"), strict=True):
        mine = [r for r in rows if r["robot.max_wheel_speed"] == speed]
        # success: the runs in which every robot reached, of 2
        assert float(s["success"]) == sum(r["reached"] == "True" for r in mine) / 2
    assert (
        "| fig12_dynamic3 | robot.max_wheel_speed=0.3 | vtpc | 2 |"
        in (whole / "sweep.md").read_text()
    )
    assert (whole / "sweep.png").stat().st_size > 0
    assert (whole / "sweep.pdf").read_bytes()[:5] == b"%PDF-"
    assert len((whole / JOURNAL).read_text().splitlines()) == 4


def test_a_limited_sweep_resumes_with_only_the_rest(whole: Path, tmp_path: Path) -> None:
    first = _sweep(tmp_path, "--jobs", "2", "--limit", "2", check=130)
    assert "4 runs, 0 finished before (skipped), 2 to run" in first.stderr
    assert _progress(first.stderr) == ["1/4", "2/4"]
    again = _sweep(tmp_path, "--jobs", "2")
    assert "4 runs, 2 finished before (skipped), 2 to run" in again.stderr
    assert _progress(again.stderr) == ["3/4", "4/4"]  # only the rest ran
    assert (tmp_path / "runs.csv").read_text() == (whole / "runs.csv").read_text()
    done = _sweep(tmp_path, "--jobs", "2")  # nothing left: writes the same tables again
    assert "4 finished before (skipped), 0 to run" in done.stderr
    assert (tmp_path / "runs.csv").read_text() == (whole / "runs.csv").read_text()


def test_an_interrupted_sweep_resumes_with_only_the_rest(whole: Path, tmp_path: Path) -> None:
    with subprocess.Popen(
        [script("vtpc-bench"), *SWEEP, "--out", str(tmp_path), "--jobs", "1"],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        text=True,
    ) as proc:
        watchdog = threading.Timer(120, proc.kill)  # a hung sweep fails the test, not the suite
        watchdog.start()
        try:
            assert proc.stderr is not None
            for line in proc.stderr:  # wait for the first finished run, then Ctrl-C
                if line.startswith("sweep: 1/4 "):
                    proc.send_signal(signal.SIGINT)
                    break
            proc.stderr.read()
            assert proc.wait(timeout=60) == 130
        finally:
            watchdog.cancel()
    kept = len(read(tmp_path))
    assert 1 <= kept < 4  # the run in progress was dropped, not journalled half done
    again = _sweep(tmp_path, "--jobs", "2")
    assert f"{kept} finished before (skipped), {4 - kept} to run" in again.stderr
    assert (tmp_path / "runs.csv").read_text() == (whole / "runs.csv").read_text()


def test_a_sweep_on_a_dask_local_cluster_gives_the_same_rows(whole: Path, tmp_path: Path) -> None:
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        done = _sweep(tmp_path, "--scheduler", address)
    assert f"4 to run on {address}" in done.stderr
    assert _progress(done.stderr) == ["1/4", "2/4", "3/4", "4/4"]
    assert (tmp_path / "runs.csv").read_text() == (whole / "runs.csv").read_text()
    keys = [json.loads(line)["key"] for line in (tmp_path / JOURNAL).read_text().splitlines()]
    assert sorted(keys) == sorted(read(whole))


def test_bad_arguments_are_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = ["--out", str(tmp_path)]
    cases = {
        "unknown planner 'nope'": ["sweep", "fig13_crossing", "--planners", "nope", *out],
        "--set robot.speed: unknown setting": ["sweep", "fig13_crossing", "--set", "robot.speed=1"],
        "family:door: a family is one scenario per seed": ["sweep", "family:door", *out],
        "nope.toml": ["sweep", "nope.toml", *out],
    }
    for said, argv in cases.items():
        assert main([*argv, *out] if "--out" not in argv else argv) == 2
        err = capsys.readouterr().err
        assert said in err and err.count("\n") == 1, err
    assert not (tmp_path / JOURNAL).exists()  # nothing ran
