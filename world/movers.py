"""Moving obstacles of "unknown dynamics" (paper §V): discs the agents see only as echoes.

§V says only that the moving obstacles' start positions and trajectories are randomly
generated and that their maximal velocity is the one thing the robot is told. Two motions,
both deterministic for a given scenario seed (mover ``i`` draws from its own stream,
``SeedSequence(seed, spawn_key=(i,))``, so adding a mover does not change the others):

- ``random``: smooth random motion inside ``area`` at up to ``max_speed``. The turn rate is
  an Ornstein-Uhlenbeck process (correlation time ``TURN_TAU``, spread ``TURN_SIGMA``,
  clipped to ``TURN_MAX``) and so is the speed (around ``SPEED_MEAN`` of ``max_speed``,
  clipped to [``SPEED_MIN``, 1] of it), so heading and speed change smoothly. A probe disc
  ``PROBE_S`` seconds ahead looks for the area's edge and static obstacles; when it is
  blocked the mover steers at ``TURN_MAX`` towards the freer side, so it curves away before
  it gets there. Only if the next step itself is not free (a corner) does the heading jump,
  to the nearest free one in ``ESCAPE_STEP`` increments; if none is free it waits a tick.
- ``waypoints``: straight legs at ``max_speed`` from ``start`` through the listed points;
  with ``loop`` it returns to the first point after the last and goes round again, without
  it stops at the last point.

Invariant for both: a mover never overlaps a wall, rectangle, circle or the bounds (every
position it takes has a gap > ``MARGIN`` to the static map: random movers test candidates
against a ``GapField``, a lower bound built from ``shapes.clearance``; scripted legs are
sampled with ``shapes.clearance`` once, at construction), and a random mover's disc stays
inside its ``area``. A scripted leg
that crosses an obstacle is reported by ``check`` (``vtpc-scenario validate``); at run time
the mover waits in front of it rather than pass through.

Not modelled: movers do not avoid robots or each other (the paper's obstacles are
indifferent to the robot: a robot touching one is the robot's collision), and there is no
acceleration limit beyond the smoothing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from vtpc.protocol.types import FloatArray, Point
from vtpc.world import shapes
from vtpc.world.scenario_types import Mover

MARGIN = 0.02  # [m] smallest gap a mover keeps to the static map
TURN_TAU = 1.5  # [s] correlation time of the random turn rate
TURN_SIGMA = 0.5  # [rad/s] stationary spread of the random turn rate
TURN_MAX = 1.5  # [rad/s] largest turn rate, also the steering rate near obstacles
SPEED_TAU = 2.0  # [s] correlation time of the random speed
SPEED_MEAN = 0.7  # [-] mean speed as a fraction of max_speed
SPEED_SIGMA = 0.2  # [-] stationary spread of the speed, fraction of max_speed
SPEED_MIN = 0.2  # [-] slowest random speed, fraction of max_speed
PROBE_S = 1.5  # [s] how far ahead (at the current speed) a random mover looks
PROBE_MIN = 0.3  # [m] shortest look-ahead
PROBE_ANGLES = (0.6, 1.2)  # [rad] side probes either side of the heading
ESCAPE_STEP = math.radians(15.0)  # [rad] heading increments tried when the next step is blocked
_N_ESCAPE = round(math.pi / ESCAPE_STEP)  # increments either way, up to a half turn
_LEG_STEP = 0.02  # [m] sampling step along a scripted leg


FIELD_CELL = 0.05  # [m] grid step of the random movers' distance field (finer is tighter)
FIELD_MAX_NODES = 1_000_000  # coarser cells beyond this many grid nodes per area


class GapField:
    """A guaranteed lower bound of the signed distance [m] from a point to the static map.

    Built once from exact values (``shapes.clearance`` with radius 0) on the nodes of a grid
    over ``box`` = xmin ymin xmax ymax [m]; the signed distance is 1-Lipschitz, so at a point
    p in a cell with corner nodes q, d(p) >= max over q of (d(q) - |p - q|). A query is four
    look-ups instead of a pass over every segment and polygon. Points outside the box
    get -inf (blocked). Never an overestimate, and at most ``cell`` * sqrt(2) too low.
    """

    def __init__(
        self, static_map: shapes.StaticMap, box: Sequence[float], cell: float = FIELD_CELL
    ) -> None:
        x0, y0, x1, y1 = (float(v) for v in box)
        area = max(x1 - x0, cell) * max(y1 - y0, cell)
        cell = max(cell, math.sqrt(area / FIELD_MAX_NODES))
        self.x0, self.y0, self.cell = x0, y0, cell
        self.nx = max(2, math.ceil((x1 - x0) / cell) + 1)
        self.ny = max(2, math.ceil((y1 - y0) / cell) + 1)
        xs = x0 + np.arange(self.nx) * cell
        ys = y0 + np.arange(self.ny) * cell
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        nodes = np.column_stack([gx.ravel(), gy.ravel()])
        vals = np.concatenate(
            [
                shapes.clearance(chunk, 0.0, static_map)
                for chunk in np.array_split(nodes, max(1, nodes.shape[0] // 20_000))
            ]
        )
        self.values = vals.reshape(self.nx, self.ny)
        self.values.setflags(write=False)
        self._rows: list[list[float]] = self.values.tolist()  # fast scalar reads

    def at(self, x: float, y: float) -> float:
        """Lower bound of the signed distance [m] at the point (x, y) [m]; -inf outside the box.
        Scalar on purpose: a mover asks about one or two points per tick, where numpy's
        per-call overhead would cost more than the arithmetic."""
        u = (x - self.x0) / self.cell
        v = (y - self.y0) / self.cell
        if not (0.0 <= u <= self.nx - 1 and 0.0 <= v <= self.ny - 1):
            return -math.inf
        i = min(int(u), self.nx - 2)
        j = min(int(v), self.ny - 2)
        fu, fv = (u - i) * self.cell, (v - j) * self.cell
        c = self.cell
        r0, r1 = self._rows[i], self._rows[i + 1]
        return max(
            r0[j] - math.hypot(fu, fv),
            r0[j + 1] - math.hypot(fu, c - fv),
            r1[j] - math.hypot(c - fu, fv),
            r1[j + 1] - math.hypot(c - fu, c - fv),
        )


def mover_rng(seed: int, index: int) -> np.random.Generator:
    """The random stream of mover ``index`` in a scenario with ``seed`` (any int)."""
    entropy = seed & 0xFFFF_FFFF_FFFF_FFFF  # negative seeds map to distinct entropy
    return np.random.default_rng(np.random.SeedSequence(entropy, spawn_key=(index,)))


class Movers:
    """State of every mover; ``positions`` is (K, 3) x y r [m], updated in place by ``step``."""

    def __init__(self, specs: Sequence[Mover], static_map: shapes.StaticMap, seed: int) -> None:
        self.specs = list(specs)
        self.map = static_map
        k = len(self.specs)
        self.rngs = [mover_rng(seed, i) for i in range(k)]
        self.positions = np.zeros((k, 3))
        self.heading = np.zeros(k)  # [rad]
        self.speed = np.zeros(k)  # [m/s]
        self.turn = np.zeros(k)  # [rad/s]
        self.leg = np.zeros(k, dtype=int)  # waypoints: index of the point being driven to
        self.done = np.zeros(k, dtype=bool)  # waypoints without loop: arrived at the last
        self.fields: dict[int, GapField] = {}  # random movers: distance field over the area
        bx0, by0, bx1, by1 = static_map.bounds.tolist()
        for i, spec in enumerate(self.specs):
            if spec.motion == "random" and spec.area is not None:
                box = (
                    max(bx0, spec.area[0]),
                    max(by0, spec.area[1]),
                    min(bx1, spec.area[2]),
                    min(by1, spec.area[3]),
                )
                self.fields[i] = GapField(static_map, box)
        # way-point movers whose every leg is clear: no per-tick test needed
        self._clear_script = {
            i
            for i, spec in enumerate(self.specs)
            if spec.motion == "waypoints"
            and all(_leg_blocked(a, b, spec.radius, static_map) is None for _, a, b in _legs(spec))
        }
        for i, spec in enumerate(self.specs):
            self.positions[i] = (spec.start[0], spec.start[1], spec.radius)
            if spec.motion == "random":
                self.heading[i] = self.rngs[i].uniform(-math.pi, math.pi)
                self.speed[i] = SPEED_MEAN * spec.max_speed

    def __len__(self) -> int:
        return len(self.specs)

    def get_state(self) -> dict[str, Any]:
        """Everything ``step`` depends on, JSON-able (checkpoint / replay)."""
        return {
            "positions": self.positions.tolist(),
            "heading": self.heading.tolist(),
            "speed": self.speed.tolist(),
            "turn": self.turn.tolist(),
            "leg": self.leg.tolist(),
            "done": self.done.tolist(),
            "rng": [g.bit_generator.state for g in self.rngs],
        }

    def set_state(self, st: dict[str, Any]) -> None:
        self.positions = np.array(st["positions"], dtype=float).reshape(-1, 3)
        self.heading = np.array(st["heading"], dtype=float)
        self.speed = np.array(st["speed"], dtype=float)
        self.turn = np.array(st["turn"], dtype=float)
        self.leg = np.array(st["leg"], dtype=int)
        self.done = np.array(st["done"], dtype=bool)
        for g, s in zip(self.rngs, st["rng"], strict=True):
            g.bit_generator.state = s

    def step(self, dt: float) -> None:
        """Advance every mover by ``dt`` [s]."""
        for i, spec in enumerate(self.specs):
            if spec.motion == "waypoints":
                self._step_waypoints(i, spec, dt)
            else:
                self._step_random(i, spec, dt)

    # --- free space ----------------------------------------------------------------------

    def _gap(self, i: int, spec: Mover, x: float, y: float) -> float:
        """Gap [m] of mover ``i``'s disc centred at (x, y) [m] to the static map and, for a
        random mover, to the inside of its area (negative = overlap / outside)."""
        r = spec.radius
        field = self.fields.get(i)
        if field is None:
            return float(shapes.clearance(np.array([[x, y]]), np.array([r]), self.map)[0])
        gap = field.at(x, y) - r
        if spec.area is not None:
            ax0, ay0, ax1, ay1 = spec.area
            gap = min(gap, x - ax0 - r, ax1 - x - r, y - ay0 - r, ay1 - y - r)
        return gap

    # --- random --------------------------------------------------------------------------

    def _step_random(self, i: int, spec: Mover, dt: float) -> None:
        rng = self.rngs[i]
        x, y = float(self.positions[i, 0]), float(self.positions[i, 1])
        vmax = spec.max_speed
        # Ornstein-Uhlenbeck turn rate and speed (exact discretisation).
        a_t = math.exp(-dt / TURN_TAU)
        turn = a_t * float(self.turn[i]) + TURN_SIGMA * math.sqrt(1 - a_t * a_t) * rng.normal()
        a_s = math.exp(-dt / SPEED_TAU)
        mean = SPEED_MEAN * vmax
        v = mean + a_s * (float(self.speed[i]) - mean)
        v += SPEED_SIGMA * vmax * math.sqrt(1 - a_s * a_s) * rng.normal()
        v = min(vmax, max(SPEED_MIN * vmax, v))
        h = float(self.heading[i])
        # Look ahead; if blocked, steer hard towards the side whose probes are freer.
        probe = max(PROBE_MIN, v * PROBE_S)
        if self._gap(i, spec, x + probe * math.cos(h), y + probe * math.sin(h)) <= MARGIN:

            def side_gap(s: float) -> float:
                return min(
                    self._gap(
                        i, spec, x + probe * math.cos(h + s * a), y + probe * math.sin(h + s * a)
                    )
                    for a in PROBE_ANGLES
                )

            left, right = side_gap(1.0), side_gap(-1.0)
            side = (
                (1.0 if turn >= 0 else -1.0) if left == right else (1.0 if left > right else -1.0)
            )
            turn = side * TURN_MAX
        turn = min(TURN_MAX, max(-TURN_MAX, turn))
        h += turn * dt
        # The step itself: the new heading, else the nearest free heading, else wait.
        side = 1.0 if turn >= 0 else -1.0
        step = v * dt
        offsets = [0.0] + [
            s * k * ESCAPE_STEP for k in range(1, _N_ESCAPE + 1) for s in (side, -side)
        ]
        for off in offsets:
            nx, ny = x + step * math.cos(h + off), y + step * math.sin(h + off)
            if self._gap(i, spec, nx, ny) > MARGIN:
                self.positions[i, :2] = (nx, ny)
                h += off
                break
        self.turn[i] = turn
        self.speed[i] = v
        self.heading[i] = math.remainder(h, math.tau)

    # --- way-points ----------------------------------------------------------------------

    def _step_waypoints(self, i: int, spec: Mover, dt: float) -> None:
        if self.done[i] or not spec.waypoints:
            return
        budget = spec.max_speed * dt
        x, y = float(self.positions[i, 0]), float(self.positions[i, 1])
        idle = 0  # legs of zero length in a row (all points equal: nowhere to go)
        while budget > 1e-12 and idle <= len(spec.waypoints):
            tx, ty = spec.waypoints[self.leg[i]]
            d = math.hypot(tx - x, ty - y)
            idle = idle + 1 if d <= 1e-12 else 0
            if d > budget:
                x += (tx - x) / d * budget
                y += (ty - y) / d * budget
                budget = 0.0
            else:
                x, y = tx, ty
                budget -= d
                if self.leg[i] + 1 < len(spec.waypoints):
                    self.leg[i] += 1
                elif spec.loop:
                    self.leg[i] = 0
                else:
                    self.done[i] = True
                    break
        # Legs that `check` found clear need no test here; otherwise wait in front of the
        # obstacle rather than pass through it.
        if i in self._clear_script or self._gap(i, spec, x, y) > MARGIN:
            self.positions[i, :2] = (x, y)


def _legs(spec: Mover) -> list[tuple[str, Point, Point]]:
    """(field, from, to) of every straight leg a way-point mover drives, in order."""
    pts: list[Point] = [(spec.start[0], spec.start[1]), *((x, y) for x, y in spec.waypoints)]
    legs = [(f"waypoints[{j}]", pts[j], pts[j + 1]) for j in range(len(spec.waypoints))]
    if spec.loop and len(spec.waypoints) > 1:
        legs.append(("waypoints[0]", pts[-1], pts[1]))
    return legs


def _leg_blocked(
    a: Point, b: Point, radius: float, static_map: shapes.StaticMap
) -> tuple[float, float] | None:
    """Where a disc of ``radius`` [m] driven from ``a`` to ``b`` [m] comes within ``MARGIN``
    of the static map, or None. Sampled every ``_LEG_STEP`` m and required to clear
    ``MARGIN + _LEG_STEP / 2`` there, so every point between samples clears ``MARGIN``."""
    n = max(2, math.ceil(math.dist(a, b) / _LEG_STEP) + 1)
    s = np.linspace(0.0, 1.0, n)[:, None]
    line = np.asarray(a, dtype=float) * (1 - s) + np.asarray(b, dtype=float) * s
    gap = shapes.clearance(line, np.full(n, radius), static_map)
    k = int(np.argmin(gap))
    if gap[k] > MARGIN + _LEG_STEP / 2:
        return None
    return float(line[k, 0]), float(line[k, 1])


def simulate(
    specs: Sequence[Mover], static_map: shapes.StaticMap, seed: int, dt: float, ticks: int
) -> FloatArray:
    """(ticks + 1, K, 2) positions [m] of every mover, the start first, stepped by ``dt`` [s]."""
    mv = Movers(specs, static_map, seed)
    out = np.empty((ticks + 1, len(mv), 2))
    out[0] = mv.positions[:, :2]
    for k in range(ticks):
        mv.step(dt)
        out[k + 1] = mv.positions[:, :2]
    return out


def check(specs: Sequence[Mover], static_map: shapes.StaticMap) -> list[str]:
    """Problems that would stop a mover from moving as written, one per line, each starting
    with its field path: a start that overlaps the static map or lies outside the area, an
    area smaller than the disc, a scripted leg that passes through an obstacle."""
    out: list[str] = []
    for i, spec in enumerate(specs):
        at = f"$.movers[{i}]"
        if not (spec.radius > 0 and math.isfinite(spec.radius)):
            continue  # scenario.validate reports it
        start = np.array([spec.start], dtype=float)
        g = shapes.clearance(start, np.array([spec.radius]), static_map)[0]
        if g <= MARGIN:
            out.append(
                f"{at}.start: the mover starts inside or touching an obstacle (gap {g:.3f} m)"
            )
        if spec.motion == "random" and spec.area is not None:
            ax0, ay0, ax1, ay1 = spec.area
            if not (ax1 - ax0 > 2 * spec.radius and ay1 - ay0 > 2 * spec.radius):
                out.append(
                    f"{at}.area: {list(spec.area)} is too small for a disc of radius "
                    f"{spec.radius} m (need xmax - xmin and ymax - ymin > 2 radius)"
                )
            elif not (
                ax0 + spec.radius < spec.start[0] < ax1 - spec.radius
                and ay0 + spec.radius < spec.start[1] < ay1 - spec.radius
            ):
                out.append(
                    f"{at}.start: {list(spec.start)} does not keep the disc inside its "
                    f"area {list(spec.area)}"
                )
        if spec.motion == "waypoints":
            for field, a, b in _legs(spec):
                hit = _leg_blocked(a, b, spec.radius, static_map)
                if hit is not None:
                    out.append(
                        f"{at}.{field}: the leg {list(a)} -> {list(b)} passes within "
                        f"{MARGIN} m of an obstacle near ({hit[0]:.2f}, {hit[1]:.2f})"
                    )
    return out
