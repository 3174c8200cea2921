"""The one command-line style of every vtpc-* command (beside the Zenoh flags of
``zenoh_cfg.py``): how ``--help`` reads, how lists are written, what a signal exits with.

- ``HelpFormatter``: every option's default is shown (appended as ``(default: X)`` unless
  the help already says what the default is), descriptions keep their line breaks.
- ``plain(text)``: a docstring as ``--help`` shows it, without reST markup (double
  backticks, ``:role:`` prefixes, single backticks, emphasis).
- ``CommaList``: a list option takes ``a,b`` (and, as before, ``a b``).
- ``Stop``: the event a signal sets, remembering which signal, so that every command exits
  with the shell's convention 128 + signal number: 130 after SIGINT, 143 after SIGTERM.

Nothing here imports Zenoh or any part of vtpc: the parsers of every command use it.
"""

from __future__ import annotations

import argparse
import re
import signal
import textwrap
import threading
from collections.abc import Callable, Sequence
from typing import Any

INTERRUPTED = 130  # the exit code a run reports when it was stopped (128 + SIGINT)

_ROLE = re.compile(r":[a-z]+:`([^`]*)`")  # :class:`Foo`, :func:`bar`
_LITERAL = re.compile(r"``([^`]*)``")  # ``code``
_TICKS = re.compile(r"`([^`]*)`")  # `text`
_EMPHASIS = re.compile(r"(?<![\w*])\*{1,2}(\S[^*]*?)\*{1,2}(?![\w*])")  # *word*, **word**


def plain(text: str) -> str:
    """``text`` (a docstring) without reST markup: ``x`` and `x` become x, :class:`Foo`
    becomes Foo, *x* and **x** become x. Line breaks and indentation stay."""
    out = _TICKS.sub(r"\1", _LITERAL.sub(r"\1", _ROLE.sub(r"\1", text)))
    return _EMPHASIS.sub(r"\1", out)


def describe(doc: str | None, paragraphs: int = 1) -> str:
    """The first ``paragraphs`` of a module docstring, as plain text (``plain``): what a
    command's ``--help`` opens with."""
    parts = (doc or "").strip().split("\n\n")
    return plain("\n\n".join(parts[:paragraphs]))


def _shown(value: object) -> str:
    """A default as ``--help`` shows it: lists comma-joined, strings as they are."""
    if isinstance(value, (list, tuple)):
        return ",".join(map(str, value)) or "none"
    return str(value)


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions keep their line breaks; every option's help ends with its default
    (``(default: X)``) unless it already names one, takes none (a flag, a required
    option) or has none (``None``: the help says what then happens)."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        # names such as vtpc-nav stay whole on a line
        return textwrap.wrap(" ".join(text.split()), width, break_on_hyphens=False)

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if "default" in text or "%(default)" in text:
            return text
        no_default = action.default in (None, argparse.SUPPRESS) or action.required
        if no_default or action.nargs == 0 or not action.option_strings:
            return text
        return f"{text} (default: {_shown(action.default).replace('%', '%%')})"


def parser(prog: str, doc: str | None, paragraphs: int = 1, **kw: Any) -> argparse.ArgumentParser:
    """An ``ArgumentParser`` in the vtpc style: ``HelpFormatter``, and the description taken
    from the module docstring ``doc`` (its first ``paragraphs``, without markup)."""
    kw.setdefault("formatter_class", HelpFormatter)
    return argparse.ArgumentParser(prog=prog, description=describe(doc, paragraphs), **kw)


def comma_list(item: Callable[[str], Any] = str) -> Callable[[str], list[Any]]:
    """An argparse ``type``: ``"a,b"`` -> ``[item("a"), item("b")]`` (empty parts dropped)."""

    def parse(text: str) -> list[Any]:
        return [item(part.strip()) for part in text.split(",") if part.strip()]

    return parse


class CommaList(argparse.Action):
    """A list option: ``--x a,b``, ``--x a b`` and ``--x a,b c`` all give ``[a, b, ...]``;
    given twice, the second adds to the first. Use with ``nargs="+"``; ``type`` converts
    each item."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kw: Any) -> None:
        self.item: Callable[[str], Any] = kw.pop("type", None) or str
        kw.setdefault("nargs", "+")
        super().__init__(option_strings, dest, **kw)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: str | Sequence[Any] | None,
        option_string: str | None = None,
    ) -> None:
        given = [values] if isinstance(values, str) else list(values or [])
        items: list[Any] = []
        for v in given:
            for part in str(v).split(","):
                if not part.strip():
                    continue
                try:
                    items.append(self.item(part.strip()))
                except (ValueError, argparse.ArgumentTypeError) as e:
                    parser.error(f"{option_string}: {e}")
        old = getattr(namespace, self.dest, None)
        keep = old if isinstance(old, list) and old is not self.default else []
        setattr(namespace, self.dest, [*keep, *items])


class Stop(threading.Event):
    """An event a signal sets; ``signum`` is the signal that set it (None: set in code)."""

    signum: int | None = None

    def by(self, signum: int) -> None:
        """Set by signal ``signum`` (the first signal is the one remembered)."""
        if self.signum is None:
            self.signum = signum
        self.set()

    def exit_code(self, code: int = INTERRUPTED) -> int:
        """``code`` as the command exits with it: a run's ``INTERRUPTED`` (130) becomes
        128 + the signal that stopped it (143 after SIGTERM); any other code is kept."""
        if code == INTERRUPTED and self.signum is not None:
            return 128 + self.signum
        return code


def exit_code(stop: threading.Event, code: int = INTERRUPTED) -> int:
    """``code`` as a stopped command exits with it (``Stop.exit_code``; a plain event that no
    signal set keeps ``code``)."""
    return stop.exit_code(code) if isinstance(stop, Stop) else code


def stop_on(stop: Stop, signals: Sequence[int] = (signal.SIGINT, signal.SIGTERM)) -> None:
    """Let SIGINT and SIGTERM set ``stop`` (every process's main loop watches one)."""
    for s in signals:
        signal.signal(s, lambda signum, _frame: stop.by(signum))
