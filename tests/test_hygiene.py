"""The tests' own rules, read from their source: every ``pytest.raises`` names the message
it expects, and no ``time.sleep`` waits for something to happen without saying why (tests
wait with ``conftest.wait_for``; a sleep that stays is the thing under test, an attacker's
pace, or a window in which something must NOT happen, and its line or the one above says
so)."""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

TESTS = Path(__file__).resolve().parent


def _calls(attr: str, owner: str) -> Iterator[tuple[Path, ast.Call]]:
    """Every ``owner.attr(...)`` call in the test modules."""
    for path in sorted(TESTS.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr == attr
                and isinstance(node.func.value, ast.Name)
                and node.func.value.id == owner
            ):
                yield path, node


def test_every_pytest_raises_names_its_message() -> None:
    bare = [
        f"{p.name}:{c.lineno}"
        for p, c in _calls("raises", "pytest")
        if not any(k.arg == "match" for k in c.keywords)
    ]
    assert bare == []


def test_every_sleep_says_why_it_is_no_synchronisation() -> None:
    silent = []
    for p, c in _calls("sleep", "time"):
        lines = p.read_text().splitlines()
        here, above = lines[c.lineno - 1], lines[c.lineno - 2]
        if "#" not in here and not above.lstrip().startswith("#"):
            silent.append(f"{p.name}:{c.lineno}")
    assert silent == []
