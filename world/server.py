"""``vtpc-world``: the Zenoh shell around the pure ``world.sim.World``.

One inbox (a ``queue.Queue``) is fed by minimal Zenoh callbacks that only copy bytes and
enqueue — no Zenoh call ever happens inside a callback — and drained by the main loop,
which also answers queries (the ``Query`` objects are replied from the loop).

Lockstep (DESIGN.md, "Clocks"): publish scan k to every driving robot, wait for cmd k from
every live agent (bounded by ``step_timeout``), integrate one dt, publish state and events,
append the tick to ``trajectory.jsonl``. Deterministic: nothing here reads the wall clock
to decide what a robot does.
"""

from __future__ import annotations

import json
import logging
import math
import os
import queue
import secrets
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import msgspec
import numpy as np
import zenoh

from protocol import keys
from protocol import messages as m
from world.metrics import RobotMetrics, RunMetrics, from_state, to_state
from world.scenario import Scenario, task_for
from world.sim import DRIVING, REACHED, STATUS_NAMES, World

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


class WorldServer:
    def __init__(self, sc: Scenario, cfg: ServerConfig) -> None:
        self.sc = sc
        self.cfg = cfg
        self.world = World(sc)
        self.inbox: queue.Queue[tuple[Any, ...]] = queue.Queue()
        self.stop = threading.Event()
        self.alive: set[int] = set()  # robot indices whose agent token is up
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
        # Session nonces: this world's (stamped on scans and Finished) and each robot's agent
        # (bound by its task query, required on its commands). Not security — that is
        # Zenoh's access control (deployments/secure) — but no other session's bytes, stray
        # or hostile, can move a robot or end an agent. Random, so outside the sim's state.
        self.nonce = secrets.randbelow(2**m.NONCE_BITS - 1) + 1
        self._bound: dict[int, int] = {}
        self._scan_bytes: dict[int, bytes] = {}  # this tick's encoded scans, for resends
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
        self.inbox.put(("cmd", str(s.key_expr), s.payload.to_bytes(), time.perf_counter()))

    def _on_live(self, s: zenoh.Sample) -> None:
        self.inbox.put(("live", str(s.key_expr), s.kind == zenoh.SampleKind.PUT))

    def _on_query(self, q: zenoh.Query) -> None:
        self.inbox.put(("query", q))

    def run(self, session: zenoh.Session) -> int:
        w = self.cfg.world
        self._session = session
        self.scan_pubs = [
            session.declare_publisher(
                keys.scan(w, rid),
                congestion_control=zenoh.CongestionControl.DROP,
                priority=zenoh.Priority.REAL_TIME,
                express=True,
            )
            for rid in self.world.ids
        ]
        self.state_pub = session.declare_publisher(
            keys.state(w),
            priority=zenoh.Priority.DATA,
            congestion_control=zenoh.CongestionControl.DROP,
        )
        self.event_pub = session.declare_publisher(
            keys.events(w),
            priority=zenoh.Priority.INTERACTIVE_HIGH,
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
        )
        subs = [
            session.declare_subscriber(keys.all_cmds(w), self._on_cmd),
            session.liveliness().declare_subscriber(
                keys.all_agent_tokens(w), self._on_live, history=True
            ),
        ]
        qbls = [
            session.declare_queryable(keys.all_tasks(w), self._on_query),
            session.declare_queryable(keys.scenario(w), self._on_query),
        ]
        token = session.liveliness().declare_token(keys.world_token(w))
        if self.cfg.record:
            self._open_record(self.cfg.record, append=self._resumed)
        log.info(
            "world %r up: scenario %s, %d robots (ids %s), clock %s",
            w,
            self.sc.name,
            self.world.n,
            _ids(self.world.ids),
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
        token.undeclare()
        for s in subs:
            s.undeclare()
        for q in qbls:
            q.undeclare()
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
                self._handle_cmd(item[1], item[2], item[3], cmds)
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
        self, key: str, data: bytes, t_recv: float, cmds: dict[int, m.Command] | None
    ) -> None:
        rid = keys.robot_of(key)
        i = self.world.index.get(rid) if rid is not None else None
        if i is None:
            self._reject("unknown_robot", key)
            return
        try:
            c = m.decode(data, m.Command)
        except m.BadMessage as e:
            self._reject(e.kind, str(e))
            return
        if c.nonce != self._bound.get(i):
            self._reject("wrong_sender", f"robot {rid}: a command without its agent's nonce")
            return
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
        if t_pub is not None:
            self.metrics.latency_s.append(t_recv - t_pub)
        if 0.0 <= c.compute_s < 10.0:
            self.metrics.robots[i].compute_s.append(c.compute_s)

    def _handle_live(self, key: str, up: bool) -> None:
        rid = keys.robot_of(key)
        i = self.world.index.get(rid) if rid is not None else None
        if i is None:
            return
        if up and i not in self.alive:
            self.alive.add(i)
            log.info("agent %d is up", rid)
            if self._started:
                self._event(m.AgentJoined(self.world.tick, self.world.t, self.world.ids[i]))
        elif not up and i in self.alive:
            self.alive.discard(i)
            self._latest.pop(i, None)
            log.warning("agent %d lost at tick %d: its robot stops", rid, self.world.tick)
            self._event(m.AgentLost(self.world.tick, self.world.t, self.world.ids[i]))

    def _handle_query(self, q: zenoh.Query) -> None:
        """``srv/scenario``: the TOML text. ``srv/task/K``: robot K's task; the query's
        payload is the asking agent's nonce, bound to robot K unless K's agent is alive and
        bound already (then the query is refused: a second agent, or another session)."""
        key = str(q.key_expr)
        try:
            if key == keys.scenario(self.cfg.world):
                q.reply(q.key_expr, self.sc.source.encode())
                return
            rid = keys.robot_of(key)
            i = self.world.index.get(rid) if rid is not None else None
            if i is None:
                self._reject("unknown_robot", key)
                q.reply_err(
                    f"no robot {rid} in scenario {self.sc.name}; it has ids "
                    f"{_ids(self.world.ids)}".encode()
                )
                return
            payload = q.payload.to_bytes() if q.payload is not None else b""
            try:
                nonce = int(payload.decode("ascii")) if payload else -1
            except (UnicodeDecodeError, ValueError):
                nonce = -1
            if not 0 < nonce < 2**m.NONCE_BITS:
                self._reject("bad_task_query", f"{key}: no valid nonce")
                q.reply_err(b"a task query must carry the agent's nonce")
                return
            if i in self.alive and i in self._bound and self._bound[i] != nonce:
                self._reject("task_refused", f"robot {rid} already has a live agent")
                q.reply_err(f"already running: robot {rid} has a live agent".encode())
                return
            self._bound[i] = nonce
            q.reply(
                q.key_expr, m.encode(task_for(self.sc, i, self.cfg.planner_override, self.nonce))
            )
        except Exception as e:  # a broken query must not stop the world
            self._reject("bad_query", f"{key}: {e}")

    def _event(self, ev: m.Event) -> None:
        self.event_pub.put(m.encode(ev))

    # --- the clock -----------------------------------------------------------------------

    _started = False

    def _wait_for_agents(self) -> bool:
        deadline = time.monotonic() + self.cfg.agent_timeout
        need = set(np.flatnonzero(self.world.status == DRIVING).tolist())
        while not need <= self.alive:
            if self.stop.is_set():
                return False
            left = deadline - time.monotonic()
            if left <= 0:
                missing = [self.world.ids[i] for i in sorted(need - self.alive)]
                log.error(
                    "agents missing after %.1f s (--agent-timeout): ids %s",
                    self.cfg.agent_timeout,
                    _ids(missing),
                )
                return False
            self._drain(min(left, 0.05), None)
        return True

    def _run_clock(self) -> tuple[int, str]:
        w = self.world
        if not self._wait_for_agents():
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
            self._drain(0.0, {})  # queries, tokens, late commands: every tick, whatever the clock
            if self.cfg.clock == "lockstep" and not any(i in self.alive for i in driving):
                # lockstep time only advances with agents: hold until one rejoins
                if not self._hold_for_agents(driving):
                    return 1, "agents_lost"
                continue
            self._publish_scans(driving)
            cmds: dict[int, m.Command] = {}
            if self.cfg.clock == "lockstep":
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
            if w.tick % every == 0:
                self.write_checkpoint()

    def _hold_for_agents(self, driving: np.ndarray) -> bool:
        """Lockstep with no live agent for any driving robot: wait up to agent_timeout."""
        log.warning(
            "no agent alive for the driving robots %s: holding the clock",
            _ids([self.world.ids[i] for i in driving]),
        )
        deadline = time.monotonic() + self.cfg.agent_timeout
        while not self.stop.is_set() and time.monotonic() < deadline:
            if any(i in self.alive for i in driving):
                return True
            self._drain(0.05, None)
        return self.stop.is_set()

    def _publish_scans(self, driving: np.ndarray) -> None:
        w = self.world
        t0 = time.perf_counter()
        ranges = w.scans()
        t_pub = time.perf_counter()
        self._scan_s = t_pub - t0  # part of this tick's world step
        self._pub_times[w.tick] = t_pub
        self._pub_times.pop(w.tick - 256, None)
        for i in driving:
            p = w.poses[i]
            data = m.encode(
                m.Scan(
                    w.tick,
                    w.t,
                    (float(p[0]), float(p[1]), float(p[2])),
                    ranges[i].tolist(),
                    self.nonce,
                )
            )
            self._scan_bytes[i] = data
            self.scan_pubs[i].put(data)

    def _collect_lockstep(self, driving: np.ndarray, cmds: dict[int, m.Command]) -> None:
        """Wait for cmd k from every live agent of a driving robot, up to step_timeout."""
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
                for i in waiting:
                    self.metrics.robots[i].missed_ticks += 1
                return
            if now >= next_resend:
                # scans and commands travel best-effort (DROP): a lost one is sent again;
                # an agent answers a repeated scan with the command it already computed
                for i in waiting:
                    self.scan_pubs[i].put(self._scan_bytes[i])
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

    def _finish(self, reason: str, wall: float) -> None:
        w = self.world
        all_reached = bool(np.all(w.status == REACHED))
        try:
            self._event(m.Finished(w.tick, w.t, all_reached, reason, self.nonce))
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
            f"; NOT reached: {_ids(missed)}" if missed else "",
        )


def _ids(ids: list[int]) -> str:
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
