"""Every Zenoh key expression vtpc uses is built here and nowhere else (DESIGN.md, "Zenoh keys").

Names are validated before they enter a key: a world called ``**`` or a robot id of ``-1``
is an error, never a wildcard (a public robot driver once published commands on
``**/command`` because a prefix was ``**``).
"""

from __future__ import annotations

import re

PREFIX = "vtpc/@v1"
_NAME = re.compile(r"[A-Za-z0-9_-]+")
# every fixed segment of our keys: a world named like one would read as another key
SEGMENTS = frozenset(
    [
        "vtpc",
        "robot",
        "scan",
        "cmd",
        "trace",
        "state",
        "events",
        "srv",
        "task",
        "scenario",
        "world",
        "agent",
        "viz",
    ]
)


class InvalidName(ValueError):
    """A world name or robot id that cannot be part of a key expression."""


def check_world(world: str) -> str:
    """Return ``world`` if it is a valid world name (``[A-Za-z0-9_-]+``, not one of the
    fixed key segments such as ``robot``), else raise."""
    if not isinstance(world, str) or not _NAME.fullmatch(world):
        raise InvalidName(
            f"invalid world name {world!r}: use letters, digits, '_' or '-' "
            "(no '*', '/', '$' or spaces)"
        )
    if world in SEGMENTS:
        raise InvalidName(
            f"invalid world name {world!r}: it is a segment of vtpc's keys "
            f"({', '.join(sorted(SEGMENTS))}); choose another"
        )
    return world


def check_robot(robot: int) -> int:
    """Return ``robot`` if it is a non-negative int (bools are refused), else raise."""
    if isinstance(robot, bool) or not isinstance(robot, int) or robot < 0:
        raise InvalidName(f"invalid robot id {robot!r}: must be a non-negative integer")
    return robot


def _robot(world: str, robot: int, leaf: str) -> str:
    return f"{PREFIX}/{check_world(world)}/robot/{check_robot(robot)}/{leaf}"


def scan(world: str, robot: int) -> str:
    return _robot(world, robot, "scan")


def cmd(world: str, robot: int) -> str:
    return _robot(world, robot, "cmd")


def trace(world: str, robot: int) -> str:
    return _robot(world, robot, "trace")


def all_cmds(world: str) -> str:
    """Wildcard the world subscribes to for every robot's command."""
    return f"{PREFIX}/{check_world(world)}/robot/*/cmd"


def all_traces(world: str) -> str:
    return f"{PREFIX}/{check_world(world)}/robot/*/trace"


def all_scans(world: str) -> str:
    return f"{PREFIX}/{check_world(world)}/robot/*/scan"


def state(world: str) -> str:
    return f"{PREFIX}/{check_world(world)}/state"


def events(world: str) -> str:
    return f"{PREFIX}/{check_world(world)}/events"


def task(world: str, robot: int) -> str:
    return f"{PREFIX}/{check_world(world)}/srv/task/{check_robot(robot)}"


def all_tasks(world: str) -> str:
    return f"{PREFIX}/{check_world(world)}/srv/task/*"


def scenario(world: str) -> str:
    return f"{PREFIX}/{check_world(world)}/srv/scenario"


def world_token(world: str) -> str:
    return f"@vtpc/{check_world(world)}/world"


def agent_token(world: str, robot: int) -> str:
    return f"@vtpc/{check_world(world)}/agent/{check_robot(robot)}"


def all_agent_tokens(world: str) -> str:
    return f"@vtpc/{check_world(world)}/agent/*"


def viz_token(world: str, name: str) -> str:
    """Liveliness token of a Rerun bridge (``name``, e.g. its pid) watching ``world``."""
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise InvalidName(f"invalid viz name {name!r}: use letters, digits, '_' or '-'")
    return f"@vtpc/{check_world(world)}/viz/{name}"


def robot_of(key: str) -> int | None:
    """The robot id in a ``vtpc/@v1/W/robot/K/LEAF``, ``vtpc/@v1/W/srv/task/K`` or
    ``@vtpc/W/agent/K`` key, read at its fixed position; None if absent or malformed (a key
    from a hostile session may hold anything)."""
    parts = key.split("/")
    if parts[:2] == PREFIX.split("/") and len(parts) == 6:
        if parts[3] == "robot":
            text = parts[4]
        elif parts[3:5] == ["srv", "task"]:
            text = parts[5]
        else:
            return None
    elif parts[0] == "@vtpc" and len(parts) == 4 and parts[2] == "agent":
        text = parts[3]
    else:
        return None
    if text.isascii() and text.isdigit() and len(text) < 10:
        return int(text)
    return None
