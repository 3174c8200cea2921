"""``vtpc-viz --world W``: the Rerun bridge — the whole system, live.

A plain Zenoh subscriber to one world's ``state``, ``events`` and every ``robot/*/trace``;
the lockstep world does not know it exists and never waits for it (DESIGN.md, "Clocks").
Zenoh callbacks only enqueue bytes; the main loop (tools/viz/loop.py) decodes, groups by
tick and logs through the Painter (tools/viz/paint.py) to the sinks (tools/viz/sinks.py).
The static map comes from the world's ``srv/scenario`` query (never ``srv/task/K``: that
one is an agent's).

Entity paths (everything under ``world`` is in the paper's frame, metres, y up):

    world                          static Transform3D scale (1, -1, 1): Rerun's 2D views are
                                   y-down, so the map is mirrored once, at its root; the data
                                   below keeps the world's own coordinates
    world/map/bounds               LineStrips2D, the boundary wall
    world/map/obstacles            LineStrips2D, rectangles and thick wall pieces (closed)
                                   and zero-thickness wall segments
    world/map/circles              Points2D, static circles (filled discs)
    world/robots/start|goal        Points2D, static
    world/robots/body              Points2D, one disc per robot (radius = robot radius)
    world/robots/heading           Arrows2D, centre -> rim along theta
    world/robots/trail             LineStrips2D, this tick's segment per robot; the blueprint
                                   shows it over all time up to the cursor (a path)
    world/robots/beams             LineStrips2D, N x 16 sonar beams (to the echo, or full range)
    world/robots/echoes            Points2D, every echo point (grey)
    world/robots/relevant          Points2D, the relevant ones: inside both circles (red)
    world/robots/perception_circle Ellipses2D, radius = PlanTrace.perception_radius
    world/robots/target_circle     Ellipses2D, centre = (robot + goal) / 2, radius = half
                                   their distance (the paper's variable target circle)
    world/robots/forces/attractive|repulsive|total   Arrows2D (green, red, blue)
    world/robots/waypoint          Points2D
    world/movers, world/movers/trail                 as body / trail
    events                         TextLog: started, reached, collided, agent lost/joined,
                                   finished
    plots/wheel_speed              Scalars [m/s], "robot K right" and "robot K left" (the
                                   commanded speeds; zero once a robot stops driving)
    plots/dist_to_goal             Scalars [m], ground truth from WorldState
    plots/clearance                Scalars [m], ground truth: the world's own
                                   ``shapes.clearance`` on the WorldState poses, the scenario's
                                   map and radii (metrics.json's min_clearance_m is its minimum)
    plots/pulse_ms                 Scalars [ms], the agent's compute_s (a gap: no pulse)

Per-robot series are one instance each of a single batch, named "robot K" (SeriesLines).

Choices made here:
- Batched: one ``rr.log`` per entity kind per tick for all robots, never per robot.
- Grouping: state k (poses after step k) and trace k (planned from scan k, taken at that
  same pose) describe one instant, but trace k leaves the agent after state k. A state is
  held until every robot driving in it has its trace, or the next state or ``Finished``
  arrives; a driving robot whose trace is missing shows its latest older one.
- Force arrows: eqs. (7)-(8) mix units (Fa in metres, Fr in 1/m^2) and Fr grows without
  bound near an echo, so arrows keep the exact direction and are drawn
  ``1.5 m * |F| / (1 + |F|)`` long (monotone in |F|, never longer than 1.5 m).
- Time: timelines ``tick`` (sequence) and ``sim_time`` (duration) from the messages; the
  SDK's wall-clock ``log_time`` and ``log_tick`` timelines are turned off.
"""

from __future__ import annotations

import argparse
import logging
import os
import queue
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from vtpc.protocol import keys
from vtpc.protocol.cli import CommaList, parser
from vtpc.protocol.zenoh_cfg import (
    EXIT_ZENOH,
    add_zenoh_args,
    close_session,
    config_from_args,
    open_session,
    stop_on_signals,
)
from vtpc.tools.viz.display import viewer_problem
from vtpc.tools.viz.loop import Bridge, EventIn, StateIn, TraceIn, VizInbox, WorldIn
from vtpc.tools.viz.paint import Painter, Scene, blueprint, make_scene
from vtpc.tools.viz.sinks import open_sinks, shut_sinks

log = logging.getLogger("vtpc.viz")

APP_ID = "vtpc"  # Rerun application id (no dots)
READY = "vtpc-viz: ready"  # the line vtpc-run waits for
SHUTDOWN_TIMEOUT = 1.3  # [s] bound on flushing and closing them (exit within 2 s of a signal)
SHUTDOWN_FINISHED = 8.0  # [s] the same after Finished: time for a stuck viewer's 5 s wait


# --- the Zenoh shell ---------------------------------------------------------------------


def _fetch(session: zenoh.Session, key: str, stop: threading.Event) -> bytes | None:
    for _attempt in range(5):
        if stop.is_set():
            return None
        for reply in session.get(key, timeout=2.0):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
    return None


def run(
    session: zenoh.Session, args: argparse.Namespace, stop: threading.Event
) -> tuple[int, bool]:
    """Bridge one world to Rerun until Finished (or a signal). Returns (exit code, whether
    the Rerun sinks closed in time)."""
    import rerun as rr

    world = args.world
    inbox: queue.SimpleQueue[VizInbox] = queue.SimpleQueue()

    def on_state(s: zenoh.Sample) -> None:
        inbox.put(StateIn(s.payload.to_bytes()))

    def on_trace(s: zenoh.Sample) -> None:
        inbox.put(TraceIn(str(s.key_expr), s.payload.to_bytes()))

    def on_event(s: zenoh.Sample) -> None:
        inbox.put(EventIn(s.payload.to_bytes()))

    def on_world(s: zenoh.Sample) -> None:
        if str(s.key_expr) == keys.world_token(world):  # a wildcard token matches, but is not it
            inbox.put(WorldIn(s.kind == zenoh.SampleKind.PUT))

    subs = [
        session.declare_subscriber(keys.state(world), on_state),
        session.declare_subscriber(keys.all_traces(world), on_trace),
        session.declare_subscriber(keys.events(world), on_event),
        session.liveliness().declare_subscriber(keys.world_token(world), on_world, history=True),
    ]
    early: list[VizInbox] = []  # what arrives before the world is known
    if not _wait_world(inbox, early, world, stop):
        return _close(subs, None, None, 130)
    scene = _learn(session, world, stop)
    if scene is None:
        return _close(subs, None, None, 1)

    rec = rr.RecordingStream(APP_ID)
    rec.set_log_time_enabled(False)  # never the wall clock: tick and sim_time only
    rec.set_log_tick_enabled(False)
    try:
        sinks = open_sinks(rec, args, blueprint(scene))
    except Exception as e:  # a sink that cannot open (bad path, viewer binary missing)
        log.error("cannot open the Rerun sinks: %s", e)
        return _close(subs, None, None, 1)
    rec.send_recording_name(f"{scene.name} (world {world})")
    painter = Painter(rec, scene)
    painter.static()
    token = session.liveliness().declare_token(keys.viz_token(world, str(os.getpid())))
    print(
        f"{READY} (world {world}, scenario {scene.name}, {scene.n} robots; {'; '.join(sinks)})",
        file=sys.stderr,
        flush=True,
    )

    bridge = Bridge(painter, scene, args)
    code = bridge.loop(inbox, early, stop)
    token.undeclare()
    return _close(subs, rec, bridge, code, hurry=stop.is_set())


def _wait_world(
    inbox: queue.SimpleQueue[VizInbox],
    early: list[VizInbox],
    world: str,
    stop: threading.Event,
) -> bool:
    """Wait (until a signal) for the world's liveliness token; keep whatever else arrives."""
    t0, said = time.monotonic(), False
    while not stop.is_set():
        try:
            item = inbox.get(timeout=0.1)
        except queue.Empty:
            if not said and time.monotonic() - t0 > 2.0:
                log.info("waiting for world %r ...", world)
                said = True
            continue
        match item:
            case WorldIn(up=True):
                return True
            case WorldIn():
                pass
            case _:
                early.append(item)
    return False


def _learn(session: zenoh.Session, world: str, stop: threading.Event) -> Scene | None:
    """The scene, from the world's scenario query. The sonar poses are the P3-DX ones the
    world ray-casts for every robot: a ``srv/task/K`` query is an agent's (it binds robot K
    to the asker's nonce), so the bridge never sends one."""
    from vtpc.world.scenario import ScenarioError, loads
    from vtpc.world.sonar import P3DX_SONAR

    text = _fetch(session, keys.scenario(world), stop)
    if text is None:
        log.error("world %r did not answer the scenario query", world)
        return None
    try:
        sc = loads(text.decode(), f"<world {world} srv/scenario>")
    except (ScenarioError, UnicodeDecodeError) as e:
        log.error("bad scenario from world %r: %s", world, e)
        return None
    return make_scene(sc, world, P3DX_SONAR)


def _close(
    subs: list[Any], rec: Any, bridge: Bridge | None, code: int, hurry: bool = True
) -> tuple[int, bool]:
    """Undeclare, shut the sinks (bounded: 1.3 s after a signal, 8 s after Finished), print
    the summary line(s). Returns (exit code, whether the sinks closed)."""
    for sub in subs:
        sub.undeclare()
    timeout = SHUTDOWN_TIMEOUT if hurry else SHUTDOWN_FINISHED
    clean = shut_sinks(rec, timeout) if rec is not None else True
    p = bridge.painter if bridge is not None else None
    last = p.last_tick if p is not None and p.last_tick is not None else "none"
    print(
        f"vtpc-viz: logged {p.ticks if p else 0} ticks (last tick {last})",
        file=sys.stderr,
        flush=True,
    )
    if bridge is not None and p is not None and p.cost_s:
        c, cpu = 1e3 * np.array(p.cost_s), 1e3 * np.array(p.cpu_s)
        print(
            f"vtpc-viz: per-tick logging {c.mean():.3f} ms mean wall (p50 "
            f"{np.percentile(c, 50):.3f}, p99 {np.percentile(c, 99):.3f}), {cpu.mean():.3f} ms "
            f"mean CPU ({p.sc.n} robots); largest inbox backlog {bridge.backlog} messages",
            file=sys.stderr,
            flush=True,
        )
    return code, clean


# --- CLI ---------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    p = parser(
        "vtpc-viz",
        __doc__,
        epilog="With no sink given, --spawn is assumed; where no viewer can open (no "
        "display), --spawn is dropped with one line.",
    )
    p.add_argument("--world", default="default", help="world name in every key")
    g = p.add_argument_group("Rerun sinks (any combination)")
    g.add_argument(
        "--out",
        dest="save",
        type=Path,
        metavar="FILE.rrd",
        help="write a recording file (default: none)",
    )
    g.add_argument("--save", dest="save", type=Path, help=argparse.SUPPRESS)  # its old name
    g.add_argument("--spawn", action="store_true", help="start a local Rerun viewer")
    g.add_argument(
        "--spawn-port",
        type=int,
        default=9876,
        metavar="PORT",
        help="port of the spawned viewer",
    )
    g.add_argument(
        "--serve",
        type=int,
        nargs="?",
        const=9876,
        metavar="PORT",
        help="host a gRPC server for remote viewers on PORT (9876 if none is given) and "
        "print its URL; keeps serving after the run until Ctrl-C (default: no server)",
    )
    g.add_argument(
        "--connect-viewer",
        action=CommaList,
        nargs=None,
        default=[],
        metavar="URL",
        help="stream to running viewers, comma-separated or repeated, e.g. "
        "rerun+http://HOST:9876/proxy (--connect is the Zenoh endpoint)",
    )
    p.add_argument(
        "--world-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="exit when the world's token has been gone this long [s]",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log at debug level")
    add_zenoh_args(p, role="connect")
    return p


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = build_parser()
    args = p.parse_args(argv)
    for ep in args.connect or []:
        if ep.startswith("rerun"):
            p.error(
                f"--connect {ep}: --connect takes a Zenoh endpoint (tcp/HOST:PORT); "
                "to stream to a Rerun viewer use --connect-viewer URL"
            )
    if not (args.save or args.spawn or args.serve is not None or args.connect_viewer):
        args.spawn = True
    if args.spawn and args.serve == args.spawn_port:
        p.error(f"--spawn and --serve both want port {args.serve}; give --serve another port")
    if not args.world_timeout > 0:
        p.error(f"--world-timeout must be positive, got {args.world_timeout}")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s vtpc-viz %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    try:
        keys.check_world(args.world)
        conf = config_from_args(args)
        if args.spawn and (why := viewer_problem()) is not None:
            if not (args.save or args.serve is not None or args.connect_viewer):
                raise ValueError(f"--spawn: {why}; --out FILE.rrd or --serve watch it elsewhere")
            print(f"vtpc-viz: --spawn: {why}; going on without a viewer", file=sys.stderr)
            args.spawn = False
    except ValueError as e:
        print(f"vtpc-viz: {e}", file=sys.stderr)
        return 2
    stop = stop_on_signals()
    session = open_session(conf, "vtpc-viz")
    if session is None:
        return EXIT_ZENOH
    code, clean = 1, True
    try:
        code, clean = run(session, args, stop)
        code = stop.exit_code(code)
    finally:
        clean = close_session(session, "viz") and clean
    if not clean:  # Rerun's atexit would wait for the stuck sink: exit now, within 2 s
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
