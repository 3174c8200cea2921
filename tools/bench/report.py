"""The one table writer of ``vtpc-bench``: markdown and CSV text from rows of dicts.

A table is a list of rows (dicts keyed by column) and a sequence of ``Column``s. The markdown
right-aligns every column but those marked ``left`` (words: a scenario, a planner, a finish
reason) and formats each cell with ``fmt`` unless the caller passes its own ``cell``. The CSV
has the keys as its header and the raw values (None as an empty field: what a spreadsheet
reads as missing), unless a ``value`` function formats them.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

Row = Mapping[str, Any]


@dataclass(frozen=True)
class Column:
    """One column: its key in the rows (and the CSV header), its markdown title, the decimals
    of a float in the markdown, and whether it is a word column (left-aligned)."""

    key: str
    title: str
    digits: int = 3
    left: bool = False


def fmt(v: Any, digits: int = 3, *, none: str = "-", no: str = "NO") -> str:
    """A cell: None -> ``none``, a bool -> "yes" / ``no``, a float with ``digits`` decimals,
    anything else as ``str``. ``no`` defaults to capitals so a failure stands out."""
    if v is None:
        return none
    if isinstance(v, bool):
        return "yes" if v else no
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def _cell(row: Row, c: Column) -> str:
    return fmt(row.get(c.key), c.digits)


def markdown(
    rows: Sequence[Row],
    columns: Sequence[Column],
    cell: Callable[[Row, Column], str] = _cell,
) -> str:
    """A markdown table: titles, the alignment rule, one line per row."""
    head = "| " + " | ".join(c.title for c in columns) + " |"
    rule = "|" + "|".join("---" if c.left else "---:" for c in columns) + "|"
    body = ["| " + " | ".join(cell(r, c) for c in columns) + " |" for r in rows]
    return "\n".join([head, rule, *body]) + "\n"


def _raw(row: Row, c: Column) -> Any:
    return row.get(c.key)


def to_csv(
    rows: Sequence[Row],
    columns: Sequence[Column],
    value: Callable[[Row, Column], Any] = _raw,
) -> str:
    """CSV text: the keys, then one line per row (``value`` of each cell; None is empty)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([c.key for c in columns])
    w.writerows([value(r, c) for c in columns] for r in rows)
    return buf.getvalue()
