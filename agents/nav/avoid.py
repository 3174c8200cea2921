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
    candidate, in plain floats."""
    x, y, th = pose
    cv, cw = 0.5 * (v_right + v_left), (v_right - v_left) / wheel_base
    v, w = current
    acc, dec, rot = accel
    dt = p.step
    reach = radius + p.obstacle_radius
    threats = [(float(c[0]), float(c[1]), float(u[0]), float(u[1])) for c, u in danger]
    statics: list[list[float]] = stat.tolist()
    near2 = (radius + p.static_margin) ** 2
    gap = math.inf
    for k in range(1, round(p.horizon / dt) + 1):
        lim = (acc if abs(cv) > abs(v) else dec) * dt
        v += min(max(cv - v, -lim), lim)
        w += min(max(cw - w, -rot * dt), rot * dt)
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
    if own_gap >= p.safe:
        return v_right, v_left  # the common case, in plain floats: no escape needed
    own = np.array([[0.5 * (v_right + v_left), (v_right - v_left) / wheel_base]])
    cand = np.vstack([own, _candidates(vmax, wheel_base)])  # (C, 2)
    n = cand.shape[0]
    px, py, pth = np.full(n, x), np.full(n, y), np.full(n, th)
    v, w = np.full(n, current[0]), np.full(n, current[1])
    acc, dec, rot = accel
    centres = np.array([c for c, _ in danger])  # (K, 2)
    vels = np.array([u for _, u in danger])
    gap = np.full(n, np.inf)
    ttc = np.full(n, np.inf)  # [s] first predicted contact with a threat
    driving_in = np.zeros(n, dtype=bool)  # ... with the robot driving into it then
    reach_o = radius + p.obstacle_radius
    steps = round(p.horizon / p.step)
    for k in range(1, steps + 1):
        dt = p.step
        speeding = np.abs(cand[:, 0]) > np.abs(v)
        lim = np.where(speeding, acc, dec) * dt
        v = v + np.clip(cand[:, 0] - v, -lim, lim)
        w = w + np.clip(cand[:, 1] - w, -rot * dt, rot * dt)
        pth = pth + w * dt
        px = px + v * np.cos(pth) * dt
        py = py + v * np.sin(pth) * dt
        obs = centres + vels * (k * dt)  # (K, 2)
        d = np.hypot(px[:, None] - obs[None, :, 0], py[:, None] - obs[None, :, 1]) - reach_o
        dmin = d.min(axis=1)
        gap = np.minimum(gap, dmin)
        first = (dmin < 0.0) & np.isinf(ttc)
        if first.any():
            j = d.argmin(axis=1)
            toward = (obs[j, 0] - px) * np.cos(pth) + (obs[j, 1] - py) * np.sin(pth)
            driving_in |= first & (v * toward > 0.0)
            ttc = np.where(first, k * dt, ttc)
        if stat.shape[0] and k * dt <= p.static_s + 1e-9:
            ds = np.hypot(px[:, None] - stat[None, :, 0], py[:, None] - stat[None, :, 1])
            hit = ds.min(axis=1) < radius + p.static_margin
            gap = np.where(hit, -np.inf, gap)
            ttc = np.where(hit, 0.0, ttc)
    if gap[0] >= p.safe:
        return v_right, v_left
    # first the gap (capped: beyond safe + slack all are as good); candidates that meet a
    # threat all share the lowest rank and go by the time they gain before contact
    score = np.where(gap >= 0.0, np.minimum(gap, p.safe + p.slack), -1.0)
    later = np.where(np.isinf(ttc), p.horizon, ttc)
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
