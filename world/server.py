"""``vtpc-world``: the Zenoh shell around the pure ``world.sim.World``.

One inbox (a ``queue.Queue``) is fed by minimal Zenoh callbacks that only copy bytes and
enqueue — no Zenoh call ever happens inside a callback — and drained by the main loop,
which also answers queries (the ``Query`` objects are replied from the loop).

Lockstep (DESIGN.md, "Clocks"): publish scan k to every driving robot that has a binding,
wait for cmd k from every live one (bounded by ``step_timeout``), integrate one dt, publish
state and events, append the tick to ``trajectory.jsonl``. Deterministic: nothing here reads
the wall clock to decide what a robot does.

Who may command a robot is ``world.bindings`` (pure): every scan and ``Finished`` carries
the world's tag under the robot's binding key, every command must carry its agent's, and a
robot is alive only while valid commands come — tokens only speed up noticing a crash.
"""

from __future__ import annotations

import json
import logging
import math
import os
import queue
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import msgspec
import numpy as np
import zenoh

from vtpc.protocol import auth, keys, qos
from vtpc.protocol import messages as m
from vtpc.protocol.ids import format_ids
from vtpc.protocol.types import FinishReason
from vtpc.world.bindings import LEASE_S, Bindings, Grant, Verdict
from vtpc.world.metrics import RobotMetrics, RunMetrics, from_state, to_state
from vtpc.world.scenario import task_for
from vtpc.world.scenario_types import Scenario
from vtpc.world.sim import DRIVING, REACHED, STATUS_NAMES, World

log = logging.getLogger("vtpc.world")

_JSON = msgspec.json.Encoder()  # trajectory.jsonl lines
RESEND_S = 0.1  # [s] lockstep: re-send a scan whose command has not come back this long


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


class WorldServer:
    def __init__(self, sc: Scenario, cfg: ServerConfig) -> None:
        self.sc = sc
        self.cfg = cfg
        self.world = World(sc)
        self.inbox: queue.Queue[tuple[Any, ...]] = queue.Queue()
        self.stop = threading.Event()
        self.bindings = Bindings(cfg.world, list(self.world.ids), cfg.fleet, lease=cfg.agent_lease)
        self.alive = self.bindings.live  # robot indices whose binding is live (the same set)
        self.metrics = RunMetrics(
            scenario=sc.name,
            clock=cfg.clock,
            dt=sc.dt,
            seed=sc.seed,
            robots=[
                RobotMetrics(
                    id=r.id,
                    planner=cfg.planner_override or r.planner,
                    start=(r.start[0], r.start[1]),
                    goal=r.goal,
                )
                for r in sc.robots
            ],
        )
        self._traj: IO[str] | None = None
        self._pub_times: dict[int, float] = {}  # tick -> perf_counter when its scans went out
        self._latest: dict[int, tuple[m.Command, float]] = {}  # realtime: newest cmd, t_recv
        self._watchdog_tripped: set[int] = set()
        self._ranges: tuple[int, np.ndarray] | None = None  # (tick, its sonar ranges)
        self._scan_s = 0.0  # [s] wall time of this tick's sonar cast

    # --- checkpoint / resume -------------------------------------------------------------

    CHECKPOINT = "checkpoint.json"
    _resumed = False

    def write_checkpoint(self) -> None:
        """Atomically replace DIR/checkpoint.json with the full world state at this tick
        (trajectory.jsonl already holds this tick: it is written first)."""
        if self.cfg.record is None:
            return
        st = {
            "version": 1,
            "scenario": self.sc.name,
            "tick": self.world.tick,
            "world": self.world.get_state(),
            "metrics": to_state(self.metrics),
        }
        tmp = self.cfg.record / (self.CHECKPOINT + ".tmp")
        tmp.write_text(json.dumps(st))
        os.replace(tmp, self.cfg.record / self.CHECKPOINT)

    def resume(self, out: Path) -> int:
        """Continue from ``out/checkpoint.json``: restore the world and the metrics and cut
        ``trajectory.jsonl`` back to the checkpoint's tick (no gap, no duplicate tick).
        Returns the tick resumed from."""
        st = json.loads((out / self.CHECKPOINT).read_text())
        if st.get("scenario") != self.sc.name:
            raise ValueError(
                f"{out}: checkpoint is of {st.get('scenario')!r}, not {self.sc.name!r}"
            )
        self.world.set_state(st["world"])
        self.metrics = from_state(st["metrics"])
        tick = int(st["tick"])
        traj = out / "trajectory.jsonl"
        kept = []
        with traj.open() as f:
            for line in f:
                try:
                    if json.loads(line)["tick"] <= tick:
                        kept.append(line)
                except (ValueError, KeyError):
                    break  # a torn last line from the crash
        traj.write_text("".join(kept))
        self._resumed = True
        return tick

    # --- wiring --------------------------------------------------------------------------

    def _on_cmd(self, s: zenoh.Sample) -> None:
        n = len(s.payload)  # before any copy: an oversized payload is never copied
        data = s.payload.to_bytes() if n <= m.MAX_PAYLOAD else b""
        self.inbox.put(("cmd", str(s.key_expr), data, time.perf_counter(), n))

    def _on_live(self, s: zenoh.Sample) -> None:
        self.inbox.put(("live", str(s.key_expr), s.kind == zenoh.SampleKind.PUT))

    def _on_query(self, q: zenoh.Query) -> None:
        self.inbox.put(("query", q))

    def run(self, session: zenoh.Session) -> int:
        w = self.cfg.world
        self._session = session
        self.scan_pubs = [
            session.declare_publisher(keys.scan(w, rid), **qos.SCAN) for rid in self.world.ids
        ]
        self.state_pub = session.declare_publisher(keys.state(w), **qos.STATE)
        self.event_pub = session.declare_publisher(keys.events(w), **qos.EVENTS)
        # held for as long as the session lives (a token is undeclared when dropped);
        # closing the session (zenoh_cfg.close_session) undeclares them all
        self._held: list[Any] = [
            session.declare_subscriber(keys.all_cmds(w), self._on_cmd),
            session.liveliness().declare_subscriber(
                keys.all_agent_tokens(w), self._on_live, history=True
            ),
            session.declare_queryable(keys.all_tasks(w), self._on_query),
            session.declare_queryable(keys.scenario(w), self._on_query),
            session.liveliness().declare_token(keys.world_token(w)),
        ]
        if self.cfg.record:
            self._open_record(self.cfg.record, append=self._resumed)
        log.info(
            "world %r up: scenario %s, %d robots (ids %s), clock %s",
            w,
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
            if self._traj is not None:
                self._traj.close()
        self._finish(reason, wall)
        return code

    # --- inbox ---------------------------------------------------------------------------

    def _drain(self, timeout: float, cmds: dict[int, m.Command] | None) -> None:
        """Handle inbox items for up to ``timeout`` seconds (returns after the first item)."""
        try:
            item = self.inbox.get(timeout=max(0.0, timeout))
        except queue.Empty:
            return
        while True:
            kind = item[0]
            if kind == "cmd":
                self._handle_cmd(item[1], item[2], item[3], cmds, item[4])
            elif kind == "live":
                self._handle_live(item[1], item[2])
            elif kind == "query":
                self._handle_query(item[1])
            try:
                item = self.inbox.get_nowait()
            except queue.Empty:
                return

    def _reject(self, kind: str, detail: str) -> None:
        if self.metrics.reject(kind):
            log.warning(
                "dropped a message: %s (%s); further ones of this kind are only counted",
                kind,
                detail,
            )

    def _handle_cmd(
        self,
        key: str,
        data: bytes,
        t_recv: float,
        cmds: dict[int, m.Command] | None,
        size: int | None = None,
    ) -> None:
        rid = keys.robot_of(key)
        i = self.world.index.get(rid) if rid is not None else None
        if i is None or rid is None:
            self._reject("unknown_robot", key)
            return
        if size is not None and size > m.MAX_PAYLOAD:
            self._reject("oversized", f"robot {rid}: {size} bytes > {m.MAX_PAYLOAD}")
            return
        try:
            c = m.decode(data, m.Command)
        except m.BadMessage as e:
            self._reject(e.kind, str(e))
            return
        verdict = self.bindings.command(i, c, time.monotonic())
        if verdict is Verdict.BAD_MAC:
            self._reject("bad_mac", f"robot {rid}: a command without its binding's tag")
            return
        if verdict is Verdict.JOINED:
            log.info("agent %d is up", rid)
            if self._started:
                self._event(m.AgentJoined(self.world.tick, self.world.t, rid))
        if not m.finite(c.v_right, c.v_left, c.compute_s):
            self._reject("non_finite", f"robot {rid}")
            return
        if cmds is None or c.tick > self.world.tick:
            self._reject(
                "future_tick" if cmds is not None else "not_running",
                f"robot {rid} tick {c.tick} at world tick {self.world.tick}",
            )
            return
        if self.cfg.clock == "lockstep":
            if c.tick != self.world.tick:
                self._reject("stale_tick", f"robot {rid} tick {c.tick} at {self.world.tick}")
                return
            if i in cmds:
                self._reject("duplicate", f"robot {rid} tick {c.tick}")
                return
        else:  # realtime: the newest command per robot wins
            prev = self._latest.get(i)
            if prev is not None and c.tick <= prev[0].tick:
                self._reject("stale_tick", f"robot {rid} tick {c.tick} after {prev[0].tick}")
                return
            self._latest[i] = (c, t_recv)
        cmds[i] = c
        t_pub = self._pub_times.get(c.tick)
        if t_pub is not None and self._started:
            self.metrics.latency_s.append(t_recv - t_pub)
        if 0.0 <= c.compute_s < 10.0:
            self.metrics.robots[i].compute_s.append(c.compute_s)

    def _handle_live(self, key: str, up: bool) -> None:
        """A token counts for nothing (anyone may declare one); only its going down is news:
        a crashed agent's token goes at once, long before the lease would tell. Only the
        exact key counts: a wildcard token (``@vtpc/**``) matches ours but is not one."""
        rid = keys.robot_of(key)
        i = self.world.index.get(rid) if rid is not None else None
        if i is None or rid is None or key != keys.agent_token(self.cfg.world, rid):
            return
        if not up and self.bindings.token_down(i):
            self._lost(i, "its token went down")

    def _lost(self, i: int, why: str) -> None:
        rid = self.world.ids[i]
        self._latest.pop(i, None)
        log.warning("agent %d lost at tick %d (%s): its robot stops", rid, self.world.tick, why)
        self._event(m.AgentLost(self.world.tick, self.world.t, rid))

    def _handle_query(self, q: zenoh.Query) -> None:
        """``srv/scenario``: the TOML text. ``srv/task/K``: robot K's task with a binding,
        or a ``TaskRefusal`` (``world.bindings`` decides which); with a fleet key both are
        tagged under it and the binding key is wrapped."""
        key = str(q.key_expr)
        try:
            if key == keys.scenario(self.cfg.world):
                q.reply(q.key_expr, self.sc.source.encode())
                return
            n = len(q.payload) if q.payload is not None else 0
            try:
                if n > m.MAX_PAYLOAD:
                    raise m.BadMessage("oversized", f"{n} bytes > {m.MAX_PAYLOAD}")
                data = q.payload.to_bytes() if q.payload is not None else b""
                tq: m.TaskQuery | None = m.decode(data, m.TaskQuery)
            except m.BadMessage as e:
                self._reject("bad_task_query", f"{key}: {e}")
                tq = None
            rid = keys.robot_of(key)
            i = self.world.index.get(rid) if rid is not None else None
            if i is None or rid is None or key != keys.task(self.cfg.world, rid):
                self._reject("unknown_robot", key)
                have = format_ids(self.world.ids)
                reason = f"no robot {rid} in scenario {self.sc.name}; it has ids {have}"
                self._refuse(q, rid, tq, "no_robot", reason)
                return
            if tq is None:
                self._refuse(q, rid, None, "bad_query", "a task query carries a TaskQuery")
                return
            decision = self.bindings.request(i, tq, time.monotonic())
            if not isinstance(decision, Grant):
                self._reject(decision.kind, f"robot {rid}: {decision.reason}")
                self._refuse(q, rid, tq, decision.code, decision.reason)
                return
            fleet, w = self.cfg.fleet, self.cfg.world
            bkey = b"" if decision.kept else decision.binding.key
            if fleet is not None and bkey:
                bkey = fleet.wrap(w, rid, tq.nonce, bkey)
            task = msgspec.structs.replace(
                task_for(self.sc, i, self.cfg.planner_override), binding_key=bkey
            )
            if fleet is not None:
                # tagged as the agent will see it: decoded (an int where a float is due
                # comes back a float, and would encode differently)
                task = m.decode(m.encode(task), m.Task)
                task = msgspec.structs.replace(task, auth=fleet.reply_tag(w, rid, tq.nonce, task))
            log.debug("robot %d: binding %s", rid, "kept" if decision.kept else "handed out")
            q.reply(q.key_expr, m.encode(task))
        except Exception as e:  # a broken query must not stop the world
            self._reject("bad_query", f"{key}: {e}")

    def _refuse(
        self, q: zenoh.Query, rid: int | None, tq: m.TaskQuery | None, code: str, reason: str
    ) -> None:
        """Reply a ``TaskRefusal``. With a fleet key it is tagged only for a query that was
        itself authenticated: a tag the world made for anyone's nonce would let a rogue
        queryable relay it as an answer to a real agent's query ("unauthenticated") and end
        it."""
        tag = b""
        fleet = self.cfg.fleet
        if fleet is not None and tq is not None and rid is not None and code != "unauthenticated":
            want = fleet.query_tag(self.cfg.world, rid, tq.nonce, tq.proof)
            if auth.same(tq.auth, want):
                tag = fleet.refusal_tag(self.cfg.world, rid, tq.nonce, code, reason)
        q.reply_err(m.encode(m.TaskRefusal(code, reason, tag)))

    def _event(self, ev: m.Event) -> None:
        self.event_pub.put(m.encode(ev))

    # --- the clock -----------------------------------------------------------------------

    _started = False

    def _wait_for_agents(self, cmds: dict[int, m.Command]) -> bool:
        """Before tick 0 (or the resumed tick): wait until every driving robot's binding is
        live. A binding becomes live with its first valid command, so this tick's scan goes
        to every bound robot not live yet (again every RESEND_S); the commands that make
        them live answer this tick and are kept in ``cmds``."""
        deadline = time.monotonic() + self.cfg.agent_timeout
        need = set(np.flatnonzero(self.world.status == DRIVING).tolist())
        next_send = 0.0
        while not need <= self.alive:
            if self.stop.is_set():
                return False
            now = time.monotonic()
            left = deadline - now
            if left <= 0:
                missing = [self.world.ids[i] for i in sorted(need - self.alive)]
                log.error(
                    "agents missing after %.1f s (--agent-timeout): ids %s",
                    self.cfg.agent_timeout,
                    format_ids(missing),
                )
                return False
            if now >= next_send:
                for i in self.bindings.bound(sorted(need - self.alive)):
                    self._send_scan(i)
                next_send = now + RESEND_S
            self._drain(min(left, next_send - now), cmds)
        return True

    def _run_clock(self) -> tuple[int, FinishReason]:
        w = self.world
        cmds: dict[int, m.Command] = {}  # this tick's commands (tick 0: those from the wait)
        if not self._wait_for_agents(cmds):
            return (130 if self.stop.is_set() else 1), (
                "interrupted" if self.stop.is_set() else "agents_missing"
            )
        self._started = True
        if self._resumed:
            log.info("resumed at tick %d (t=%.2f s)", w.tick, w.t)
        else:
            self._event(m.Started(w.tick, w.t, list(w.ids)))
            self._record_tick()
            self.write_checkpoint()
        every = max(1, round(self.cfg.checkpoint_every / self.sc.dt))
        max_ticks = math.floor(self.sc.max_time / self.sc.dt + 1e-9)
        period = 1.0 / self.cfg.rate if self.cfg.rate else self.sc.dt  # [s] wall per tick
        next_t = time.perf_counter()
        while True:
            if self.stop.is_set():
                return 130, "interrupted"
            if w.done():
                return 0, "all_done"
            if w.tick >= max_ticks:
                return 0, "max_time"
            driving = np.flatnonzero(w.status == DRIVING)
            self._drain(0.0, cmds)  # queries, tokens, late commands: every tick, whatever the clock
            self._publish_scans(driving, cmds)
            if self.cfg.clock == "lockstep":
                # lockstep time only advances with agents: with none live, hold until one is
                if not any(i in self.alive for i in driving):
                    if not self._hold_for_agents(driving, cmds):
                        return 1, "agents_lost"
                    if self.stop.is_set():
                        continue
                self._collect_lockstep(driving, cmds)
            else:
                next_t += period
                late = time.perf_counter() - next_t
                if late > period:  # the world itself missed a deadline: resynchronise
                    self.metrics.missed_deadlines += 1
                    next_t = time.perf_counter()
                while not self.stop.is_set():
                    left = next_t - time.perf_counter()
                    if left <= 0:
                        break
                    self._drain(left, cmds)
                cmds = self._fresh_commands(driving)
            self._advance(cmds)
            cmds = {}
            if w.tick % every == 0:
                self.write_checkpoint()

    def _hold_for_agents(self, driving: np.ndarray, cmds: dict[int, m.Command]) -> bool:
        """Lockstep with no live agent for any driving robot: wait up to agent_timeout for
        one, sending this tick's scan to every bound one (a restarted agent's first valid
        command makes it live, and answers this tick)."""
        log.warning(
            "no agent alive for the driving robots %s: holding the clock",
            format_ids(self.world.ids[i] for i in driving),
        )
        deadline = time.monotonic() + self.cfg.agent_timeout
        next_send = time.monotonic() + RESEND_S
        while not self.stop.is_set():
            if any(i in self.alive for i in driving):
                return True
            now = time.monotonic()
            if now >= deadline:
                return False
            if now >= next_send:
                for i in self.bindings.bound(driving.tolist()):
                    if i not in cmds:
                        self._send_scan(i)
                next_send = now + RESEND_S
            self._drain(min(deadline, next_send) - now, cmds)
        return True

    def _cast(self) -> np.ndarray:
        """This tick's sonar ranges of every robot, (N, 16): cast once per tick (a seeded
        noise model draws once per tick, however often a scan is sent)."""
        w = self.world
        if self._ranges is None or self._ranges[0] != w.tick:
            t0 = time.perf_counter()
            self._ranges = (w.tick, w.scans())
            self._scan_s = time.perf_counter() - t0  # part of this tick's world step
        return self._ranges[1]

    def _send_scan(self, i: int) -> None:
        """Robot ``i``'s scan of this tick, tagged under its binding (no binding: no scan —
        nobody could tell it from a forged one)."""
        b = self.bindings.get(i)
        if b is None:
            return
        w = self.world
        p = w.poses[i]
        pose = (float(p[0]), float(p[1]), float(p[2]))
        self.scan_pubs[i].put(
            m.encode(b.mac.sign_scan(w.tick, w.t, pose, self._cast()[i].tolist()))
        )

    def _publish_scans(self, driving: np.ndarray, answered: dict[int, m.Command]) -> None:
        w = self.world
        self._cast()
        self._pub_times[w.tick] = time.perf_counter()
        self._pub_times.pop(w.tick - 256, None)
        for i in self.bindings.bound(driving.tolist()):
            if i not in answered:  # (tick 0: those that answered it before the start)
                self._send_scan(i)

    def _collect_lockstep(self, driving: np.ndarray, cmds: dict[int, m.Command]) -> None:
        """Wait for cmd k from every live agent of a driving robot, up to step_timeout. A
        live robot that lets the lease pass without a valid command is lost (a token
        proves nothing): the fleet waits for it at most step_timeout a tick, and only until
        then."""
        t_pub = self._pub_times[self.world.tick]
        deadline = t_pub + self.cfg.step_timeout
        next_resend = t_pub + RESEND_S
        expected = set(driving.tolist())
        while not self.stop.is_set():
            # set algebra in C: at 256 robots a Python scan of `driving` per inbox batch
            # cost ~6 ms a tick
            waiting = sorted((expected & self.alive).difference(cmds))
            if not waiting:
                return
            now = time.perf_counter()
            if now >= deadline:
                mono = time.monotonic()
                for i in waiting:
                    self.metrics.robots[i].missed_ticks += 1
                    if self.bindings.silent(i, mono):
                        self._lost(i, f"no valid command for {self.cfg.agent_lease:g} s")
                return
            if now >= next_resend:
                # scans and commands travel best-effort (DROP): a lost one is sent again;
                # an agent answers a repeated scan with the command it already computed
                for i in waiting:
                    self._send_scan(i)
                    self.metrics.resends += 1
                next_resend = now + RESEND_S
            self._drain(min(deadline, next_resend) - now, cmds)

    def _fresh_commands(self, driving: np.ndarray) -> dict[int, m.Command]:
        """Realtime: each driving robot's newest command, unless older than the watchdog."""
        now = time.perf_counter()
        out: dict[int, m.Command] = {}
        for i in driving:
            latest = self._latest.get(int(i)) if i in self.alive else None  # lost: stop now
            if latest is None:
                self.metrics.robots[i].missed_ticks += 1
                continue
            age = now - latest[1]
            self.metrics.cmd_age_s.append(age)
            if age <= self.cfg.watchdog:
                out[int(i)] = latest[0]
            else:
                self.metrics.robots[i].missed_ticks += 1
                if i not in self._watchdog_tripped:
                    self._watchdog_tripped.add(int(i))
                    log.warning(
                        "robot %d: no command for %.2f s (--watchdog): stopped",
                        self.world.ids[i],
                        age,
                    )
                if self.bindings.silent(int(i), time.monotonic()):
                    self._lost(int(i), f"no valid command for {self.cfg.agent_lease:g} s")
        self._watchdog_tripped -= set(out)  # a fresh command re-arms the warning
        return out

    def _advance(self, cmds: dict[int, m.Command]) -> None:
        """Integrate one dt with ``cmds`` (robots without one get zero speeds)."""
        w = self.world
        t_step = time.perf_counter()
        vr = np.zeros(w.n)
        vl = np.zeros(w.n)
        for i, cmd in cmds.items():
            vr[i], vl[i] = cmd.v_right, cmd.v_left
        before = w.poses[:, :2].copy()
        ev = w.step(vr, vl)
        self.metrics.step_s.append(time.perf_counter() - t_step + self._scan_s)
        self.metrics.ticks = w.tick
        self._account(before)
        for i in ev.reached:
            log.info("robot %d reached its goal at t=%.2f s", w.ids[i], w.t)
            self._event(m.Reached(w.tick, w.t, w.ids[i]))
        for col in ev.collided:
            fault = "driving into it" if col.at_fault else "not at fault"
            log.warning(
                "robot %d collided with %s at t=%.2f s (%s)",
                w.ids[col.index],
                col.other,
                w.t,
                fault,
            )
            self.metrics.collided(col.index, col.other, col.at_fault, col.t)
            self._event(m.Collided(w.tick, w.t, w.ids[col.index], col.other))
        states = self._robot_states()  # once per tick, for the state key and the record
        self._publish_state(states)
        self._record_tick(cmds, states)

    def _account(self, before: np.ndarray) -> None:
        w = self.world
        step = np.hypot(*(w.poses[:, :2] - before).T)
        for i, rm in enumerate(self.metrics.robots):
            rm.path_length_m += float(step[i])
            rm.min_clearance_m = min(rm.min_clearance_m, float(w.last_clearance[i]))
            if w.status[i] == REACHED and not rm.reached:
                rm.reached = True
                rm.time_to_goal_s = round(w.t, 6)

    def _robot_states(self) -> list[m.RobotState]:
        w = self.world
        return [
            m.RobotState(
                rid,
                (float(w.poses[i, 0]), float(w.poses[i, 1]), float(w.poses[i, 2])),
                float(w.v[i]),
                float(w.omega[i]),
                STATUS_NAMES[w.status[i]]
                if (i in self.alive or w.status[i] != DRIVING)
                else "lost",
            )
            for i, rid in enumerate(w.ids)
        ]

    def _publish_state(self, states: list[m.RobotState]) -> None:
        w = self.world
        movers = [(float(x), float(y)) for x, y, _ in w.movers.positions.tolist()]
        self.state_pub.put(m.encode(m.WorldState(w.tick, w.t, states, movers)))

    # --- record --------------------------------------------------------------------------

    def _open_record(self, out: Path, append: bool = False) -> None:
        out.mkdir(parents=True, exist_ok=True)
        if not append:
            (out / "scenario.toml").write_text(self.sc.source)
        self._traj = (out / "trajectory.jsonl").open("a" if append else "w")

    def _record_tick(
        self, cmds: dict[int, m.Command] | None = None, states: list[m.RobotState] | None = None
    ) -> None:
        if self._traj is None:
            return
        w = self.world
        if states is None:
            states = self._robot_states()
        line = {
            "tick": w.tick,
            "t": round(w.t, 9),
            "robots": [
                {
                    "id": s.id,
                    "pose": list(s.pose),
                    "status": s.status,
                    "cmd": [cmds[i].v_right, cmds[i].v_left] if cmds and i in cmds else None,
                    "waypoint": list(cmds[i].waypoint) if cmds and i in cmds else None,
                }
                for i, s in enumerate(states)
            ],
            "movers": w.movers.positions[:, :2].tolist(),
        }
        self._traj.write(_JSON.encode(line).decode() + "\n")  # msgspec: ~10x json.dumps
        self._traj.flush()

    def _finish(self, reason: FinishReason, wall: float) -> None:
        w = self.world
        all_reached = bool(np.all(w.status == REACHED))
        try:
            macs = self.bindings.finished_macs(w.tick, w.t, all_reached, reason)
            self._event(m.Finished(w.tick, w.t, all_reached, reason, macs))
        except Exception as e:  # the session may already be closing
            log.warning("could not publish Finished: %s", e)
        md = self.metrics.as_dict(wall, reason)
        if self.cfg.record:
            (self.cfg.record / "metrics.json").write_text(json.dumps(md, indent=1) + "\n")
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
