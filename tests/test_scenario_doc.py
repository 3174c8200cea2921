"""docs/scenarios.md and the JSON schema say what every scenario field is (issue 15, item 5):
the annotated example runs, every field has a row with its default, every field in the
schema has a description."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path
from typing import Any

import msgspec
import pytest

from vtpc.tools.launch import inproc
from vtpc.tools.scenario_cli import main
from vtpc.world.scenario import loads
from vtpc.world.scenario_types import (
    ROBOT_DOC,
    ROBOT_FIELDS,
    Circle,
    Mover,
    Rect,
    RobotDefaults,
    RobotSpec,
    ScenarioFile,
    Wall,
)

DOC = Path(__file__).resolve().parents[1] / "docs" / "scenarios.md"
# each file struct and the heading of its section in the doc
SECTIONS: dict[str, type[msgspec.Struct]] = {
    "## Top level": ScenarioFile,
    "## `[robot]`": RobotDefaults,
    "## `[[robots]]`": RobotSpec,
    "## `[[rects]]`": Rect,
    "## `[[walls]]`": Wall,
    "## `[[circles]]`": Circle,
    "## `[[movers]]`": Mover,
}
ROW = re.compile(r"^\| `(\w+)` \|")  # a table row naming a field


def _section(heading: str) -> str:
    text = DOC.read_text()
    start = text.index(heading)
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else None]


def _rows(heading: str) -> dict[str, tuple[str, str, str, str]]:
    """field -> (type, unit, default, meaning) of the section's table."""
    out = {}
    for line in _section(heading).splitlines():
        m = ROW.match(line)
        if m:
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]  # not \|
            assert len(cells) == 5, line
            out[m.group(1)] = (cells[1], cells[2], cells[3], cells[4])
    return out


def _example() -> str:
    text = DOC.read_text()
    marker = text.index("<!-- example: the test runs the TOML block below -->")
    start = text.index("```toml\n", marker) + len("```toml\n")
    return text[start : text.index("```\n", start)]


def test_the_annotated_multi_robot_example_runs_to_success() -> None:
    sc = loads(_example(), "docs/scenarios.md")
    assert len(sc.robots) == 3 and len(sc.movers) == 2
    assert sc.robots[1].max_wheel_speed == 0.4 and sc.robots[0].max_wheel_speed == 0.5
    result = inproc.run(sc)  # the world and every robot's planner, lockstep, in process
    assert result["finish"] == "all_done"
    assert result["reached"] == 3 and result["collisions"] == 0
    assert result["min_clearance_m"] > 0.1


def _default(f: msgspec.inspect.Field) -> Any:
    """A field's default (``NODEFAULT`` when it is required)."""
    if f.default_factory is not msgspec.NODEFAULT:
        return f.default_factory()
    return f.default


@pytest.mark.parametrize("heading", list(SECTIONS))
def test_every_field_has_a_row_with_its_default(heading: str) -> None:
    struct = SECTIONS[heading]
    rows = _rows(heading)
    info = msgspec.inspect.type_info(struct)
    assert isinstance(info, msgspec.inspect.StructType)
    for f in info.fields:
        if struct is RobotSpec and f.name in ROBOT_FIELDS:
            continue  # "any [robot] field", one row for them all
        assert f.name in rows, f"{heading}: no row for {f.name}"
        cell, default = rows[f.name][2], _default(f)
        if f.required:
            assert cell == "required", (f.name, cell)
        elif default is None:
            assert cell == "none", (f.name, cell)
        elif isinstance(default, msgspec.Struct):
            assert cell != "required", f.name
        else:  # the default as a TOML literal in backticks, e.g. `0.05`, `"vtpc-nav"`, `[]`
            literal = cell.strip("`")
            assert tomllib.loads(f"x = {literal}")["x"] == default, (f.name, cell)
    assert set(rows) <= {f.name for f in info.fields}, "a row for a field that does not exist"
    if struct is RobotSpec:
        assert "any `[robot]` field" in _section(heading)


def test_every_field_in_the_schema_has_a_description_and_the_overrides_say_the_same(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    defs = schema["$defs"]
    assert set(defs) == {"ScenarioFile", "RobotDefaults", "RobotSpec", "Rect", "Wall", "Circle",
                         "Mover"}  # fmt: skip
    for name, d in defs.items():
        assert d.get("description"), f"{name} has no description"
        for field, prop in d["properties"].items():
            assert prop.get("description"), f"{name}.{field} has no description"
    robot = defs["RobotDefaults"]["properties"]
    spec = defs["RobotSpec"]["properties"]
    for field in ROBOT_FIELDS:  # one text for each setting, in [robot] and in each override
        assert robot[field]["description"] == ROBOT_DOC[field]
        assert spec[field]["description"].startswith(ROBOT_DOC[field])
        assert robot[field]["default"] == msgspec.to_builtins(getattr(RobotDefaults(), field))
    assert defs["ScenarioFile"]["properties"]["dt"]["default"] == 0.05
    assert "xmin, ymin, xmax, ymax" in defs["ScenarioFile"]["properties"]["bounds"]["description"]
    assert "radians" in defs["RobotSpec"]["properties"]["start"]["description"]
