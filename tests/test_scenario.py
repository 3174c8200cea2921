"""Scenario files: every error names the file, the field path and the problem."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from vtpc.world.scenario import ScenarioError, builtin_names, load, loads

BASE = """
name = "t"
bounds = [0.0, 0.0, 10.0, 10.0]
[[robots]]
id = 0
start = [1.0, 1.0, 0.0]
goal = [9.0, 9.0]
"""


def test_builtins_load() -> None:
    assert "fig13_crossing" in builtin_names()
    for name in builtin_names():
        sc = load(name)
        assert sc.name == name and sc.robots


def test_defaults_fill_per_robot_overrides() -> None:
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
def test_errors_name_file_field_and_problem(text: str, needle: str) -> None:
    with pytest.raises(ScenarioError, match=re.escape(needle)) as e:
        loads(text, "bad.toml")
    msg = str(e.value)
    assert msg.startswith("bad.toml: ")
    assert needle in msg


def test_missing_file_lists_builtins(tmp_path: Path) -> None:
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
            "$.movers[0].max_speed: must be >= 0, got -1",
        ),
    ],
)
def test_mover_errors_name_the_field(mover: str, needle: str) -> None:
    with pytest.raises(ScenarioError, match=re.escape(needle)) as e:
        loads(BASE + "[[movers]]\n" + mover, "bad.toml")
    assert str(e.value).startswith("bad.toml: ")


# --- dynamics and sonar fields (issue 12) ---------------------------------------------------


def test_p3dx_defaults_and_per_robot_overrides_reach_the_task() -> None:
    from vtpc.world.scenario import task_for

    two = BASE + (
        "[[robots]]\nid = 1\nstart = [5.0, 5.0, 0.0]\ngoal = [2.0, 8.0]\n"
        'dynamics = "kinematic"\nsonar_model = "ray"\nmax_decel = 1.0\n'
    )
    sc = loads(two, "x.toml")
    r0, r1 = sc.robots
    assert (r0.dynamics, r0.max_accel, r0.max_decel, r0.max_rot_accel) == ("p3dx", 0.3, 0.6, 1.74)
    assert (r0.sonar_model, r0.beam_width, r0.range_noise, r0.miss_prob) == ("cone", 0.5236, 0, 0)
    assert r0.max_wheel_speed == 0.5
    assert (r1.dynamics, r1.sonar_model, r1.max_decel) == ("kinematic", "ray", 1.0)
    t0, t1 = task_for(sc, 0), task_for(sc, 1)
    assert (t0.dynamics, t0.max_accel, t0.max_decel, t0.max_rot_accel) == ("p3dx", 0.3, 0.6, 1.74)
    assert (t0.sonar_model, t0.beam_width) == ("cone", 0.5236)
    assert (t1.dynamics, t1.sonar_model, t1.max_decel) == ("kinematic", "ray", 1.0)


@pytest.mark.parametrize(
    ("field", "needle"),
    [
        ("max_accel = -0.3", "$.robots[0].max_accel: must be a positive acceleration, got -0.3"),
        ("max_decel = 0.0", "$.robots[0].max_decel: must be a positive acceleration, got 0"),
        ("max_rot_accel = nan", "$.robots[0].max_rot_accel: must be a positive acceleration"),
        ("miss_prob = 1.5", "$.robots[0].miss_prob: must be a probability in [0, 1], got 1.5"),
        ("miss_prob = -0.1", "$.robots[0].miss_prob: must be a probability in [0, 1]"),
        ("range_noise = -0.01", "$.robots[0].range_noise: must be a std >= 0 m, got -0.01"),
        ("beam_width = 3.2", "$.robots[0].beam_width: a cone needs 0 < beam_width < pi rad"),
        ("beam_width = 0.0", "$.robots[0].beam_width: a cone needs 0 < beam_width < pi rad"),
        ('dynamics = "dynamic"', "$.robots[0].dynamics"),
        ('sonar_model = "laser"', "$.robots[0].sonar_model"),
        ('replan = "sometimes"', "$.robots[0].replan"),
    ],
)
def test_model_field_errors_name_file_field_and_problem(field: str, needle: str) -> None:
    with pytest.raises(ScenarioError, match=re.escape(needle)) as e:
        loads(BASE + field + "\n", "bad.toml")
    assert str(e.value).startswith("bad.toml: ")
    # the same value in the [robot] defaults fails too (named for each robot it reaches)
    with pytest.raises(ScenarioError, match=re.escape(field.split(" =")[0])):
        loads(BASE.replace("[[robots]]", f"[robot]\n{field}\n[[robots]]"), "bad.toml")


def test_a_ray_ignores_its_beam_width() -> None:
    sc = loads(BASE + 'sonar_model = "ray"\nbeam_width = 0.0\n', "x.toml")
    assert sc.robots[0].sonar_model == "ray"


# --- VTPC's re-planning schedule and run overrides (issue 12, Table III both ways) --------


def test_replan_defaults_to_every_pulse_and_reaches_the_task_params() -> None:
    from vtpc.world.scenario import task_for

    sc = loads(BASE.replace("[[robots]]", '[robot]\nreplan = "waypoint"\n[[robots]]'), "x.toml")
    assert sc.robots[0].replan == "waypoint"
    assert task_for(sc, 0).params.replan == "waypoint"
    assert task_for(loads(BASE, "x.toml"), 0).params.replan == "pulse"


def test_with_robot_fields_overrides_every_robot_checked_as_a_file() -> None:
    from vtpc.world.scenario import task_for, with_robot_fields

    base = load("fig11_dynamic2")  # the figure file: exact rays, re-planned every pulse
    sc = with_robot_fields(base, "fig11-cone", sonar_model="cone", replan="waypoint")
    assert sc.name == "fig11-cone" and base.name == "fig11_dynamic2"
    assert {(r.sonar_model, r.replan) for r in sc.robots} == {("cone", "waypoint")}
    assert {(r.sonar_model, r.replan) for r in base.robots} == {("ray", "pulse")}
    t = task_for(sc, 0)
    assert (t.sonar_model, t.params.replan, t.dynamics) == ("cone", "waypoint", "kinematic")
    for bad, needle in (
        ({"sonar_model": "laser"}, "$.sonar_model"),
        ({"goall": 1.0}, "goall"),
        ({"beam_width": -1.0}, "$.robots[0].beam_width"),
    ):
        with pytest.raises(ScenarioError, match=re.escape(needle)):
            with_robot_fields(base, **bad)
