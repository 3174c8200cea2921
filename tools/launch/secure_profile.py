"""What ``vtpc-router`` checks before it starts, and how it reads Zenoh's access-control log.

Pure parts (no Zenoh session, no threads): ``refusal`` reads a router config (its JSON, as
``zenoh.Config.get_json`` gives it) and says in one line why it must not start, or None;
``parse_acl_line`` turns one line of Zenoh's access-control log into a typed event and
``AclTally`` counts them, one log line per kind.

*The secure profile* is a config that enables access control or user/password
authentication: such a router trusts the identity of whoever is on the other end of a link,
which only holds on links that are encrypted and authenticated. So every endpoint it
listens on or connects to must be TLS or QUIC (``tls/``, ``quic/``); a plain ``tcp/``,
``udp/``, ``ws/``... one is refused. In every config, a private key or credentials file
that its group or others may read (``mode & 0o077``) is refused too.

Zenoh (1.10) logs each access-control decision at *trace* level on the target
``zenoh::net::routing::interceptor::access_control``, allowed and denied alike, naming the
session's zid and, the first time, its subject (``Interface(lo)+CertCommonName(robot0)+
Transport(Tls)+<zid>``); a session that matches no subject gets one *info* line and the
default permission on everything, with no line per message.
"""

from __future__ import annotations

import re
import stat
from collections import Counter
from pathlib import Path

import msgspec

ACL_TARGET = "zenoh::net::routing::interceptor::access_control"
ENCRYPTED = ("tls", "quic")
# (config key, what it holds): the files a config names that hold a secret
SECRET_FILES = (
    ("transport/auth/usrpwd/dictionary_file", "credentials"),
    ("transport/auth/pubkey/private_key_file", "private key"),
    ("transport/link/tls/listen_private_key", "private key"),
    ("transport/link/tls/connect_private_key", "private key"),
)


def _get(conf: dict[str, object], key: str) -> object:
    v: object = conf
    for part in key.split("/"):
        if not isinstance(v, dict):
            return None
        v = v.get(part)
    return v


def is_secure(conf: dict[str, object]) -> bool:
    """A config with access control or user/password authentication on."""
    return bool(_get(conf, "access_control/enabled")) or bool(
        _get(conf, "transport/auth/usrpwd/dictionary_file")
    )


def endpoints(conf: dict[str, object], which: str, mode: str = "router") -> list[str]:
    """``listen`` or ``connect`` endpoints, a plain list or the per-mode dict Zenoh keeps
    when the config sets none (the router default listens on ``tcp/[::]:7447``)."""
    v = _get(conf, f"{which}/endpoints")
    if isinstance(v, dict):
        v = v.get(mode, [])
    return [str(e) for e in v] if isinstance(v, list) else []


def refusal(conf: dict[str, object]) -> str | None:
    """Why this router config must not start (one line), or None."""
    if is_secure(conf):
        for which, verb in (("listen", "listen on"), ("connect", "connect to")):
            for ep in endpoints(conf, which):
                proto = ep.split("/", 1)[0]
                if proto not in ENCRYPTED:
                    return (
                        f"the secure profile (access control or authentication on) must not "
                        f"{verb} plain {proto}: {ep}; use tls/ (or quic/) endpoints"
                    )
    for key, what in SECRET_FILES:
        name = _get(conf, key)
        if not name:
            continue
        try:
            mode = Path(str(name)).stat().st_mode
        except OSError as e:
            return f"{key}: {name}: {e.strerror}"
        if mode & 0o077:
            return (
                f"{what} file {name} is mode {stat.S_IMODE(mode):04o}: it must be readable "
                f"by its owner only (chmod 600 {name})"
            )
    return None


# --- Zenoh's access-control log -------------------------------------------------------------


class Decision(msgspec.Struct, frozen=True):
    """One access-control decision. ``cached``: Zenoh used the result it computed when the
    key expression was declared (the line does not name the subject then)."""

    thread: str
    zid: str
    allowed: bool
    action: str  # e.g. "Put (ingress)"
    key: str
    subject: str = ""
    cached: bool = False


class Caching(msgspec.Struct, frozen=True):
    """Zenoh computes, for a key expression being declared, its decision on every kind of
    message (one ``Decision`` line each, on the same thread): those are not messages."""

    thread: str
    flow: str  # "ingress" / "egress"
    key: str


class NoSubject(msgspec.Struct, frozen=True):
    """A session that matches no ACL subject: the default permission applies to it."""

    zid: str
    default: str  # "Deny" or "Allow"


AclEvent = Decision | Caching | NoSubject

# the kinds of message Zenoh decides on when it caches a key expression (access_control.rs,
# compute_keyexpr_cache): query, reply, put, delete, subscriber, queryable, token,
# liveliness query, liveliness subscriber
CACHED_KINDS = 9
_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_THREAD = re.compile(r"ThreadId\((\d+)\)")
_DECISION = re.compile(
    r"^(?P<cached>Using cached result: )?(?P<zid>[0-9a-f]+)(?: on (?P<subject>\S+))? is "
    r"(?P<un>un)?authorized to (?P<action>.+?) on (?P<key>\S+)\s*$"
)
_ERROR = re.compile(
    r"^(?P<zid>[0-9a-f]+) on (?P<subject>\S+) has an authorization error to "
    r"(?P<action>.+?) on (?P<key>\S+):"
)
_CACHING = re.compile(r"^ACL \((?P<flow>\w+)\): caching permissions for `(?P<key>[^`]+)`")
_NO_SUBJECT = re.compile(
    r"^(?P<zid>[0-9a-f]+) did not match any configured ACL subject\. "
    r"Default permission `(?P<default>\w+)`"
)


_NAMED = re.compile(r"(CertCommonName|Username)\(([^)]*)\)")


def name_of(zid: str, subject: str) -> str:
    """``zid (cn robot0)`` from a subject ``Interface(lo)+CertCommonName(robot0)+...``
    (``user NAME`` for a Username; the bare zid when it shows neither)."""
    tags = {"CertCommonName": "cn", "Username": "user"}
    names = [f"{tags[k]} {v}" for k, v in _NAMED.findall(subject)]
    return f"{zid} ({', '.join(names)})" if names else zid


def parse_acl_line(line: str) -> AclEvent | None:
    """The access-control event in one line of Zenoh's log, or None for any other line."""
    line = _ANSI.sub("", line)
    head, sep, text = line.partition(f"{ACL_TARGET}:")
    if not sep:
        return None
    text = text.strip()
    t = _THREAD.search(head)
    thread = t[1] if t else ""
    if m := _DECISION.match(text):
        return Decision(
            thread,
            m["zid"],
            m["un"] is None,
            m["action"],
            m["key"],
            m["subject"] or "",
            m["cached"] is not None,
        )
    if m := _ERROR.match(text):
        return Decision(thread, m["zid"], False, m["action"], m["key"], m["subject"])
    if m := _CACHING.match(text):
        return Caching(thread, m["flow"], m["key"])
    if m := _NO_SUBJECT.match(text):
        return NoSubject(m["zid"], m["default"])
    return None


class AclTally:
    """Counts denied messages per session and kind (action, key). ``note`` gives the log
    lines an event deserves: a session's subject the first time Zenoh names it, the first
    denied message of each kind, a session that matches no subject; nothing for the rest.
    A session is named by its zid and the certificate common name / user name its subject
    shows (``zid (cn robot0)``).
    The decisions Zenoh computes while caching a key expression are not messages: the
    ``CACHED_KINDS`` decision lines on that key that follow a ``Caching`` line on its
    thread are skipped (one line each as long as a session matches one subject, as
    router.json5 has it: one subject per identity)."""

    def __init__(self) -> None:
        self.denied: dict[str, Counter[tuple[str, str]]] = {}
        self.names: dict[str, str] = {}  # zid -> "zid (cn robot0)", once its subject is known
        self._caching: dict[str, tuple[Caching, int]] = {}  # thread -> (marker, lines left)

    def _in_cache_window(self, ev: Decision) -> bool:
        w = self._caching.pop(ev.thread, None)
        if w is None or ev.cached:
            return False
        mark, left = w
        if ev.key != mark.key or not ev.action.endswith(f"({mark.flow})"):
            return False
        if left > 1:
            self._caching[ev.thread] = (mark, left - 1)
        return True

    def note(self, ev: AclEvent) -> list[str]:
        match ev:
            case Caching():
                self._caching[ev.thread] = (ev, CACHED_KINDS)
                return []
            case NoSubject():
                return [
                    f"acl: {ev.zid} matches no subject: default permission {ev.default.lower()}"
                ]
            case Decision():
                out = []
                if ev.subject and ev.zid not in self.names:
                    self.names[ev.zid] = name_of(ev.zid, ev.subject)
                    out.append(f"acl: {self.names[ev.zid]} is {ev.subject}")
                if self._in_cache_window(ev) or ev.allowed:
                    return out
                kinds = self.denied.setdefault(ev.zid, Counter())
                kinds[(ev.action, ev.key)] += 1
                if kinds[(ev.action, ev.key)] == 1:
                    name = self.names.get(ev.zid, ev.zid)
                    out.append(f"denied: {name} {ev.action} on {ev.key}")
                return out
        return []

    def summary(self, zid: str) -> str:
        """``, N messages denied`` for a closing session (or ``""``); forgets its count (its
        subject stays known: Zenoh names it again while the session's declarations go)."""
        n = sum(self.denied.pop(zid, Counter()).values())
        return f", {n} messages denied" if n else ""
