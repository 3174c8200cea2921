"""One agent process's logic with no transport: ``AgentCore`` is one robot's per-pulse
pipeline (scan in -> command and trace out), ``AgentLoop`` the process's main loop over its
robots' cores, fed by an inbox of typed events (``ScanIn``, ``EventIn``, ``WorldLive``)
and answered through a ``Transport``. ``agents/node.py`` is the Zenoh shell that fills the
inbox and implements the transport; tests drive both with scripted inputs and a fake.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from vtpc.agents import planners
from vtpc.protocol import auth, keys
from vtpc.protocol import messages as msg

log = logging.getLogger("vtpc.agent")

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_DUPLICATE = 0, 1, 2, 3  # vtpc-agent's exit codes


# --- inbox events: what the shell's callbacks enqueue ---------------------------------------


@dataclass(frozen=True)
class WorldLive:
    """The world's exact token was declared (``up``) or went down."""

    up: bool


@dataclass(frozen=True)
class ScanIn:
    """A sample on ``robot/K/scan``."""

    key: str
    data: bytes  # empty when oversized: such a payload is never copied
    size: int  # [bytes] on the wire


@dataclass(frozen=True)
class EventIn:
    """A sample on ``events``."""

    data: bytes  # empty when oversized
    size: int  # [bytes] on the wire


AgentInbox = WorldLive | ScanIn | EventIn


class AgentCore:
    """One robot's planning state. ``on_scan`` is the whole per-pulse pipeline.

    ``task.binding_key`` is the key in the clear (``node._fetch_task`` unwraps it): every scan
    must carry the world's tag under it, and every command carries ours."""

    def __init__(
        self,
        task: msg.Task,
        planner: str | None = None,
        trace: bool = True,
        world: str = "default",
    ) -> None:
        self.task = task
        self.world = world
        self.mac = auth.BindingMac(task.binding_key, world, task.robot)
        self.planner = planners.make(planner or task.planner, task)
        self.n_sonars = len(task.sonar_poses)
        self.last_tick = -1
        self._last: msg.Command | None = None
        self.trace = trace  # build PlanTraces (off: --no-trace, no per-pulse conversions)
        self.bad_macs = 0  # scans dropped for a tag that did not verify

    def rebind(self, task: msg.Task) -> None:
        """A new binding (a resumed world): its key and tick count, the same planner."""
        self.task = task
        self.mac = auth.BindingMac(task.binding_key, self.world, task.robot)
        self.last_tick = -1
        self._last = None

    def finished(self, ev: msg.Finished) -> bool:
        """Whether ``ev`` is our world's: it carries a valid tag for our robot."""
        return self.mac.check_finished(ev, self.task.robot)

    def on_scan(
        self, scan: msg.Scan, want_trace: bool = True
    ) -> tuple[msg.Command, msg.PlanTrace | None] | None:
        """Plan for one scan: its command and, if traces are on and `want_trace` (someone
        subscribes to them), its PlanTrace. None (and nothing sent) for a scan without the
        world's tag, a stale or a malformed one; a repeated scan gets the command it already
        got and no trace (the viewer has it)."""
        if not self.mac.check_scan(scan):
            self.bad_macs += 1
            return None  # not from the world that bound us: forged, or another binding's
        if scan.tick == self.last_tick and self._last is not None:
            return self._last, None  # the world re-sent it: our command was lost or late
        if scan.tick <= self.last_tick or len(scan.ranges) != self.n_sonars:
            return None
        if not msg.finite(*scan.pose, *scan.ranges):
            return None
        self.last_tick = scan.tick
        t0 = time.perf_counter()
        pose = np.array(scan.pose, dtype=float)
        ranges = np.array(scan.ranges, dtype=float)
        vr, vl, res = self.planner.step(pose, ranges)
        compute_s = time.perf_counter() - t0
        wp = (float(res.waypoint[0]), float(res.waypoint[1]))
        cmd = self.mac.sign_command(scan.tick, float(vr), float(vl), wp, compute_s)
        self._last = cmd
        if not (self.trace and want_trace):
            return cmd, None
        trace = msg.PlanTrace(
            tick=scan.tick,
            t=scan.t,
            pose=scan.pose,
            goal=self.task.goal,
            waypoint=wp,
            points=[(float(x), float(y)) for x, y in res.points.tolist()],
            relevant=[bool(b) for b in res.relevant.tolist()],
            f_att=(float(res.f_att[0]), float(res.f_att[1])),
            f_rep=(float(res.f_rep[0]), float(res.f_rep[1])),
            f_total=(float(res.f_total[0]), float(res.f_total[1])),
            perception_radius=self.task.params.perception_radius,
            v_right=float(vr),
            v_left=float(vl),
            compute_s=compute_s,
            planner=self.planner.name,
        )
        return cmd, trace


# --- the loop ----------------------------------------------------------------------------


class Transport(Protocol):
    """What the agent loop needs of the bus (``ZenohTransport``; in tests, a fake)."""

    def send_cmd(self, cmd: msg.Command, robot: int) -> None: ...

    def send_trace(self, trace: msg.PlanTrace, robot: int) -> None: ...

    def traced(self, robot: int) -> bool:
        """Whether anyone subscribes to ``robot``'s traces now (a viewer)."""
        ...

    def fetch_task(self, robot: int, deadline: float, holder: auth.BindingMac) -> msg.Task:
        """Ask again for ``robot``'s task with the proof of ``holder``'s key, until
        ``deadline`` (monotonic); ``binding_key`` is empty when the world kept our binding."""
        ...


class AgentLoop:
    """The main loop of one agent process: its robots' cores, fed by the inbox, answered
    through ``transport``, until the world's ``Finished`` (for one of our robots, under its
    tag), a signal (``stop``) or the world's token gone longer than ``world_timeout``."""

    def __init__(
        self,
        cores: dict[int, AgentCore],
        transport: Transport,
        stop: threading.Event,
        world: str = "default",
        world_timeout: float = 30.0,
    ) -> None:
        self.cores = cores  # robot id -> its core
        self.transport = transport
        self.stop = stop
        self.world = world
        self.world_timeout = world_timeout  # [s] the world's token may be gone this long
        self.rejected: dict[str, int] = {}  # "scan:KIND" / "event:KIND" -> count
        self.world_gone_at: float | None = None  # [s] monotonic, while the token is down

    def run(self, inbox: queue.Queue[AgentInbox]) -> int:
        """Serve until the end; returns the exit code."""
        while not self.stop.is_set():
            try:
                item = inbox.get(timeout=0.1)
            except queue.Empty:
                gone = self.world_gone_at
                if gone is not None and time.monotonic() - gone > self.world_timeout:
                    log.error(
                        "world %r gone for more than %.1f s: exiting",
                        self.world,
                        self.world_timeout,
                    )
                    return EXIT_ERROR
                continue
            match item:
                case ScanIn():
                    self._on_scan(item)
                case EventIn():
                    if self._on_event(item):
                        break
                case WorldLive(up=up):
                    self._on_world(up)
        return EXIT_OK

    def _reject(self, kind: str, detail: str, what: str = "scan") -> None:
        """Count a dropped scan or event; log the first of each kind of each."""
        key = f"{what}:{kind}"
        if self.rejected.setdefault(key, 0) == 0:
            log.warning("dropped a message: %s (%s); further ones are only counted", kind, detail)
        self.rejected[key] += 1

    def _on_scan(self, item: ScanIn) -> None:
        scan_rid = keys.robot_of(item.key)
        core = self.cores.get(scan_rid) if scan_rid is not None else None
        if item.size > msg.MAX_PAYLOAD:
            self._reject("oversized", f"a scan of {item.size} bytes")
            return
        try:
            scan: msg.Scan = msg.decode(item.data, msg.Scan)
        except msg.BadMessage as e:
            self._reject(e.kind, str(e))
            return
        if core is None:
            return
        rid = core.task.robot
        # a trace is built and sent only while someone subscribes to it (a viewer): at 256
        # robots, traces nobody reads were half of an agent's Zenoh puts; with --no-trace
        # the per-pulse matching query is skipped too
        bad = core.bad_macs
        out = core.on_scan(scan, core.trace and self.transport.traced(rid))
        if core.bad_macs > bad:
            self._reject("bad_mac", f"robot {rid}: a scan without the world's tag")
        if out is None:
            return
        self.transport.send_cmd(out[0], rid)
        if out[1] is not None:
            self.transport.send_trace(out[1], rid)

    def _on_event(self, item: EventIn) -> bool:
        """True when the event is our world's ``Finished``: the loop ends."""
        if item.size > msg.MAX_PAYLOAD:
            self._reject("oversized", f"an event of {item.size} bytes", "event")
            return False
        try:
            ev: msg.Event = msg.decode(item.data, msg.Event)
        except msg.BadMessage:
            return False
        if not isinstance(ev, msg.Finished):
            return False
        if any(c.finished(ev) for c in self.cores.values()):
            log.info("world finished (%s) at t=%.2f s", ev.reason, ev.t)
            return True
        self._reject("bad_mac", "a Finished without the world's tag for our robots", "event")
        return False

    def _on_world(self, up: bool) -> None:
        if not up:
            log.warning("world token lost; waiting up to %.1f s", self.world_timeout)
            self.world_gone_at = time.monotonic()
            return
        if self.world_gone_at is not None:
            log.info("world is back: asking for the tasks again")
            again = time.monotonic() + self.world_timeout
            for rid, core in list(self.cores.items()):
                # with the proof of our key: the same world (after a cut longer than the
                # lease) keeps our binding; a resumed one has none and binds anew
                task = self.transport.fetch_task(rid, again, core.mac)
                if task.binding_key:
                    core.rebind(task)
        self.world_gone_at = None
