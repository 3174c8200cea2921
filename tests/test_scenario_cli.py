"""``vtpc-scenario``: validate names file, field and reason; schema, list, plot, generators."""

from __future__ import annotations

import json
import math
import subprocess
import tomllib
from pathlib import Path

import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from vtpc.tools.launch.procs import script
from vtpc.tools.scenario_cli import main
from vtpc.tools.viz.plot import MapFrame
from vtpc.world import generate, shapes
from vtpc.world.scenario import builtin_names, load, loads
from vtpc.world.scenario_types import ScenarioFile

BASE = """\
name = "t"
bounds = [0.0, 0.0, 10.0, 10.0]

[[robots]]
id = 0
start = [1.0, 1.0, 0.0]
goal = [9.0, 9.0]
"""


def _validate(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str) -> tuple[int, str]:
    f = tmp_path / "bad.toml"
    f.write_text(text)
    code = main(["validate", str(f)])
    out = capsys.readouterr()
    assert "Traceback" not in out.out + out.err
    return code, out.out


@pytest.mark.parametrize(
    ("text", "field", "reason"),
    [
        # a wrong type
        (
            BASE.replace("goal = [9.0, 9.0]", 'goal = [9.0, "north"]'),
            "$.robots[0].goal[1]",
            "Expected `float`, got `str`",
        ),
        # an unknown field (a typo), at the top and in a robot's table
        ("speeed = 1.0\n" + BASE, "$", "unknown field `speeed`"),
        (BASE + "speeed = 1.0\n", "$.robots[0]", "unknown field `speeed`"),
        # a missing goal
        (BASE.replace("goal = [9.0, 9.0]\n", ""), "$.robots[0]", "missing required field `goal`"),
        # a robot starting inside an obstacle
        (
            BASE + "\n[[rects]]\ncenter = [1.0, 1.5]\nsize = [2.0, 2.0]\n",
            "$.robots[0].start",
            "the robot starts inside an obstacle",
        ),
        # two robots with one id
        (
            BASE + "\n[[robots]]\nid = 0\nstart = [5.0, 5.0, 0.0]\ngoal = [2.0, 8.0]\n",
            "$.robots[1].id",
            "id 0 is already used by $.robots[0]",
        ),
        # a mover that could never move as written
        (
            BASE + "\n[[movers]]\nradius = 0.3\nstart = [5.0, 5.0]\nmax_speed = 0.3\n"
            "area = [6.0, 6.0, 9.0, 9.0]\n",
            "$.movers[0].start",
            "inside its area",
        ),
    ],
)
def test_validate_names_file_field_and_reason(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, field: str, reason: str
) -> None:
    code, out = _validate(tmp_path, capsys, text)
    assert code == 1
    line = next(ln for ln in out.splitlines() if reason in ln)
    assert line.startswith(f"{tmp_path / 'bad.toml'}: {field}: "), line


def test_validate_reports_every_semantic_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = BASE.replace('name = "t"', 'name = "a b"') + (
        "\n[[robots]]\nid = 0\nstart = [50.0, 5.0, 0.0]\ngoal = [2.0, 8.0]\n"
    )
    code, out = _validate(tmp_path, capsys, text)
    assert code == 1
    fields = [ln.split(": ")[1] for ln in out.splitlines()]
    # one line per problem: the name, the duplicate id, the start (outside the bounds)
    assert sorted(set(fields)) == ["$.name", "$.robots[1].id", "$.robots[1].start"]
    assert any("outside the bounds" in ln for ln in out.splitlines())


def test_validate_accepts_the_builtins_and_a_missing_file_is_an_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["validate", *builtin_names()]) == 0
    assert capsys.readouterr().out.count(": ok") == len(builtin_names())
    assert main(["validate", str(tmp_path / "nope.toml")]) == 1
    assert "cannot read" in capsys.readouterr().out


def test_validate_command_exits_1_without_traceback(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(BASE.replace("goal = [9.0, 9.0]\n", "goal = 3\n"))
    p = subprocess.run(
        [script("vtpc-scenario"), "validate", str(f)], capture_output=True, text=True, timeout=60
    )
    assert p.returncode == 1
    assert f"{f}: $.robots[0].goal: Expected `array`, got `int`" in p.stdout
    assert "Traceback" not in p.stderr


def test_schema_is_the_structs_json_schema(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema == json.loads(json.dumps(msgspec.json.schema(ScenarioFile)))
    defs = schema["$defs"]
    assert defs["ScenarioFile"]["required"] == ["name", "robots", "bounds"]
    assert defs["ScenarioFile"]["additionalProperties"] is False  # forbid_unknown_fields
    assert defs["Mover"]["properties"]["motion"]["enum"] == ["random", "waypoints"]


def test_list_shows_every_builtin_with_its_description(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == builtin_names()
    assert any("(paper Fig. 9, Table III: 21.97 m)." in ln for ln in lines)


def test_plot_a_file_and_a_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plot", "fig12_dynamic3", "-o", str(tmp_path / "map.png")]) == 0
    with Image.open(tmp_path / "map.png") as im:
        # 40 px/m, a 50 px margin, and the 150 px legend right of the map
        assert im.size == MapFrame(load("fig12_dynamic3").bounds).size == (12 * 40 + 250, 500)
    assert (tmp_path / "map.pdf").exists()
    # a run folder as vtpc-run writes it: the scenario, one line per tick
    run = tmp_path / "run"
    run.mkdir()
    sc = load("fig12_dynamic3")
    (run / "scenario.toml").write_text(sc.source)
    with (run / "trajectory.jsonl").open("w") as f:
        for k in range(20):
            x = 1.0 + 0.1 * k
            f.write(
                json.dumps(
                    {
                        "tick": k,
                        "robots": [{"id": 0, "pose": [x, 1.5, 0.0]}],
                        "movers": [[4.0, 2.0 + 0.05 * k], [7.0, 6.5], [9.5, 9.0]],
                    }
                )
            )
            f.write("\n")
    out = tmp_path / "paths.png"
    assert main(["plot", "--run", str(run), "-o", str(out)]) == 0
    with Image.open(out) as im:
        rgb = im.convert("RGB")
        # the robot's path (first colour, the paper's green) runs along y = 1.5 from x = 1 to
        # 2.9: at (2.0, 1.5) m, pixel (50 + 2 * 40, 500 - 50 - 1.5 * 40) = (130, 390)
        col, row = MapFrame(sc.bounds).pixel(2.0, 1.5)
        assert (col, row) == (130.0, 390.0)
        assert rgb.getpixel((int(col), int(row))) == (0, 160, 0)
    capsys.readouterr()
    assert main(["plot", "-o", str(out)]) == 2  # neither FILE nor --run
    assert main(["plot", "--run", str(tmp_path), "-o", str(out)]) == 2  # not a run folder


# --- generators ----------------------------------------------------------------------------


def _round_trip(sf: ScenarioFile) -> None:
    text = generate.dumps(sf)
    assert msgspec.convert(tomllib.loads(text), ScenarioFile, strict=True) == sf
    loads(text, f"{sf.name}.toml")  # and it validates


@pytest.mark.parametrize(
    "sf",
    [
        generate.circle(6, 5.0),
        generate.circle(1, 2.0),
        generate.clutter(3, 20, (15.0, 12.0)),
        generate.corridor(),
        generate.corridor(length=5.0, width=0.8, robots=2),
    ],
    ids=lambda sf: sf.name,
)
def test_generated_scenarios_round_trip_through_the_file_format(sf: ScenarioFile) -> None:
    _round_trip(sf)


def test_circle_robots_swap_antipodally() -> None:
    sf = generate.circle(8, 6.0)
    c = 6.0 + 1.5
    assert sf.bounds == (0.0, 0.0, 2 * c, 2 * c)
    for k, r in enumerate(sf.robots):
        a = 2 * math.pi * k / 8
        assert r.start[:2] == pytest.approx((c + 6 * math.cos(a), c + 6 * math.sin(a)), abs=1e-6)
        # the goal is the start mirrored through the centre, 12 m away
        assert r.goal == pytest.approx((2 * c - r.start[0], 2 * c - r.start[1]), abs=1e-6)
        facing = (math.cos(r.start[2]), math.sin(r.start[2]))
        assert facing == pytest.approx(((c - r.start[0]) / 6, (c - r.start[1]) / 6), abs=1e-5)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**32), m=st.integers(0, 25))
def test_clutter_keeps_start_and_goal_free_and_reachable(seed: int, m: int) -> None:
    sf = generate.clutter(seed, m, (14.0, 10.0), keep_clear=0.8)
    assert len(sf.rects) == m
    assert sf == generate.clutter(seed, m, (14.0, 10.0), keep_clear=0.8)  # pure in its seed
    smap = shapes.build_static_map(
        (-1e3, -1e3, 1e3, 1e3), [(r.center, r.size, r.angle) for r in sf.rects]
    )
    ends = np.array([sf.robots[0].start[:2], sf.robots[0].goal])
    assert np.all(shapes.clearance(ends, 0.25, smap) >= 0.8)  # keep_clear beyond the disc
    for r in sf.rects:  # every rectangle inside the room
        corners = shapes.rect_corners(r.center, r.size, r.angle)
        assert np.all(corners > 0) and np.all(corners < (14.0, 10.0))
    _round_trip(sf)


def test_generator_commands_write_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "c.toml"
    assert main(["circle", "--robots", "4", "--radius", "3", "-o", str(f)]) == 0
    assert len(load(str(f)).robots) == 4
    assert (
        main(
            [
                "clutter",
                "--seed",
                "2",
                "--obstacles",
                "5",
                "--size",
                "12,9",
                "-o",
                str(tmp_path / "k.toml"),
            ]
        )
        == 0
    )
    assert load(str(tmp_path / "k.toml")).bounds == (0.0, 0.0, 12.0, 9.0)
    capsys.readouterr()
    assert main(["corridor", "--width", "1.0"]) == 0  # to stdout
    assert loads(capsys.readouterr().out).walls


def test_generator_errors_are_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["circle", "--robots", "12", "--radius", "0.5"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vtpc-scenario circle: 12 robots") and "--radius >=" in err
    assert main(["corridor", "--width", "0.4"]) == 2
    assert "exceed the robot's diameter" in capsys.readouterr().err
    assert (
        main(["clutter", "--seed", "1", "--obstacles", "3", "--size", "9,9", "--keep-clear", "20"])
        == 2
    )
    assert "could place only" in capsys.readouterr().err
