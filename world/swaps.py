"""The circle swaps of ``vtpc-bench scale``: N robots on a circle, each driving to (nearly)
its antipode, optionally with static clutter inside the circle.

Built on ``generate.circle`` (the plain swap of ``vtpc-scenario circle``) with three rules of
the scale benchmark's own:

- radius rule: R = max(4 m, N * 6r / 2pi) with r = 0.25 m, i.e. neighbouring robots' centres
  1.5 m apart along the circle: one robot diameter plus two diameters of free arc;
- each goal is the antipode turned ``GOAL_TURN`` counter-clockwise about the centre;
- clutter: rectangles on a jittered lattice inside the circle, none near the circle itself
  (the starts and goals).

Pure: no files, no clock; randomness only from the ``seed`` argument (the clutter's).
"""

from __future__ import annotations

import math

import msgspec
import numpy as np

from vtpc.world import generate
from vtpc.world.scenario_types import Rect, ScenarioFile

BODY = 0.25  # [m] robot radius the radius rule is written for (scenario default)
ARC_SPACING = 6 * BODY  # [m] centre to centre along the circle: 1 diameter + 2 of free arc
MIN_RADIUS = 4.0  # [m] smallest circle
SPEED = 0.5  # [m/s] max wheel speed of the generated swaps (as the paper's scenarios)
# Each goal is the antipode turned this far counter-clockwise about the centre: it breaks the
# mirror symmetry of the exact swap, in which a purely reactive pair met head-on has no side
# to choose and collides (every planner here does, at N = 2).
GOAL_TURN = 0.05  # [rad]
# clutter: rectangles on a jittered lattice; any two are >= ~1.5 m apart (3 diameters)
CLUTTER_PITCH = 4.5  # [m] lattice pitch
CLUTTER_JITTER = 0.8  # [m] +- per axis
CLUTTER_SIDE = (0.4, 1.0)  # [m] rectangle sides
CLUTTER_KEEP = 2.0  # [m] no rectangle centre within this of the circle (starts and goals)


def circle_radius(n: int) -> float:
    """[m] The radius rule: neighbours ``ARC_SPACING`` apart along the arc, at least 4 m."""
    return round(max(MIN_RADIUS, n * ARC_SPACING / (2 * math.pi)), 3)


def default_max_time(n: int) -> float:
    """[s] Four times the time to cross the diameter at full speed, plus 60 s: the crowd
    in the middle waits and backs off (agents/traffic.py) before it gets through."""
    return round(4 * 2 * circle_radius(n) / SPEED + 60.0, 1)


def clutter_rects(center: float, radius: float, seed: int) -> list[Rect]:
    """Rectangles on a jittered ``CLUTTER_PITCH`` lattice inside the circle (centres at least
    ``CLUTTER_KEEP`` in from it), sides in ``CLUTTER_SIDE``, any angle."""
    rng = np.random.default_rng(seed)
    k = int(radius / CLUTTER_PITCH) + 1
    g = np.arange(-k, k + 1) * CLUTTER_PITCH
    gx, gy = np.meshgrid(g, g)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    pts = pts + rng.uniform(-CLUTTER_JITTER, CLUTTER_JITTER, pts.shape)
    pts = pts[np.hypot(pts[:, 0], pts[:, 1]) < radius - CLUTTER_KEEP]
    sides = rng.uniform(*CLUTTER_SIDE, (pts.shape[0], 2))
    angles = rng.uniform(0.0, math.pi, pts.shape[0])
    return [
        Rect(
            center=(round(center + float(x), 6), round(center + float(y), 6)),
            size=(round(float(w), 6), round(float(h), 6)),
            angle=round(float(a), 6),
        )
        for (x, y), (w, h), a in zip(pts, sides, angles, strict=True)
    ]


def scenario(
    n: int,
    *,
    cluttered: bool,
    max_time: float | None,
    seed: int = 1,
    traffic: bool = True,
    sonar_model: str | None = None,
) -> ScenarioFile:
    """The N-robot circle swap (with clutter inside the circle if asked); ``max_time`` [s]
    None: ``default_max_time``; ``traffic``: the robots run the fleet traffic rule
    (agents/traffic.py); ``sonar_model``: "cone" or "ray" (None: the scenario default, the
    cone)."""
    radius = circle_radius(n)
    name = f"scale{n}" + ("_clutter" if cluttered else "")
    sf: ScenarioFile = generate.circle(
        n,
        radius,
        name=name,
        max_wheel_speed=SPEED,
        seed=seed,
        max_time=max_time if max_time is not None else default_max_time(n),
        traffic=traffic,
    )
    if sonar_model is not None:
        robot = msgspec.structs.replace(sf.robot, sonar_model=sonar_model)
        sf = msgspec.structs.replace(sf, robot=robot)
    center = sf.bounds[2] / 2
    turned = []
    for r in sf.robots:
        gx, gy = r.goal[0] - center, r.goal[1] - center
        c, s = math.cos(GOAL_TURN), math.sin(GOAL_TURN)
        goal = (round(center + c * gx - s * gy, 6), round(center + s * gx + c * gy, 6))
        turned.append(msgspec.structs.replace(r, goal=goal))
    sf = msgspec.structs.replace(
        sf,
        robots=turned,
        description=sf.description + f"; goals turned {GOAL_TURN} rad from the antipodes",
    )
    if cluttered:
        sf = msgspec.structs.replace(
            sf,
            rects=clutter_rects(center, radius, seed),
            description=sf.description + f"; clutter: rectangles every {CLUTTER_PITCH} m",
        )
    return sf


def text(
    n: int,
    *,
    cluttered: bool,
    max_time: float | None,
    seed: int = 1,
    traffic: bool = True,
    sonar_model: str | None = None,
) -> str:
    """``scenario`` as TOML text (what ``vtpc-bench scale`` writes and loads)."""
    return generate.dumps(
        scenario(
            n,
            cluttered=cluttered,
            max_time=max_time,
            seed=seed,
            traffic=traffic,
            sonar_model=sonar_model,
        )
    )
