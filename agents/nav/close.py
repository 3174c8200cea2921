"""Close quarters: never be driving into something that moves when it reaches the robot (not
in the paper).

The roll-out of agents/nav/avoid.py trusts a track's velocity, and the governor
(agents/nav/governor.py) brakes only for echoes in the path the command sweeps. Neither
covers a moving echo close beside the robot's front whose velocity is not known yet (a
young track, or one just re-formed because its body turned), or known badly: a mover that
turns into the robot's flank meets a robot still rolling forward, and the world counts
that contact the robot's (its velocity had a component towards the contact).

So, per pulse, for every moving echo seen this pulse whose nearest point on the side the
robot is driving to (ahead of the axle when v > 0, behind it when v < 0) lies `close` [m]
or less from the robot's disc (the nearest of its cluster's points on that side: one
cluster can hold two bodies, and a robot between two movers had the one behind as its
nearest point while it drove into the other, movers 5728): take its closing speed c
towards the robot as the track's radial speed plus `error` [m/s] (the tracker's velocity
is good to about that), or `worst` [m/s] while the track is younger than `min_seen`
pulses; it can close the gap g in T = g / c.
The linear speed is capped so the robot can stop within T, one pulse `dt` of latency first,
then braking at `decel`: |v| <= decel * (T - dt). The turn part of the command is kept, so
the robot still turns away.
An echo the robot is passing caps nothing: if the command's speed along the heading, less
the echo's own (its estimate plus `error`; `worst` while young), takes the body
(its near point, `body` [m] deeper along the line of sight) behind the axle before T, a
contact can only come from the side or behind, where the robot is not driving into it.
With no braking limit (pure kinematics) the robot stops at once and nothing is capped.

Last, `touch`: a moving echo of this pulse within `touch` [m] of the disc on the side the
robot drives to (backing: plus what it needs to stop) stops the linear part outright,
tracked or not (two movers closing from front and back at once made one cluster of the one
and no track of the other: the robot backed into the second). The turn part is kept; a
robot standing or turning in place that is hit is not driving into it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vtpc.agents.nav.tracks import CONFIRMED, Track


@dataclass(frozen=True)
class CloseParams:
    close: float = 0.3  # [m] gap to the robot's disc inside which a moving echo counts
    worst: float = 0.5  # [m/s] closing speed of an echo with no velocity fit yet
    floor: float = 0.1  # [m/s] least closing speed assumed (a receding body may turn)
    error: float = 0.15  # [m/s] added to a track's closing speed (its velocity's error)
    min_seen: int = CONFIRMED  # [pulses] a younger track's velocity is not trusted
    body: float = 0.3  # [m] from the near echo to the body's centre (avoid.py's disc)
    touch: float = 0.1  # [m] a moving echo this near the disc stops the robot's way to it,
    # ... plus the way the robot needs to stop from its speed now, and what something
    # closing at `touch_speed` [m/s] covers meanwhile
    touch_speed: float = 0.25


def _nearest_ahead(
    t: Track, x: float, y: float, hx: float, hy: float
) -> tuple[float, float, float, float] | None:
    """(distance, dx, dy, along) [m] from (x, y) to the point of `t`'s cluster (`points`,
    or `near` when it holds none) nearest to it among those ahead along (hx, hy): along > 0;
    the first of equals (at a positive distance, as along > 0). None when every point lies
    behind."""
    best: tuple[float, float, float, float] | None = None
    for px, py in t.points or [t.near.tolist()]:
        dx, dy = px - x, py - y
        along = dx * hx + dy * hy
        if along <= 0.0:
            continue
        dist = math.hypot(dx, dy)
        if best is None or dist < best[0]:
            best = (dist, dx, dy, along)
    return best


def cap_speed(
    pose: npt.ArrayLike,
    v: float,
    tracks: list[Track],
    radius: float,
    decel: float,
    dt: float,
    p: CloseParams = CloseParams(),
) -> float:
    """[m/s] the largest |v| from which the robot at `pose` (3,), commanded `v` [m/s], can
    stop before any moving echo of `tracks` on the side it drives to could reach its disc of
    `radius` [m] (module docstring); ∞ when none is close or there is no braking limit."""
    if not (0.0 < decel < math.inf):
        return math.inf
    x, y, th = (float(a) for a in np.asarray(pose, dtype=float).reshape(3))
    hx, hy = (math.cos(th), math.sin(th)) if v > 0.0 else (-math.cos(th), -math.sin(th))
    cap = math.inf
    for t in tracks:
        if t.missed:
            continue
        side = _nearest_ahead(t, x, y, hx, hy)
        if side is None:
            continue
        dist, dx, dy, along = side  # along: [m] ahead of the axle, on the side driven to
        gap = dist - radius
        if gap > p.close:
            continue
        if t.seen >= p.min_seen:  # radial speed towards the robot plus its error
            ux, uy = float(t.vel[0]), float(t.vel[1])
            c = -(ux * dx + uy * dy) / dist + p.error
            c = min(max(c, p.floor), p.worst)
            follows = ux * hx + uy * hy + p.error  # [m/s] its speed along ours
        else:
            c = follows = p.worst
        t_hit = max(gap, 0.0) / c  # [s]
        passing = abs(v) - follows  # [m/s] the body drifts towards the axle at this
        if passing > 0.0 and (along + p.body * along / dist) / passing < t_hit:
            continue
        cap = min(cap, max(0.0, decel * (t_hit - dt)))
    return cap


def brake(
    pose: npt.ArrayLike,
    v_right: float,
    v_left: float,
    tracks: list[Track],
    radius: float,
    decel: float,
    dt: float,
    p: CloseParams = CloseParams(),
) -> tuple[float, float]:
    """(v_right, v_left) [m/s] with the linear part capped by `cap_speed` for the side the
    command drives to; the turn part kept."""
    v = 0.5 * (v_right + v_left)
    if v == 0.0:
        return v_right, v_left
    cap = cap_speed(pose, v, tracks, radius, decel, dt, p)
    if abs(v) <= cap:
        return v_right, v_left
    turn = 0.5 * (v_right - v_left)
    v = math.copysign(cap, v)
    return v + turn, v - turn


def touch(
    pose: npt.ArrayLike,
    v_right: float,
    v_left: float,
    points: npt.ArrayLike,
    radius: float,
    speed: float = 0.0,
    decel: float = math.inf,
    p: CloseParams = CloseParams(),
) -> tuple[float, float]:
    """(v_right, v_left) [m/s] with the linear part 0 when a moving echo of `points` (E, 2)
    [m] lies within `touch` of the disc of `radius` [m] on the side the command drives to
    (ahead of the axle for v > 0, behind it for v < 0); the turn part kept. Backing at
    `speed` [m/s] now and braking at `decel` [m/s²], the robot needs |speed| / decel [s]
    and speed² / (2 decel) [m] to stop, while the echo closes at `touch_speed`: both are
    added to `touch` (driving forward, `brake` and the governor act ahead; a wider reach
    there stopped robots meeting robots in corridors and doors)."""
    v = 0.5 * (v_right + v_left)
    if v == 0.0:
        return v_right, v_left
    x, y, th = (float(a) for a in np.asarray(pose, dtype=float).reshape(3))
    hx, hy = math.cos(th), math.sin(th)
    s = abs(speed) if v < 0.0 else 0.0  # backing only: ahead, brake and the governor act
    stop = s / decel if decel < math.inf else 0.0  # [s]
    reach = radius + p.touch + 0.5 * s * stop + p.touch_speed * stop
    for px, py in np.asarray(points, dtype=float).reshape(-1, 2).tolist():
        dx, dy = px - x, py - y
        if dx * dx + dy * dy <= reach * reach and v * (dx * hx + dy * hy) > 0.0:
            turn = 0.5 * (v_right - v_left)
            return turn, -turn
    return v_right, v_left
