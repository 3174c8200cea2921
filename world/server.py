"""``vtpc-world``: the Zenoh shell around the pure ``world.sim.World``.

One inbox of typed events (``CmdIn``, ``LiveIn``, ``QueryIn``) is fed by the minimal Zenoh
callbacks of ``world.bus`` — they only copy bytes and enqueue — and drained by the main
loop, which also replies to queries. Each tick: publish scan k to every driving robot that
has a binding, let the clock (``world.clocks``: lockstep or realtime) gather the commands,
integrate one dt, publish state and events, record the tick.

The parts with one job each live beside this wiring: who may command a robot
(``world.bindings``), whether a command is admitted (``world.admission``), the answers to
task queries (``world.tasks``), the messages built from the world's state
(``world.views``), the run record (``world.recorder``) and the metrics
(``world.metrics``). Deterministic under lockstep: nothing here reads the wall clock to
decide what a robot does.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from vtpc.protocol import auth, keys
from vtpc.protocol import messages as msg
from vtpc.protocol.ids import format_ids
from vtpc.protocol.types import FinishReason
from vtpc.world.admission import Accept, Reject, admit
from vtpc.world.bindings import LEASE_S, Bindings
from vtpc.world.bus import CmdIn, InboxItem, LiveIn, QueryIn, WorldBus
from vtpc.world.clocks import AgentsLost, Lockstep, Realtime, wait_for_agents
from vtpc.world.metrics import RunMetrics
from vtpc.world.recorder import Recorder
from vtpc.world.scenario_types import Scenario
from vtpc.world.sim import DRIVING, REACHED, World
from vtpc.world.tasks import TaskService
from vtpc.world.views import WorldViews

if TYPE_CHECKING:
    import zenoh

log = logging.getLogger("vtpc.world")


@dataclass(frozen=True)
class ServerConfig:
    world: str = "default"
    clock: str = "lockstep"
    step_timeout: float = 2.0  # [s] lockstep: longest wait for one tick's commands
    agent_timeout: float = 30.0  # [s] wait for every agent before tick 0
    rate: float | None = None  # [Hz] realtime: ticks per wall second (default 1/dt)
    checkpoint_every: float = 1.0  # [s] of sim time between checkpoints (with --record)
    watchdog: float = 0.5  # [s] realtime: stop a robot whose newest command is older
    record: Path | None = None
    planner_override: str | None = None
    agent_lease: float = LEASE_S  # [s] a live robot with no valid command this long is lost
    fleet: auth.FleetKey | None = None  # authenticates the task exchange (--fleet-key-file)
    resume: bool = False  # continue the run recorded in ``record`` from its checkpoint


class WorldServer:
    """One world on one Zenoh session: ``run`` serves it until the run ends. Raises
    OSError, ValueError or KeyError when ``cfg.resume`` finds nothing to continue."""

    def __init__(self, sc: Scenario, cfg: ServerConfig, stop: threading.Event | None = None):
        self.sc = sc
        self.cfg = cfg
        self.stop = stop if stop is not None else threading.Event()
        self.world = w = World(sc)
        self.inbox: queue.Queue[InboxItem] = queue.Queue()
        self.bindings = Bindings(cfg.world, list(w.ids), cfg.fleet, lease=cfg.agent_lease)
        self.views = WorldViews(w, self.bindings.live)
        self.recorder = Recorder(cfg.record, sc)
        self.metrics = (
            self.recorder.resume(w)
            if cfg.resume
            else RunMetrics.of(sc, cfg.clock, cfg.planner_override)
        )
        self.tasks = TaskService(
            sc, cfg.world, w.index, cfg.fleet, cfg.planner_override, format_ids(w.ids)
        )
        period = 1.0 / cfg.rate if cfg.rate else sc.dt  # [s] realtime: wall time per tick
        self.clock: Lockstep | Realtime = (
            Lockstep(self, self.bindings, self.metrics, w.ids, cfg.step_timeout, cfg.agent_timeout)
            if cfg.clock == "lockstep"
            else Realtime(self, self.bindings, self.metrics, w.ids, period, cfg.watchdog)
        )
        self.started = False  # tick 0 (or the resumed tick) has begun
        self.bus: WorldBus | None = None  # run() declares it on its session
        self._pub_times: dict[int, float] = {}  # tick -> perf_counter when its scans went out
        self._sent: dict[int, set[int]] = {}  # tick -> robot indices sent its scan
        self._resent: dict[int, set[int]] = {}  # tick -> those sent it more than once
        self._logged: set[tuple[str, bool]] = set()  # (reject kind, echo) logged once

    # --- wiring --------------------------------------------------------------------------

    def run(self, session: zenoh.Session) -> int:
        """Serve until every robot is done, ``max_time``, a lost fleet or ``stop``; returns
        the exit code (0 finished, 1 agents missing or lost, 130 interrupted)."""
        self.bus = WorldBus(session, self.cfg.world, self.world.ids, self.inbox)
        self.recorder.open()
        log.info(
            "world %r up: scenario %s, %d robots (ids %s), clock %s",
            self.cfg.world,
            self.sc.name,
            self.world.n,
            format_ids(self.world.ids),
            self.cfg.clock,
        )
        t0 = time.perf_counter()
        try:
            code, reason = self._run_clock()
        finally:
            wall = time.perf_counter() - t0
            self.recorder.close()
        self._finish(reason, wall)
        return code

    # --- inbox ---------------------------------------------------------------------------

    def drain(self, timeout_s: float, cmds: dict[int, msg.Command]) -> None:
        """Handle inbox items for up to ``timeout_s`` seconds (returns after the first item,
        with every item queued by then); admitted commands land in ``cmds``."""
        try:
            item = self.inbox.get(timeout=max(0.0, timeout_s))
        except queue.Empty:
            return
        while True:
            match item:
                case CmdIn():
                    self._on_cmd(item, cmds)
                case LiveIn(key=key, up=up):
                    self._on_live(key, up)
                case QueryIn():
                    self._on_query(item)
            try:
                item = self.inbox.get_nowait()
            except queue.Empty:
                return

    def _reject(self, kind: str, detail: str, echo: bool = False) -> None:
        """Count a dropped message; log the first of each kind (an echo: at info level,
        expected by design, see world/admission.py)."""
        self.metrics.reject(kind)
        if (kind, echo) in self._logged:
            return
        self._logged.add((kind, echo))
        if echo:
            log.info(
                "%s (%s): the answer to a scan sent again; expected, further ones are only counted",
                kind,
                detail,
            )
        else:
            log.warning(
                "dropped a message: %s (%s); further ones of this kind are only counted",
                kind,
                detail,
            )

    def _on_cmd(self, ev: CmdIn, cmds: dict[int, msg.Command]) -> None:
        w = self.world
        verdict = admit(
            ev.key,
            ev.data,
            ev.size,
            index=w.index,
            bindings=self.bindings,
            tick=w.tick,
            lockstep=self.clock.lockstep,
            answered=cmds,
            newest=self.clock.newest,
            now=time.monotonic(),
            resent=self._resent,
        )
        if verdict.joined is not None:
            log.info("agent %d is up", w.ids[verdict.joined])
            if self.started:
                self._event(msg.AgentJoined(w.tick, w.t, w.ids[verdict.joined]))
        match verdict:
            case Reject(kind=kind, detail=detail, echo=echo):
                self._reject(kind, detail, echo)
            case Accept(index=i, cmd=c):
                cmds[i] = c
                self.clock.accepted(i, c, ev.t_recv)
                t_pub = self._pub_times.get(c.tick) if self.started else None
                self.metrics.command(i, c.compute_s, None if t_pub is None else ev.t_recv - t_pub)

    def _on_live(self, key: str, up: bool) -> None:
        """A token counts for nothing (anyone may declare one); only its going down is news:
        a crashed agent's token goes at once, long before the lease would tell. Only the
        exact key counts: a wildcard token (``@vtpc/**``) matches ours but is not one."""
        rid = keys.robot_of(key)
        i = self.world.index.get(rid) if rid is not None else None
        if i is None or rid is None or key != keys.agent_token(self.cfg.world, rid):
            return
        if not up and self.bindings.token_down(i):
            self.lost(i, "its token went down")

    def lost(self, i: int, why: str) -> None:
        """Robot ``i``'s agent is lost: its robot stops (everyone hears ``AgentLost``)."""
        rid = self.world.ids[i]
        self.clock.forget(i)
        log.warning("agent %d lost at tick %d (%s): its robot stops", rid, self.world.tick, why)
        self._event(msg.AgentLost(self.world.tick, self.world.t, rid))

    def _on_query(self, q: QueryIn) -> None:
        try:
            answer = self.tasks.answer(q.key, q.data, q.size, self.bindings, time.monotonic())
            for kind, detail in answer.rejects:
                self._reject(kind, detail)
            if answer.note:
                log.debug("%s", answer.note)
            (q.reply if answer.ok else q.reply_err)(answer.payload)
        except Exception as e:  # a broken query must not stop the world
            self._reject("bad_query", f"{q.key}: {e}")

    def _event(self, ev: msg.Event) -> None:
        assert self.bus is not None, "run() declares the bus"
        self.bus.event(ev)

    # --- the tick ------------------------------------------------------------------------

    def _run_clock(self) -> tuple[int, FinishReason]:
        w = self.world
        cmds: dict[int, msg.Command] = {}  # this tick's commands (tick 0: those from the wait)
        need = set(np.flatnonzero(w.status == DRIVING).tolist())
        if not wait_for_agents(self, self.bindings, need, self.cfg.agent_timeout, w.ids, cmds):
            return (130, "interrupted") if self.stop.is_set() else (1, "agents_missing")
        self.started = True
        if self.recorder.resumed:
            log.info("resumed at tick %d (t=%.2f s)", w.tick, w.t)
        else:
            self._event(msg.Started(w.tick, w.t, list(w.ids)))
            self.recorder.tick(w, self.views.robot_states())
            self.recorder.checkpoint(w, self.metrics)
        every = max(1, round(self.cfg.checkpoint_every / self.sc.dt))
        max_ticks = math.floor(self.sc.max_time / self.sc.dt + 1e-9)
        self.clock.start()
        while True:
            if self.stop.is_set():
                return 130, "interrupted"
            if w.done():
                return 0, "all_done"
            if w.tick >= max_ticks:
                return 0, "max_time"
            driving = np.flatnonzero(w.status == DRIVING)
            self.drain(0.0, cmds)  # queries, tokens, late commands: every tick, whatever the clock
            self._publish_scans(driving, cmds)
            try:
                got = self.clock.collect(driving, cmds, self._pub_times[w.tick])
            except AgentsLost:
                return 1, "agents_lost"
            if got is None:
                continue  # interrupted while the clock was held
            self._advance(got)
            cmds = {}
            if w.tick % every == 0:
                self.recorder.checkpoint(w, self.metrics)

    def send_scan(self, i: int) -> None:
        """Robot ``i``'s scan of this tick, tagged under its binding (no binding: no scan —
        nobody could tell it from a forged one)."""
        b = self.bindings.get(i)
        if b is not None:
            assert self.bus is not None, "run() declares the bus"
            sent = self._sent.setdefault(self.world.tick, set())
            if i in sent:
                self._resent.setdefault(self.world.tick, set()).add(i)
            sent.add(i)
            self.bus.scan(i, self.views.scan(i, b.mac))

    def _publish_scans(self, driving: np.ndarray, answered: dict[int, msg.Command]) -> None:
        w = self.world
        self.views.ranges()
        self._pub_times[w.tick] = time.perf_counter()
        for kept in (self._pub_times, self._sent, self._resent):
            kept.pop(w.tick - 256, None)
        for i in self.bindings.bound(driving.tolist()):
            if i not in answered:  # (tick 0: those that answered it before the start)
                self.send_scan(i)

    def _advance(self, cmds: dict[int, msg.Command]) -> None:
        """Integrate one dt with ``cmds`` (robots without one get zero speeds)."""
        w = self.world
        t_step = time.perf_counter()
        vr = np.zeros(w.n)
        vl = np.zeros(w.n)
        for i, cmd in cmds.items():
            vr[i], vl[i] = cmd.v_right, cmd.v_left
        before = w.poses[:, :2].copy()
        ev = w.step(vr, vl)
        self.metrics.step_s.append(time.perf_counter() - t_step + self.views.cast_s)
        self.metrics.account(w, before, ev)
        for i in ev.reached:
            log.info("robot %d reached its goal at t=%.2f s", w.ids[i], w.t)
            self._event(msg.Reached(w.tick, w.t, w.ids[i]))
        for col in ev.collided:
            fault = "driving into it" if col.at_fault else "not at fault"
            rid = w.ids[col.index]
            log.warning("robot %d collided with %s at t=%.2f s (%s)", rid, col.other, w.t, fault)
            self._event(msg.Collided(w.tick, w.t, rid, col.other))
        states = self.views.robot_states()  # once per tick, for the state key and the record
        assert self.bus is not None, "run() declares the bus"
        self.bus.state(self.views.world_state(states))
        self.recorder.tick(w, states, cmds)

    def _finish(self, reason: FinishReason, wall: float) -> None:
        w = self.world
        all_reached = bool(np.all(w.status == REACHED))
        try:
            macs = self.bindings.finished_macs(w.tick, w.t, all_reached, reason)
            self._event(msg.Finished(w.tick, w.t, all_reached, reason, macs))
        except Exception as e:  # the session may already be closing
            log.warning("could not publish Finished: %s", e)
        md = self.metrics.as_dict(wall, reason)
        self.recorder.finish(md)
        missed = [r["id"] for r in md["robots"] if not r["reached"]]
        log.info(
            "finished (%s) at tick %d, t=%.2f s: %d of %d robots reached%s",
            reason,
            w.tick,
            w.t,
            len(md["robots"]) - len(missed),
            len(md["robots"]),
            f"; NOT reached: {format_ids(missed)}" if missed else "",
        )
