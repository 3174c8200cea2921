"""The journal that makes ``vtpc-bench sweep`` resumable: ``OUT/sweep.jsonl``, one line per
finished run, ``{"key": ..., "result": ...}`` (``Run.key``; ``inproc.run``'s result),
appended and flushed to disk as each run ends. A restart reads it and runs only the keys it
lacks; the tables are written from it, in the sweep's order, so a resumed sweep's tables are
an uninterrupted one's.

A sweep killed while writing leaves at most a torn last line: reading skips any line that
is not a whole JSON object, and that run simply runs again.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

JOURNAL = "sweep.jsonl"


def digest(text: str) -> str:
    """A short fingerprint of a scenario's TOML, part of a run's key."""
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def read(out: Path) -> dict[str, dict[str, Any]]:
    """Key -> result of every whole line of ``out``'s journal (none if there is none); a
    key written twice keeps its last result."""
    path = out / JOURNAL
    if not path.exists():
        return {}
    done: dict[str, dict[str, Any]] = {}
    with path.open() as f:
        for line in f:
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue  # torn by a kill; the run will run again
            if isinstance(rec, dict) and isinstance(rec.get("key"), str) and "result" in rec:
                done[rec["key"]] = rec["result"]
    return done


class Journal:
    """Appends one run per line; open for the length of a sweep (``with Journal(out) as j``)."""

    def __init__(self, out: Path) -> None:
        out.mkdir(parents=True, exist_ok=True)
        path = out / JOURNAL
        torn = path.exists() and path.stat().st_size > 0 and not path.read_bytes().endswith(b"\n")
        self._f = path.open("a")
        if torn:  # end the torn line, so that it does not swallow the next run's
            self._f.write("\n")

    def add(self, key: str, result: dict[str, Any]) -> None:
        """One finished run, on disk before this returns (a kill after it keeps the run)."""
        self._f.write(json.dumps({"key": key, "result": result}) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: object) -> None:
        self._f.close()
