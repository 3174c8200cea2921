"""Getting out of the way of what moves: a velocity-obstacle check on tracked echoes (not in
the paper).

A *threat* is a track (agents/nav/tracks.py) seen for at least `min_seen` pulses, moving at
`min_speed` [m/s] or more, within `reach` [m]. Its body
is taken as a disc of `obstacle_radius` [m] behind its nearest echo (the echo is on the
surface that faces the robot) moving on at the estimated velocity.

With no threat the planner's command passes unchanged. With one, each candidate command
(v, ω) — the planner's own first, then a fixed grid inside the wheel limits — is rolled
out for `horizon` [s] under the acceleration limits from the robot's current (v, ω), and
scored by the smallest predicted gap to every threat (and, over the first `static_s` [s],
to this scan's other echoes, so an escape does not run into a wall). The planner's command
stands if its gap is at least `safe` [m]; otherwise the candidate with the largest gap
(capped at `safe` + `slack`, so that among safe ones the one nearest the planner's wins);
when every one meets a threat, one that is not driving into it then (a robot hit while it
stands or backs away is not at fault), and of those the one that meets it latest. The last
escape keeps a small edge, so that near-equal escapes do not alternate pulse by pulse.

With `keep` > 0 (`vtpc-nav` on open ground, once a track has lingered near) a threat
already nearer than `keep` [m] is to be got farther off, not only kept from contact: the
planner's command stands only if its gap after `keep_s` [s] is at least `keep` (and its
smallest gap at least `safe`); else the candidate with the largest gap after `keep_s` wins
(capped at `keep` + `slack`), among those that meet no threat. The smallest gap over the
roll-out cannot tell a robot that gets away from one that stays beside a mover: it is the
gap now for both.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vtpc.agents.nav.tracks import CONFIRMED, Track
from vtpc.protocol.types import FloatArray


@dataclass(frozen=True)
class AvoidParams:
    min_seen: int = CONFIRMED  # [pulses]
    min_speed: float = 0.05  # [m/s] slower tracks count as static (whether one closes in
    # is the roll-out's to tell, not a gate's)
    reach: float = 3.0  # [m]
    obstacle_radius: float = 0.3  # [m]
    horizon: float = 2.5  # [s]
    step: float = 0.1  # [s] roll-out step
    safe: float = 0.15  # [m] predicted gap that needs no change
    slack: float = 0.25  # [m] gap beyond `safe` that still scores
    static_s: float = 1.0  # [s] roll-out time checked against the static echoes
    static_margin: float = 0.05  # [m]
    stick: float = 0.05  # [m] edge of the last escape's gap
    stick_s: float = 0.3  # [s] edge of the last escape's time to contact
    keep: float = 0.0  # [m] a threat nearer than this now: get it farther off (0: off)
    keep_s: float = 1.0  # [s] ... judged by the gap this far into the roll-out


def threats(
    tracks: list[Track], pos: npt.ArrayLike, p: AvoidParams = AvoidParams()
) -> list[tuple[FloatArray, FloatArray]]:
    """(centre (2,), velocity (2,)) [m, m/s] of every track that drives at the robot."""
    here = np.asarray(pos, dtype=float).reshape(2)
    out = []
    for t in tracks:
        if t.seen < p.min_seen or t.missed > 0 or t.speed < p.min_speed:
            continue
        to_robot = here - t.near
        d = math.hypot(float(to_robot[0]), float(to_robot[1]))
        if d <= 0.0 or d > p.reach:
            continue
        out.append((t.near - to_robot / d * p.obstacle_radius, t.vel.copy()))
    return out


@functools.cache
def _candidates(vmax: float, wheel_base: float) -> FloatArray:
    """(C, 2) (v, ω) inside |v| + |ω|·L/2 <= vmax."""
    out = []
    for v in np.linspace(-vmax, vmax, 9):
        for w in np.linspace(-2.0, 2.0, 9):
            if abs(v) + abs(w) * wheel_base / 2 <= vmax + 1e-9:
                out.append((v, w))
    return np.array(out, dtype=float)


@functools.cache
def _levels(
    vmax: float, wheel_base: float
) -> tuple[list[float], list[int], list[float], list[int]]:
    """The distinct v and ω of `_candidates` and, per candidate, the index of its own in
    each list, both shifted by one: index 0 is kept for the planner's command."""
    cand = _candidates(vmax, wheel_base)
    vs, iv = np.unique(cand[:, 0], return_inverse=True)
    ws, iw = np.unique(cand[:, 1], return_inverse=True)
    return vs.tolist(), (iv.reshape(-1) + 1).tolist(), ws.tolist(), (iw.reshape(-1) + 1).tolist()


def _ramp(c: float, now: float, up: float, down: float, steps: int) -> list[float]:
    """The speed after each of `steps` roll-out steps that move from `now` towards `c` by
    at most `up` per step while |c| exceeds the speed's magnitude, else `down` (`up` =
    `down` for the turn rate): the per-candidate update of the roll-out, v += clip(c - v,
    -lim, lim), in plain floats. A speed that has reached its target stays there exactly
    (c - v = 0), so the rest is filled in."""
    x, ac = now, abs(c)
    out: list[float] = []
    for k in range(steps):
        if x == c and (x != 0.0 or math.copysign(1.0, x) > 0.0):  # -0.0 + 0.0 = 0.0
            out.extend([x] * (steps - k))
            break
        lim = up if ac > abs(x) else down
        x += min(max(c - x, -lim), lim)
        out.append(x)
    return out


def _ramps(
    targets: list[float], now: float, up: float, down: float, steps: int
) -> npt.NDArray[np.float64]:
    """(steps, N) `_ramp` towards each of `targets` (N,)."""
    return np.array([_ramp(c, now, up, down, steps) for c in targets]).T


def _own_gap(
    pose: tuple[float, float, float],
    v_right: float,
    v_left: float,
    current: tuple[float, float],
    danger: list[tuple[FloatArray, FloatArray]],
    stat: FloatArray,
    radius: float,
    wheel_base: float,
    accel: tuple[float, float, float],
    p: AvoidParams,
) -> float:
    """[m] the smallest predicted gap to any threat along the planner's own command (-∞
    if it meets a static echo within `static_s`): the roll-out of `choose` for that one
    candidate, in plain floats. Static echoes out of reach within `static_s` are left out
    first: the speed never exceeds the larger of the current and the commanded one, so
    the robot travels at most that times `static_s` (plus a step and 1 µm to spare)."""
    x, y, th = pose
    cv, cw = 0.5 * (v_right + v_left), (v_right - v_left) / wheel_base
    v, w = current
    acc, dec, rot = accel
    dt = p.step
    reach = radius + p.obstacle_radius
    threats = [(float(c[0]), float(c[1]), float(u[0]), float(u[1])) for c, u in danger]
    near2 = (radius + p.static_margin) ** 2
    span = radius + p.static_margin + max(abs(v), abs(cv)) * (p.static_s + dt) + 1e-6
    statics: list[list[float]] = stat[np.hypot(stat[:, 0] - x, stat[:, 1] - y) <= span].tolist()
    gap = math.inf
    steps = round(p.horizon / dt)
    vs = _ramp(cv, v, acc * dt, dec * dt, steps)
    ws = _ramp(cw, w, rot * dt, rot * dt, steps)
    for k, v, w in zip(range(1, steps + 1), vs, ws, strict=True):
        th += w * dt
        x += v * math.cos(th) * dt
        y += v * math.sin(th) * dt
        t = k * dt
        for ox, oy, ux, uy in threats:
            g = math.hypot(x - ox - ux * t, y - oy - uy * t) - reach
            if g < gap:
                gap = g
        if t <= p.static_s + 1e-9:
            for sx, sy in statics:
                if (x - sx) ** 2 + (y - sy) ** 2 < near2:
                    return -math.inf
    return gap


def _roll_out(
    pose: tuple[float, float, float],
    cand: FloatArray,
    current: tuple[float, float],
    danger: list[tuple[FloatArray, FloatArray]],
    stat: FloatArray,
    radius: float,
    wheel_base: float,
    vmax: float,
    accel: tuple[float, float, float],
    p: AvoidParams,
) -> tuple[FloatArray, FloatArray, npt.NDArray[np.bool_], FloatArray]:
    """Every candidate (C, 2) (v, ω) of `choose` rolled out for `horizon`: per candidate the
    smallest predicted gap to a threat (-∞ if it meets a static echo of `stat` within
    `static_s`), the time [s] of its first contact (0 after a static one, `horizon` with
    none) and whether it drives into the threat then.

    The speeds step by step in plain floats (`_ramp`, once per distinct v and ω: the grid
    has 9 of each), then the poses of all steps at once: headings and positions are running
    sums (`np.add.accumulate`, left to right: the same additions as one step at a time),
    and the gaps are (steps, C, threats) arrays. Each number is the one a step-by-step
    loop over the candidates computes."""
    x, y, th = pose
    dt = p.step
    steps = round(p.horizon / dt)
    acc, dec, rot = accel
    vs, iv, ws, iw = _levels(vmax, wheel_base)
    n = cand.shape[0]
    v = _ramps([float(cand[0, 0]), *vs], current[0], acc * dt, dec * dt, steps)[:, [0, *iv]]
    w = _ramps([float(cand[0, 1]), *ws], current[1], rot * dt, rot * dt, steps)[:, [0, *iw]]
    pth = np.add.accumulate(np.vstack([np.full((1, n), th), w * dt]), axis=0)[1:]  # (T, C)
    cos, sin = np.cos(pth), np.sin(pth)
    px = np.add.accumulate(np.vstack([np.full((1, n), x), v * cos * dt]), axis=0)[1:]
    py = np.add.accumulate(np.vstack([np.full((1, n), y), v * sin * dt]), axis=0)[1:]
    tk = np.arange(1, steps + 1) * dt  # (T,) [s]
    centres = np.array([c for c, _ in danger])  # (K, 2)
    vels = np.array([u for _, u in danger])
    obs = centres[None, :, :] + vels[None, :, :] * tk[:, None, None]  # (T, K, 2)
    ox, oy = obs[:, None, :, 0], obs[:, None, :, 1]
    d = np.hypot(px[:, :, None] - ox, py[:, :, None] - oy) - (radius + p.obstacle_radius)
    dmin = d.min(axis=2)  # (T, C)
    gap = dmin.min(axis=0)
    contact = dmin < 0.0
    met = contact.any(axis=0)  # (C,)
    first = contact.argmax(axis=0)  # the step of the first contact, where `met`
    hit = np.zeros(n, dtype=bool)  # meets a static echo ...
    hit_at = np.zeros(n, dtype=np.int64)  # ... first at this step
    near = int(np.count_nonzero(tk <= p.static_s + 1e-9))
    # static echoes no candidate reaches within `static_s` (as in `_own_gap`) are left out
    span = (
        radius
        + p.static_margin
        + max(abs(current[0]), float(np.abs(cand[:, 0]).max())) * (p.static_s + dt)
        + 1e-6
    )
    stat = stat[np.hypot(stat[:, 0] - x, stat[:, 1] - y) <= span]
    if stat.shape[0] and near:
        ds = np.hypot(
            px[:near, :, None] - stat[None, None, :, 0], py[:near, :, None] - stat[None, None, :, 1]
        )
        close = ds.min(axis=2) < radius + p.static_margin  # (near, C)
        hit, hit_at = close.any(axis=0), close.argmax(axis=0)
    gap = np.where(hit, -np.inf, gap)
    later = np.where(hit, 0.0, np.where(met, tk[first], p.horizon))
    # driving into it at the first contact, unless a static echo was met before
    rows = np.flatnonzero(met & ~(hit & (hit_at < first)))
    k = first[rows]
    j = d[k, rows].argmin(axis=1)
    toward = (obs[k, j, 0] - px[k, rows]) * cos[k, rows] + (obs[k, j, 1] - py[k, rows]) * sin[
        k, rows
    ]
    driving_in = np.zeros(n, dtype=bool)
    driving_in[rows] = v[k, rows] * toward > 0.0
    return gap, later, driving_in, dmin


def choose(
    pose: npt.ArrayLike,
    v_right: float,
    v_left: float,
    current: tuple[float, float],
    danger: list[tuple[FloatArray, FloatArray]],
    static_points: npt.ArrayLike,
    radius: float,
    wheel_base: float,
    vmax: float,
    accel: tuple[float, float, float],
    p: AvoidParams = AvoidParams(),
    last: tuple[float, float] | None = None,
) -> tuple[float, float]:
    """(v_right, v_left) [m/s]: the planner's, or the escape with the largest predicted gap
    (module docstring). `current` = (v, ω) now; `accel` = (accelerate [m/s²], brake [m/s²],
    rotate [rad/s²]), each ∞ for none; `last`: the (v_right, v_left) of the last escape,
    which keeps a small edge (`stick`) so that near-equal escapes do not alternate."""
    if not danger:
        return v_right, v_left
    x, y, th = (float(a) for a in np.asarray(pose, dtype=float).reshape(3))
    stat = np.asarray(static_points, dtype=float).reshape(-1, 2)
    own_gap = _own_gap(
        (x, y, th), v_right, v_left, current, danger, stat, radius, wheel_base, accel, p
    )
    near = p.keep > 0.0 and any(
        math.hypot(x - float(c[0]), y - float(c[1])) - radius - p.obstacle_radius < p.keep
        for c, _ in danger
    )
    if own_gap >= p.safe and not near:
        return v_right, v_left  # the common case, in plain floats: no escape needed
    own = np.array([[0.5 * (v_right + v_left), (v_right - v_left) / wheel_base]])
    cand = np.vstack([own, _candidates(vmax, wheel_base)])  # (C, 2)
    gap, later, driving_in, dmin = _roll_out(
        (x, y, th), cand, current, danger, stat, radius, wheel_base, vmax, accel, p
    )
    if near:
        away = dmin[min(round(p.keep_s / p.step), dmin.shape[0]) - 1]
        if gap[0] >= p.safe and away[0] >= p.keep:
            return v_right, v_left
        score = np.where(gap >= 0.0, np.minimum(away, p.keep + p.slack), -1.0)
    elif gap[0] >= p.safe:
        return v_right, v_left
    else:
        # first the gap (capped: beyond safe + slack all are as good); candidates that
        # meet a threat all share the lowest rank and go by the time they gain before contact
        score = np.where(gap >= 0.0, np.minimum(gap, p.safe + p.slack), -1.0)
    if last is not None:
        lv, lw = 0.5 * (last[0] + last[1]), (last[0] - last[1]) / wheel_base
        same = (np.abs(cand[:, 0] - lv) < 1e-9) & (np.abs(cand[:, 1] - lw) < 1e-9)
        score = np.where(same & (gap >= 0.0), score + p.stick, score)
        later = np.where(same, later + p.stick_s, later)
    # among equal ones, the one nearest the planner's command (normalised distance)
    near = np.hypot((cand[:, 0] - own[0, 0]) / vmax, (cand[:, 1] - own[0, 1]) / 2.0)
    best = int(np.lexsort((near, -later, driving_in, -score))[0])
    vb, wb = cand[best]
    return float(vb + wb * wheel_base / 2), float(vb - wb * wheel_base / 2)
