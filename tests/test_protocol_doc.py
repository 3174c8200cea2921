"""docs/protocol.md is the wire contract in the repo: it names every key builder of
protocol/keys.py, every QoS profile of protocol/qos.py and every message struct of
protocol/messages.py, so a key or a message cannot be added without the document saying so."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import msgspec

from vtpc.protocol import keys, qos
from vtpc.protocol import messages as msg

DOC = Path(__file__).resolve().parents[1] / "docs" / "protocol.md"
README = Path(__file__).resolve().parents[1] / "README.md"


def _public_functions(module: object) -> list[str]:
    return [
        name
        for name, f in inspect.getmembers(module, inspect.isfunction)
        if not name.startswith("_") and f.__module__ == getattr(module, "__name__", None)
    ]


def test_every_key_builder_is_in_the_document() -> None:
    text = DOC.read_text()
    builders = _public_functions(keys)
    assert {"scan", "cmd", "events", "task", "agent_token", "robot_of"} <= set(builders)
    missing = [name for name in builders if f"`{name}(" not in text]
    assert missing == [], f"docs/protocol.md does not name keys.{', keys.'.join(missing)}"


def test_every_qos_profile_is_in_the_document() -> None:
    text = DOC.read_text()
    profiles = [
        n for n, v in vars(qos).items() if n.isupper() and n[0] != "_" and isinstance(v, dict)
    ]
    assert profiles == ["SCAN", "CMD", "TRACE", "STATE", "EVENTS"]
    assert [p for p in profiles if f"`{p}`" not in text] == []


def test_every_message_struct_is_in_the_document() -> None:
    text = DOC.read_text()
    structs = [
        name
        for name, c in vars(msg).items()
        if inspect.isclass(c) and issubclass(c, msgspec.Struct) and c.__module__ == msg.__name__
    ]
    assert len(structs) == 15  # Scan, Command, PlannerParams, Task, ..., Finished
    missing = [name for name in structs if f"`{name}`" not in text]
    assert missing == [], f"docs/protocol.md does not name {', '.join(missing)}"


def test_every_key_in_the_document_is_one_the_builders_make() -> None:
    # each row of the key table: the key with W, K, NAME as placeholders, and its builder
    rows = re.findall(r"^\| `((?:vtpc/@v1|@vtpc)/[^`]+)` \| `(\w+)\(", DOC.read_text(), re.M)
    assert len(rows) == 10
    args = {"world": "W", "robot": 7, "name": "NAME"}
    for key, builder in rows:
        params = inspect.signature(getattr(keys, builder)).parameters
        assert getattr(keys, builder)(*(args[p] for p in params)) == re.sub(
            r"/K(?=/|$)", "/7", key
        ), builder


def test_readme_links_the_document_and_no_file_outside_the_repo() -> None:
    text = README.read_text()
    assert "(docs/protocol.md)" in text
    assert "../shared/" not in text
