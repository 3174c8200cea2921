"""Robot-id lists as the world's log lines and refusals print them."""

from __future__ import annotations

from collections.abc import Iterable


def format_ids(ids: Iterable[int]) -> str:
    """Ids with runs of three or more shortened, "0-3,7,9,10": a 256-robot list stays one
    short line (and reads like ``vtpc-agent --id``)."""
    runs: list[list[int]] = []
    for i in sorted(ids):
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    return ",".join(
        f"{a}-{b}" if b - a >= 2 else ",".join(map(str, range(a, b + 1))) for a, b in runs
    )
