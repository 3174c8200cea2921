"""Robot-id lists as text, one format both ways: ``vtpc-agent --id``, a manifest's ``ids``,
and every log line or error that names a set of robots.

The format is a comma list of ids and ranges ``A-B`` (inclusive): ``3``, ``0-63``,
``0,3,5-6``. ``format_ids`` writes a set of ids in its one canonical text: ascending, each
run of three or more consecutive ids as a range, so a 256-robot list stays one short line
and a log line and an error name the same robots the same way. ``parse_ids`` reads it back:
``parse_ids(format_ids(x)) == x`` for every ascending non-empty list of distinct
non-negative ids (tests/test_ids.py). It also reads what ``--id`` always took: any order
(kept: an agent process hosts its robots in the order written), spaces around the parts,
and two-element ranges (``5-6``).
"""

from __future__ import annotations

from collections.abc import Iterable

MAX_IDS = 100_000  # ids in one list: "0-9999999999" is an error, not 10^10 ints in memory


class InvalidIds(ValueError):
    """A robot-id list that does not parse; the message is one line and quotes the text."""


def format_ids(ids: Iterable[int]) -> str:
    """``{9, 0, 1, 2, 3, 7, 10}`` -> ``"0-3,7,9,10"``: ascending, each run of three or more
    consecutive ids written ``A-B``, every other id alone."""
    runs: list[list[int]] = []  # [first, last] of each run of consecutive ids
    for i in sorted(ids):
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    return ",".join(
        f"{a}-{b}" if b - a >= 2 else ",".join(map(str, range(a, b + 1))) for a, b in runs
    )


def parse_ids(text: str) -> list[int]:
    """``"3"`` -> [3]; ``"0-3"`` -> [0, 1, 2, 3]; ``"0,3,5-6"`` -> [0, 3, 5, 6], in the
    order written. Raises ``InvalidIds`` for anything else: an empty part, a part that is
    not ``K`` or ``A-B`` with ``A <= B``, an id listed twice, or more than ``MAX_IDS``."""
    out: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        try:
            a, b = (int(lo), int(hi)) if sep else (int(lo), int(lo))
            if b < a:
                raise ValueError
        except ValueError:
            raise InvalidIds(
                f"robot ids {text!r}: expected K, A-B or a comma list of them "
                "(e.g. 3, 0-63, 0,3,5-6)"
            ) from None
        if len(out) + (b - a + 1) > MAX_IDS:
            raise InvalidIds(f"robot ids {text!r}: more than {MAX_IDS} ids")
        out.extend(range(a, b + 1))
    # (no id is negative: a "-" always splits a range)
    seen: set[int] = set()
    for i in out:
        if i in seen:
            raise InvalidIds(f"robot ids {text!r}: robot {i} is listed twice")
        seen.add(i)
    return out
