"""README's picture of the parts, read from the imports: ``protocol`` at the bottom imports
nothing of vtpc but itself, ``world`` and ``agents`` stand on it and never import each other
(an agent meets the world only as messages on the bus), ``tools`` stands on all three."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ALLOWED = {
    "protocol": {"protocol"},
    "world": {"protocol", "world"},
    "agents": {"protocol", "agents"},
    "tools": {"protocol", "world", "agents", "tools"},
}


def _imported_parts(folder: str) -> dict[str, set[str]]:
    """For each module of ``folder``: the vtpc folders it imports (``vtpc.X...`` -> X)."""
    out: dict[str, set[str]] = {}
    for path in sorted((ROOT / folder).rglob("*.py")):
        names: list[str] = []
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names += [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.append(node.module)
        parts = {n.split(".")[1] for n in names if n.startswith("vtpc.")}
        out[str(path.relative_to(ROOT))] = parts
    return out


@pytest.mark.parametrize("folder", sorted(ALLOWED))
def test_imports_point_down_only(folder: str) -> None:
    wrong = {
        mod: sorted(parts - ALLOWED[folder])
        for mod, parts in _imported_parts(folder).items()
        if parts - ALLOWED[folder]
    }
    assert wrong == {}


def test_tools_stand_on_world_and_agents() -> None:
    used = set().union(*_imported_parts("tools").values())
    assert {"world", "agents", "protocol"} <= used
