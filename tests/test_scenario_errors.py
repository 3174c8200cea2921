"""No scenario input produces a traceback: a bad value anywhere is one line naming the file
and the field (issue 15, item 5), in the loader and in vtpc-run, vtpc-world and
vtpc-scenario validate."""

from __future__ import annotations

import math
import re
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vtpc.tools.launch.procs import free_port, script
from vtpc.world.scenario import ScenarioError, loads
from vtpc.world.sim import World

# A valid scenario with one of everything: every numeric leaf below gets bad values.
VALID: dict[str, Any] = {
    "name": "h",
    "dt": 0.05,
    "max_time": 60.0,
    "seed": 3,
    "bounds": [0.0, 0.0, 12.0, 10.0],
    "robot": {
        "radius": 0.25,
        "wheel_base": 0.33,
        "max_wheel_speed": 0.5,
        "sonar_range": 4.0,
        "goal_tolerance": 0.01,
        "max_accel": 0.3,
        "max_decel": 0.6,
        "max_rot_accel": 1.74,
        "beam_width": 0.5236,
        "range_noise": 0.01,
        "miss_prob": 0.1,
    },
    "robots": [
        {"id": 0, "start": [1.0, 1.0, 0.0], "goal": [11.0, 9.0]},
        {"id": 1, "start": [1.0, 9.0, -0.5], "goal": [11.0, 1.0], "radius": 0.3},
    ],
    "rects": [{"center": [6.0, 5.0], "size": [1.0, 2.0], "angle": 0.3}],
    "walls": [{"points": [[3.0, 4.0], [3.0, 6.0]], "thickness": 0.1}],
    "circles": [{"center": [9.0, 5.0], "radius": 0.4}],
    "movers": [
        {
            "radius": 0.3,
            "start": [6.0, 8.0],
            "max_speed": 0.2,
            "motion": "random",
            "area": [4.5, 7.0, 8.0, 9.5],
        },
        {
            "radius": 0.2,
            "start": [10.0, 3.0],
            "max_speed": 0.2,
            "motion": "waypoints",
            "waypoints": [[10.0, 1.5], [10.0, 3.0]],
        },
    ],
}
Path_ = tuple[str | int, ...]


def _leaves(node: Any, at: Path_ = ()) -> list[Path_]:
    """The paths of every number in ``node``."""
    if isinstance(node, dict):
        return [p for k, v in node.items() for p in _leaves(v, (*at, k))]
    if isinstance(node, list):
        return [p for i, v in enumerate(node) for p in _leaves(v, (*at, i))]
    return [at] if isinstance(node, (int, float)) and not isinstance(node, bool) else []


LEAVES = _leaves(VALID)


def _set(doc: Any, path: Path_, value: object) -> Any:
    """A copy of ``doc`` with ``value`` at ``path``."""
    if not path:
        return value
    head, rest = path[0], path[1:]
    if isinstance(doc, dict):
        assert isinstance(head, str)
        return {**doc, head: _set(doc[head], rest, value)}
    assert isinstance(head, int)
    return [_set(v, rest, value) if i == head else v for i, v in enumerate(doc)]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return f'"{v}"'
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def _toml(doc: dict[str, Any]) -> str:
    """The TOML text of a scenario dict as VALID is shaped (scalars, [robot], arrays)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, (dict, list))]
    lines.append(f"bounds = {_toml_value(doc['bounds'])}")
    lines += ["[robot]", *(f"{k} = {_toml_value(v)}" for k, v in doc["robot"].items())]
    for group in ("robots", "rects", "walls", "circles", "movers"):
        for item in doc[group]:
            lines += [f"[[{group}]]", *(f"{k} = {_toml_value(v)}" for k, v in item.items())]
    return "\n".join(lines) + "\n"


BAD = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, -1.0, 0.0, -1e300, 1e300, 5e-324, -0.0]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
)
LINE = re.compile(r"^h\.toml: \$[\w\[\].]*: \S")  # file: $.field.path: reason


def test_the_valid_scenario_is_valid_and_every_number_is_a_leaf() -> None:
    loads(_toml(VALID), "h.toml")
    assert ("circles", 0, "radius") in LEAVES and ("robots", 1, "start", 2) in LEAVES
    # dt, max_time, seed; 4 bounds; 11 [robot]; 6 + 7 in the robots; 13 static; 16 movers
    assert len(LEAVES) == 60


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(path=st.sampled_from(LEAVES), value=BAD)
def test_a_bad_number_anywhere_is_one_line_naming_its_field_never_a_traceback(
    path: Path_, value: float
) -> None:
    text = _toml(_set(VALID, path, value))
    try:
        sc = loads(text, "h.toml")
    except ScenarioError as e:
        lines = str(e).splitlines()
        assert lines and all(LINE.match(ln) for ln in lines), lines
        if isinstance(value, float) and not math.isfinite(value):  # the number check's line
            key = next(str(k) for k in reversed(path) if isinstance(k, str))
            assert any(key in ln for ln in lines), (path, lines)
        return
    # accepted: then it is a scenario the world can be built from and stepped, with no
    # error and no warning (pytest turns warnings into errors)
    assert isinstance(value, int) or math.isfinite(value), (path, value)
    w = World(sc)
    w.scans()
    w.step(np.full(w.n, 0.1), np.full(w.n, 0.1))


# --- the commands: the same one line, with its exit code -----------------------------------

NEGATIVE_CIRCLE = _toml(_set(VALID, ("circles", 0, "radius"), -1))
ONE_LINE = "$.circles[0].radius: must be > 0, got -1"


def _run(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([script(argv[0]), *argv[1:]], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize(
    ("argv", "code", "stream"),
    [
        (("vtpc-scenario", "validate"), 1, "stdout"),  # a linter's output, exit 1
        (("vtpc-run",), 2, "stderr"),
        (("vtpc-world", "--scenario"), 2, "stderr"),
    ],
)
def test_a_negative_radius_is_one_line_naming_file_and_field(
    tmp_path: Path, argv: tuple[str, ...], code: int, stream: str
) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(NEGATIVE_CIRCLE.replace('name = "h"', 'name = "bad"'))
    extra = ("--listen", f"tcp/127.0.0.1:{free_port()}") if argv[0] == "vtpc-world" else ()
    r = _run(*argv, str(f), *extra)
    out = getattr(r, stream)
    assert r.returncode == code, r.stdout + r.stderr
    assert "Traceback" not in r.stdout + r.stderr
    prefix = "" if argv[0] == "vtpc-scenario" else f"{argv[0]}: "
    assert out.splitlines() == [f"{prefix}{f}: {ONE_LINE}"]
