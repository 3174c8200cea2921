"""The scenario file's data types (DESIGN.md, "Scenario files"): msgspec Structs and nothing
else.

``ScenarioFile`` is what a TOML file decodes into (``forbid_unknown_fields``: a typo fails
loudly), ``Scenario`` what the world runs: every robot's ``[robot]`` defaults filled in
(``Robot``). Loading is ``world/scenario.py``, the checks ``world/scenario_checks.py``;
this module imports nothing of the world, so the pure cores (``movers.py``, ``shapes.py``)
can take these types without importing the loader, which imports them.
Units: metres, radians, seconds.

Each field of the file says what it is in its ``msgspec.Meta(description=...)`` and each
struct in its docstring: ``vtpc-scenario schema`` prints both (JSON Schema ``description``,
beside each field's ``default``), and docs/scenarios.md says the same for people. A robot
setting is described once, in ``ROBOT_DOC``: the ``[robot]`` table and each ``[[robots]]``
override take their text from it.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from vtpc.protocol.types import Dynamics, Point, Pose, Replan, SonarModel


def about(text: str) -> msgspec.Meta:
    """A field's description for the JSON schema."""
    return msgspec.Meta(description=text)


# What each robot setting means (the [robot] table's fields, overridable per robot).
ROBOT_DOC: dict[str, str] = {
    "radius": "[m] the robot's disc (collisions, clearance); a Pioneer 3-DX by default",
    "wheel_base": "[m] separation L of the two wheels: omega = (vR - vL) / L",
    "max_wheel_speed": "[m/s] each wheel's speed is clipped to +-this (the paper's 0.5)",
    "sonar_range": "[m] a sonar reads this when it has no nearer echo (the paper's 4 m)",
    "goal_tolerance": "[m] the robot has reached its goal when its centre is this near it",
    "planner": "the planner its agent runs: vtpc-nav (the default stack), vtpc (the paper's "
    "method), apf, dwa, dstar, pso, or a plug-in (package.module:Class, or an entry point of "
    "group vtpc.planners); vtpc-agent --planner overrides it",
    "traffic": "the fleet traffic rule (agents/traffic.py: speed governor, random back-off, "
    "pass on the right) for the vtpc and apf planners; vtpc-nav always runs it",
    "governor": "the safety governor after the planner (agents/nav/governor.py: never faster "
    "than it can stop before the nearest echo); false is the ablation",
    "dynamics": '"p3dx": the world limits the accelerations (max_accel, max_decel, '
    'max_rot_accel), as MobileSim does; "kinematic": the wheel speeds apply at once, the '
    "paper's eq. (2)-(4)",
    "max_accel": "[m/s^2] p3dx: largest linear acceleration while |v| grows (MobileSim's P3-DX)",
    "max_decel": "[m/s^2] p3dx: largest linear deceleration while |v| shrinks",
    "max_rot_accel": "[rad/s^2] p3dx: largest angular acceleration, either way",
    "sonar_model": '"cone": each sonar reads the nearest echo inside its beam (beam_width); '
    '"ray": one exact ray along its heading, blind between neighbouring beams',
    "beam_width": "[rad] cone: the full width of each sonar's beam, 0 < beam_width < pi "
    "(0.5236 = 30 deg); a ray ignores it",
    "range_noise": "[m] standard deviation of Gaussian noise on each echo, >= 0, seeded by "
    "the scenario seed and the tick",
    "miss_prob": "[-] probability in [0, 1] that a reading misses its echo and reads "
    "sonar_range, seeded",
    "replan": '"pulse": VTPC plans a way-point every control pulse; "waypoint": only once the '
    "last one is reached (the paper's Algorithm 1); read by vtpc and apf",
}


def setting(field: str) -> msgspec.Meta:
    """The description of ``[robot]`` setting ``field``."""
    return about(ROBOT_DOC[field])


def override(field: str) -> msgspec.Meta:
    """The description of a ``[[robots]]`` entry's override of ``field``."""
    return about(f"{ROBOT_DOC[field]} (this robot's; unset: the [robot] value)")


class RobotDefaults(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The [robot] table: settings for every robot, each overridable in a [[robots]] entry;
    the defaults are a Pioneer 3-DX as MobileSim models it."""

    radius: Annotated[float, setting("radius")] = 0.25  # [m] Pioneer 3-DX as a disc
    wheel_base: Annotated[float, setting("wheel_base")] = 0.33  # [m] wheel separation L
    max_wheel_speed: Annotated[float, setting("max_wheel_speed")] = 0.5  # [m/s] the paper's
    sonar_range: Annotated[float, setting("sonar_range")] = 4.0  # [m] the paper's 4 m
    goal_tolerance: Annotated[float, setting("goal_tolerance")] = 0.01  # [m] the paper's
    planner: Annotated[str, setting("planner")] = "vtpc-nav"  # the default stack
    traffic: Annotated[bool, setting("traffic")] = False  # the paper has none
    governor: Annotated[bool, setting("governor")] = True  # false: the ablation
    dynamics: Annotated[Dynamics, setting("dynamics")] = "p3dx"
    max_accel: Annotated[float, setting("max_accel")] = 0.3  # [m/s^2] MobileSim: accel 0.3
    max_decel: Annotated[float, setting("max_decel")] = 0.6  # [m/s^2] MobileSim: decel 0.6
    max_rot_accel: Annotated[float, setting("max_rot_accel")] = 1.74  # [rad/s^2] MobileSim
    sonar_model: Annotated[SonarModel, setting("sonar_model")] = "cone"  # MobileSim's sview
    beam_width: Annotated[float, setting("beam_width")] = 0.5236  # [rad] 30 deg
    range_noise: Annotated[float, setting("range_noise")] = 0.0  # [m] std
    miss_prob: Annotated[float, setting("miss_prob")] = 0.0  # [-]
    replan: Annotated[Replan, setting("replan")] = "pulse"


# The per-robot settings: RobotSpec's optional overrides, Robot's filled-in values.
ROBOT_FIELDS: tuple[str, ...] = RobotDefaults.__struct_fields__


class RobotSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """One [[robots]] entry: its id, start and goal, and any [robot] setting overridden for
    this robot alone."""

    id: Annotated[int, about("the robot's id, >= 0 and unique: vtpc-agent --id K drives it")]
    start: Annotated[
        Pose,
        about(
            "[m, m, rad] the start pose x, y, theta: theta is the heading in radians, "
            "counter-clockwise from the +x axis (0.785398 = 45 deg)"
        ),
    ]
    goal: Annotated[Point, about("[m] the goal x, y")]
    planner: Annotated[str | None, override("planner")] = None
    radius: Annotated[float | None, override("radius")] = None
    wheel_base: Annotated[float | None, override("wheel_base")] = None
    max_wheel_speed: Annotated[float | None, override("max_wheel_speed")] = None
    sonar_range: Annotated[float | None, override("sonar_range")] = None
    goal_tolerance: Annotated[float | None, override("goal_tolerance")] = None
    traffic: Annotated[bool | None, override("traffic")] = None
    governor: Annotated[bool | None, override("governor")] = None
    dynamics: Annotated[Dynamics | None, override("dynamics")] = None
    max_accel: Annotated[float | None, override("max_accel")] = None
    max_decel: Annotated[float | None, override("max_decel")] = None
    max_rot_accel: Annotated[float | None, override("max_rot_accel")] = None
    sonar_model: Annotated[SonarModel | None, override("sonar_model")] = None
    beam_width: Annotated[float | None, override("beam_width")] = None
    range_noise: Annotated[float | None, override("range_noise")] = None
    miss_prob: Annotated[float | None, override("miss_prob")] = None
    replan: Annotated[Replan | None, override("replan")] = None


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


class Rect(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A [[rects]] entry: a static rectangle, solid inside."""

    center: Annotated[Point, about("[m] the centre x, y")]
    size: Annotated[Point, about("[m] width (along x before the turn) and height, each > 0")]
    angle: Annotated[float, about("[rad] turned counter-clockwise about its centre")] = 0.0


class Wall(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A [[walls]] entry: a polyline wall, each piece a solid strip centred on its line."""

    points: Annotated[list[Point], about("[m] the polyline's points x, y: at least two")]
    thickness: Annotated[float, about("[m] the strip's full width, >= 0; 0 is a bare segment")] = (
        0.1
    )


class Circle(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A [[circles]] entry: a static disc, e.g. a pillar."""

    center: Annotated[Point, about("[m] the centre x, y")]
    radius: Annotated[float, about("[m] the disc's radius, > 0")]


class Mover(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A [[movers]] entry: a disc moving with dynamics the robots do not know (the paper's
    §V; world/movers.py). Agents see it only as sonar echoes; it avoids the static map but
    not the robots, and a robot touching it is the robot's collision."""

    radius: Annotated[float, about("[m] the disc's radius, > 0")]
    start: Annotated[Point, about("[m] where it is at t = 0, x, y, clear of the static map")]
    max_speed: Annotated[float, about("[m/s] its top speed, >= 0 (0: it stands still)")]
    motion: Annotated[
        Literal["random", "waypoints"],
        about(
            '"random": smooth seeded random motion inside area at up to max_speed; '
            '"waypoints": straight legs at max_speed from start through waypoints'
        ),
    ] = "random"
    area: Annotated[
        tuple[float, float, float, float] | None,
        about(
            "[m] random: the box xmin, ymin, xmax, ymax its disc stays inside (required "
            "for random motion; start must lie inside it)"
        ),
    ] = None  # xmin ymin xmax ymax [m]
    waypoints: Annotated[
        list[Point],
        about("[m] waypoints: the points x, y it drives to in turn (required for waypoints)"),
    ] = []
    loop: Annotated[
        bool,
        about(
            "waypoints: after the last point go back to the first and round again; false: "
            "stop at the last"
        ),
    ] = True


class ScenarioFile(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A vtpc scenario file (TOML): the room, its static obstacles and movers, and the
    robots with their starts, goals and settings. Units: metres, radians, seconds."""

    name: Annotated[str, about("the scenario's name, [A-Za-z0-9_-]+ (records and tables)")]
    robots: Annotated[
        list[RobotSpec],
        about("the robots, one [[robots]] table each: at least one, ids unique"),
    ]
    bounds: Annotated[
        tuple[float, float, float, float],
        about(
            "[m] the room: xmin, ymin, xmax, ymax (x to the right, y up); its boundary is a "
            "wall and every start and goal lies inside it"
        ),
    ]  # xmin ymin xmax ymax [m]
    description: Annotated[str, about("free text: what the scenario models")] = ""
    dt: Annotated[
        float,
        about("[s] control pulse and world tick: one scan and one command per robot per dt"),
    ] = 0.05
    max_time: Annotated[
        float, about("[s] sim-time limit: the run ends then (max_time) if robots still drive")
    ] = 120.0
    seed: Annotated[
        int,
        about(
            "seeds everything random: movers, sonar noise and misses, the traffic rule's "
            "back-offs (lockstep: same seed, same run)"
        ),
    ] = 0
    robot: Annotated[RobotDefaults, about("settings for every robot (the [robot] table)")] = (
        RobotDefaults()
    )
    rects: Annotated[list[Rect], about("static rectangles ([[rects]] tables)")] = []
    walls: Annotated[list[Wall], about("polyline walls ([[walls]] tables)")] = []
    circles: Annotated[list[Circle], about("static discs ([[circles]] tables)")] = []
    movers: Annotated[list[Mover], about("moving obstacles ([[movers]] tables)")] = []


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
