"""The scenario file's data types (DESIGN.md, "Scenario files"): msgspec Structs and nothing
else.

``ScenarioFile`` is what a TOML file decodes into (``forbid_unknown_fields``: a typo fails
loudly), ``Scenario`` what the world runs: every robot's ``[robot]`` defaults filled in
(``Robot``). Loading, validation and the task a robot is given are ``world/scenario.py``;
this module imports nothing of the world, so the pure cores (``movers.py``, ``shapes.py``)
can take these types without importing the loader, which imports them.
Units: metres, radians, seconds.

The structs of the file say what they are in a comment, not a docstring: msgspec writes a
docstring into ``vtpc-scenario schema`` as a description, and that output stays as it was.
"""

from __future__ import annotations

from typing import Literal

import msgspec

from vtpc.protocol.types import Dynamics, Point, Pose, Replan, SonarModel


# The file's ``[robot]`` table: settings for every robot, defaults = Pioneer 3-DX.
class RobotDefaults(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    radius: float = 0.25  # [m] Pioneer 3-DX as a disc
    wheel_base: float = 0.33  # [m] wheel separation L
    max_wheel_speed: float = 0.5  # [m/s] the paper's
    sonar_range: float = 4.0  # [m] the paper's 4 m
    goal_tolerance: float = 0.01  # [m] the paper stops within 0.01 m
    planner: str = "vtpc-nav"  # the default stack (agents/planners/nav.py); "vtpc" = the paper
    traffic: bool = False  # fleet traffic rule (agents/traffic.py); the paper has none
    # the safety governor after the planner (agents/nav/governor.py); false: the ablation
    governor: bool = True
    # "p3dx": the world limits accelerations (below); "kinematic": the paper's eq. (2)-(4)
    dynamics: Dynamics = "p3dx"
    max_accel: float = 0.3  # [m/s^2] |v| increasing (MobileSim's P3-DX: accel [0.3 0 1.74])
    max_decel: float = 0.6  # [m/s^2] |v| decreasing (MobileSim: decel [0.6 0 1.74])
    max_rot_accel: float = 1.74  # [rad/s^2] either way (MobileSim: 1.74 both)
    # "cone": nearest echo inside the beam (MobileSim's P3-DX sview 30 deg); "ray": one ray
    sonar_model: SonarModel = "cone"
    beam_width: float = 0.5236  # [rad] full cone width, 30 deg (ignored by "ray")
    range_noise: float = 0.0  # [m] std of Gaussian noise on each echo (seeded)
    miss_prob: float = 0.0  # [-] probability that a reading misses its echo (max range)
    # "pulse": VTPC plans a way-point every pulse; "waypoint": the paper's schedule
    replan: Replan = "pulse"


# The per-robot settings: RobotSpec's optional overrides, Robot's filled-in values.
ROBOT_FIELDS: tuple[str, ...] = RobotDefaults.__struct_fields__


# One ``[[robots]]`` entry: id, start, goal, and any ``[robot]`` setting overridden.
class RobotSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    id: int
    start: Pose
    goal: Point
    planner: str | None = None
    radius: float | None = None
    wheel_base: float | None = None
    max_wheel_speed: float | None = None
    sonar_range: float | None = None
    goal_tolerance: float | None = None
    traffic: bool | None = None
    governor: bool | None = None
    dynamics: Dynamics | None = None
    max_accel: float | None = None
    max_decel: float | None = None
    max_rot_accel: float | None = None
    sonar_model: SonarModel | None = None
    beam_width: float | None = None
    range_noise: float | None = None
    miss_prob: float | None = None
    replan: Replan | None = None


class Robot(msgspec.Struct, frozen=True):
    """A robot with the defaults filled in."""

    id: int
    start: Pose
    goal: Point
    planner: str
    radius: float
    wheel_base: float
    max_wheel_speed: float
    sonar_range: float
    goal_tolerance: float
    traffic: bool = False
    governor: bool = True
    dynamics: Dynamics = "p3dx"
    max_accel: float = 0.3  # [m/s^2]
    max_decel: float = 0.6  # [m/s^2]
    max_rot_accel: float = 1.74  # [rad/s^2]
    sonar_model: SonarModel = "cone"
    beam_width: float = 0.5236  # [rad]
    range_noise: float = 0.0  # [m]
    miss_prob: float = 0.0  # [-]
    replan: Replan = "pulse"


# A static rectangle (``[[rects]]``), solid inside.
class Rect(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    center: Point
    size: Point  # [m] width, height
    angle: float = 0.0  # [rad]


# A polyline wall (``[[walls]]``); thickness 0 is a bare segment.
class Wall(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    points: list[Point]
    thickness: float = 0.1  # [m]


# A static circle (``[[circles]]``), e.g. a pillar.
class Circle(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    center: Point
    radius: float


# A moving obstacle of unknown dynamics (``[[movers]]``, world/movers.py).
class Mover(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    radius: float
    start: Point
    max_speed: float  # [m/s]; the only thing an agent may be told about movers
    motion: Literal["random", "waypoints"] = "random"
    area: tuple[float, float, float, float] | None = None  # xmin ymin xmax ymax [m]
    waypoints: list[Point] = []
    loop: bool = True


# A scenario file as written (``scenario.loads`` fills it into a ``Scenario``).
class ScenarioFile(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    name: str
    robots: list[RobotSpec]
    bounds: tuple[float, float, float, float]  # xmin ymin xmax ymax [m]
    description: str = ""
    dt: float = 0.05  # [s]
    max_time: float = 120.0  # [s]
    seed: int = 0
    robot: RobotDefaults = RobotDefaults()
    rects: list[Rect] = []
    walls: list[Wall] = []
    circles: list[Circle] = []
    movers: list[Mover] = []


class Scenario(msgspec.Struct, frozen=True):
    """A validated scenario: what the world runs."""

    name: str
    description: str
    dt: float
    max_time: float
    seed: int
    bounds: tuple[float, float, float, float]
    robots: list[Robot]
    rects: list[Rect]
    walls: list[Wall]
    circles: list[Circle]
    movers: list[Mover]
    source: str = ""  # the TOML text it was read from
