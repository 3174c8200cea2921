"""Can a Rerun viewer window open here? Asked before one is spawned (vtpc-run --viz,
vtpc-viz --spawn), so that a host without a display says so in one line and the run goes
on without a viewer, instead of a viewer dying in a log and the bridge waiting on it.

The viewer is a native window: on Linux it needs an X11 or Wayland display (the variables
its toolkit, winit, reads), anywhere it needs the ``rerun`` executable (rerun-sdk installs
it beside the interpreter).
"""

from __future__ import annotations

import os
import shutil
import sys
from collections.abc import Mapping
from pathlib import Path

DISPLAY_VARS = ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET")


def viewer_executable() -> str | None:
    """The ``rerun`` viewer beside this interpreter, else on PATH, else None."""
    beside = Path(sys.executable).with_name("rerun")
    return str(beside) if beside.exists() else shutil.which("rerun")


def viewer_problem(
    env: Mapping[str, str] | None = None, platform: str = sys.platform, exe: str | None = ""
) -> str | None:
    """Why no viewer window can open here (one phrase), or None when one can. ``env``,
    ``platform`` and ``exe`` (the viewer's path; ``""``: look it up) default to this
    process's."""
    env = os.environ if env is None else env
    if platform.startswith("linux") and not any(env.get(v) for v in DISPLAY_VARS):
        return "no display (DISPLAY and WAYLAND_DISPLAY are unset)"
    if (viewer_executable() if exe == "" else exe) is None:
        return "no Rerun viewer installed (the rerun executable of rerun-sdk)"
    return None
