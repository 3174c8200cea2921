"""Scenario files: every error names the file, the field path and the problem."""

from __future__ import annotations

from pathlib import Path

import pytest

from world.scenario import ScenarioError, builtin_names, load, loads

BASE = """
name = "t"
bounds = [0.0, 0.0, 10.0, 10.0]
[[robots]]
id = 0
start = [1.0, 1.0, 0.0]
goal = [9.0, 9.0]
"""


def test_builtins_load():
    assert "fig13_crossing" in builtin_names()
    for name in builtin_names():
        sc = load(name)
        assert sc.name == name and sc.robots


def test_defaults_fill_per_robot_overrides():
    sc = loads(BASE + "max_wheel_speed = 0.3\n", "x.toml")
    r = sc.robots[0]
    assert r.max_wheel_speed == 0.3 and r.radius == 0.25 and r.goal_tolerance == 0.01


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (BASE.replace("goal = [9.0, 9.0]", 'goal = ["a", 9.0]'), "$.robots[0].goal[0]"),
        (BASE + "goall = [1.0, 2.0]\n", "goall"),
        (BASE.replace("goal = [9.0, 9.0]\n", ""), "goal"),
        (BASE + "[[rects]]\ncenter = [1.0, 1.0]\nsize = [1.0, 1.0]\n", "$.robots[0].start"),
        (
            BASE + "[[robots]]\nid = 0\nstart = [5.0, 5.0, 0.0]\ngoal = [2.0, 8.0]\n",
            "$.robots[1].id",
        ),
        (
            BASE.replace("bounds = [0.0, 0.0, 10.0, 10.0]", "bounds = [0.0, 0.0, -1.0, 10.0]"),
            "$.bounds",
        ),
        (BASE.replace('name = "t"', 'name = "a/b"'), "$.name"),
        ("name = [", "not valid TOML"),
    ],
)
def test_errors_name_file_field_and_problem(text: str, needle: str):
    with pytest.raises(ScenarioError) as e:
        loads(text, "bad.toml")
    msg = str(e.value)
    assert msg.startswith("bad.toml: ")
    assert needle in msg


def test_missing_file_lists_builtins(tmp_path: Path):
    with pytest.raises(ScenarioError, match="fig13_crossing"):
        load("no_such_scenario")
    with pytest.raises(ScenarioError, match="cannot read"):
        load(str(tmp_path / "missing.toml"))


@pytest.mark.parametrize(
    ("mover", "needle"),
    [
        ("radius = 0.3\nstart = [5.0, 5.0]\nmax_speed = 0.3\n", "$.movers[0].area: required"),
        (
            'radius = 0.3\nstart = [5.0, 5.0]\nmax_speed = 0.3\nmotion = "waypoints"\n',
            "$.movers[0].waypoints: required",
        ),
        (
            'radius = 0.3\nstart = [5.0, 5.0]\nmax_speed = 0.3\nmotion = "orbit"\n',
            "$.movers[0].motion",
        ),
        (
            "radius = 0.3\nstart = [5.0, 5.0]\nmax_speed = -1.0\narea = [0.0, 0.0, 9.0, 9.0]\n",
            "$.movers[0]: radius must be > 0 and max_speed >= 0",
        ),
    ],
)
def test_mover_errors_name_the_field(mover: str, needle: str):
    with pytest.raises(ScenarioError) as e:
        loads(BASE + "[[movers]]\n" + mover, "bad.toml")
    assert str(e.value).startswith("bad.toml: ")
    assert needle in str(e.value)
