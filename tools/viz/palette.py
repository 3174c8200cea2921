"""The figures' colours, as 0-255 RGB: the paper's (§V: a robot's path green, the second
robot's blue, start orange, goal green, static obstacles black, moving obstacles red) for the
maps, and the series colours of the benchmark charts. Shared by the matplotlib figures
(``plot``, ``charts``) and the Rerun bridge (``paint``), which must not load matplotlib to
read them."""

from __future__ import annotations

RGB = tuple[int, int, int]

# each robot's path: the paper's green, then its second robot's blue, then distinct hues
ROBOT_COLOURS: list[RGB] = [
    (0, 160, 0),
    (30, 80, 230),
    (200, 0, 200),
    (0, 170, 190),
    (150, 90, 0),
    (90, 90, 90),
    (240, 120, 0),
    (120, 0, 240),
]
ORANGE: RGB = (255, 140, 0)  # start
GREEN: RGB = (0, 200, 0)  # goal
BLACK: RGB = (0, 0, 0)  # static obstacles, walls
RED: RGB = (220, 0, 0)  # movers' tracks, collisions
GRID: RGB = (235, 235, 235)

# several runs on one map (vtpc-bench table3, table4): one colour per label, in order
OVERLAY_COLOURS: list[RGB] = [
    (0, 150, 0),
    (230, 120, 0),
    (30, 80, 230),
    (200, 0, 200),
    (120, 120, 120),
    (0, 170, 190),
    (150, 90, 0),
    (120, 0, 240),
]

# one colour per series in the charts (vtpc-bench scale, suite, sweep)
CHART_COLOURS: list[RGB] = [
    (30, 80, 230),
    (220, 60, 0),
    (0, 150, 60),
    (150, 0, 170),
    (120, 120, 120),
]


def mpl(c: RGB) -> tuple[float, float, float]:
    """``c`` as matplotlib's 0-1 floats (k / 255 renders back to exactly k in a PNG)."""
    return (c[0] / 255, c[1] / 255, c[2] / 255)
