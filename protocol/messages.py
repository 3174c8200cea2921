"""Wire messages (DESIGN.md, "Messages"): msgspec Structs, msgpack on the wire.

Schema evolution follows msgspec's rules: new fields only at the end, with defaults.
The MACs (``protocol/auth.py``) took the place of the session nonces at the end of ``Scan``,
``Command`` and ``Finished``: a message of the nonce protocol no longer decodes here (an
int where a tag is due: ``wrong_shape``), which is what an unauthenticated message deserves.
One Encoder and one Decoder per type are built once at import (they hold no I/O and no
state beyond msgspec's compiled schema). ``decode`` turns every failure into
``BadMessage`` with a short *kind* so shells can count rejections per kind.
"""

from __future__ import annotations

import math
from typing import Any

import msgspec

from vtpc.protocol.types import (
    Dynamics,
    FinishReason,
    Point,
    Pose,
    Replan,
    RepulsionMode,
    RobotStatus,
    SonarModel,
)

# [bytes] anything larger is dropped unread. The largest legitimate message is the text of a
# generated 1000-robot cluttered scenario (srv/scenario, 0.87 MB); a 1000-robot WorldState is
# 59 kB, a scan 0.2 kB. Zenoh's own receive limit sits just above it (protocol/zenoh_cfg.py).
MAX_PAYLOAD = 1 << 20


class Scan(msgspec.Struct, frozen=True, array_like=True):
    """World -> agent K, once per tick: perfect odometry and 16 sonar ranges."""

    tick: int
    t: float  # [s] sim time
    pose: Pose
    ranges: list[float]  # [m] one per sonar; == max range means no echo
    mac: bytes = b""  # the world's tag under the robot's binding key: agents drop others


class Command(msgspec.Struct, frozen=True, array_like=True):
    """Agent K -> world: the answer to scan ``tick``."""

    tick: int
    v_right: float  # [m/s]
    v_left: float  # [m/s]
    waypoint: Point
    compute_s: float  # [s] wall time of planner + controller for this pulse
    mac: bytes = b""  # the agent's tag under its binding key: the world drops other cmds


class PlannerParams(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Planner knobs the world hands to the agent (VTPC's; baselines read what they need)."""

    perception_radius: float = 4.0  # [m] Rf; defaults to the sonar range
    k_attr: float = 5.0  # eq. (7) gain for Ra < 1 m
    lookahead: float = 0.6  # [m] way-point distance ahead
    mode: RepulsionMode = "sum"  # sum over relevant echoes, or the closest only
    traffic: bool = False  # the fleet traffic rule (agents/traffic.py) on top of the planner
    traffic_seed: int = 0  # seeds the rule's random back-off (with the robot id)
    # When VTPC picks a new way-point: every pulse ("pulse", our default), or only once the
    # robot has reached the last one ("waypoint", Algorithm 1 lines 13-17)
    replan: Replan = "pulse"
    governor: bool = True  # the safety governor after the planner (agents/nav/governor.py)


class Task(msgspec.Struct, frozen=True):
    """Everything an agent may know, answered by the world on ``srv/task/K``."""

    robot: int
    start: Pose
    goal: Point
    radius: float  # [m]
    wheel_base: float  # [m]
    max_wheel_speed: float  # [m/s]
    sonar_poses: list[Pose]  # body frame: x [m], y [m], heading [rad]
    sonar_range: float  # [m]
    dt: float  # [s] control pulse
    goal_tolerance: float  # [m]
    scenario: str
    planner: str = "vtpc"
    params: PlannerParams = PlannerParams()
    dynamics: Dynamics = "p3dx"  # "p3dx": the world limits accelerations; "kinematic": not
    max_accel: float = 0.3  # [m/s^2] |v| increasing
    max_decel: float = 0.6  # [m/s^2] |v| decreasing (braking)
    max_rot_accel: float = 1.74  # [rad/s^2]
    sonar_model: SonarModel = "cone"  # "cone": nearest echo inside the beam; "ray": one ray
    beam_width: float = 0.5236  # [rad] full cone width
    # [m] xmin, ymin, xmax, ymax: the site the robot works in, as its operator knows it (a
    # geofence, not a map: what lies inside is the sonar's to find); None: unbounded
    bounds: tuple[float, float, float, float] | None = None
    # fresh per binding, sent only here (XOR-wrapped under the fleet key if there is one);
    # empty in the answer to a holder's proof: "keep the key you have"
    binding_key: bytes = b""
    auth: bytes = b""  # the fleet key's tag over this reply (protocol/auth.py); else empty


class TaskQuery(msgspec.Struct, frozen=True, array_like=True):
    """Agent -> world, the payload of a ``srv/task/K`` query."""

    nonce: bytes  # fresh per query (protocol/auth.py NONCE_BYTES)
    proof: bytes = b""  # asking again for a binding it holds: its tag over the nonce
    auth: bytes = b""  # the fleet key's tag over world, robot, nonce and proof


class TaskRefusal(msgspec.Struct, frozen=True, array_like=True):
    """World -> agent, the error payload of a ``srv/task/K`` query it does not grant."""

    code: str  # "no_robot" | "live" | "reserved" | "held" | "unauthenticated" | "replayed" | ...
    reason: str  # one line for the agent's log
    auth: bytes = b""  # the fleet key's tag (world, robot, the query's nonce, code, reason)


class RobotState(msgspec.Struct, frozen=True, array_like=True):
    id: int
    pose: Pose
    v: float  # [m/s] linear speed applied this tick
    omega: float  # [rad/s]
    status: RobotStatus


class WorldState(msgspec.Struct, frozen=True):
    """World -> viz/tests: ground truth after each tick."""

    tick: int
    t: float  # [s]
    robots: list[RobotState]
    movers: list[Point] = []


class PlanTrace(msgspec.Struct, frozen=True):
    """Agent K -> viz: what the planner saw and decided this pulse (Nav2 DWB's idea)."""

    tick: int
    t: float  # [s]
    pose: Pose
    goal: Point
    waypoint: Point
    points: list[Point]  # every echo point, world frame
    relevant: list[bool]  # same length: inside both circles
    f_att: Point
    f_rep: Point
    f_total: Point
    perception_radius: float  # [m]
    v_right: float = 0.0
    v_left: float = 0.0
    compute_s: float = 0.0
    planner: str = "vtpc"


# --- events: a tagged union -------------------------------------------------------------


class Started(msgspec.Struct, frozen=True, tag=True):
    tick: int
    t: float
    robots: list[int]


class Reached(msgspec.Struct, frozen=True, tag=True):
    tick: int
    t: float
    robot: int


class Collided(msgspec.Struct, frozen=True, tag=True):
    tick: int
    t: float
    robot: int
    with_: str = msgspec.field(name="with", default="")


class AgentLost(msgspec.Struct, frozen=True, tag=True):
    tick: int
    t: float
    robot: int


class AgentJoined(msgspec.Struct, frozen=True, tag=True):
    tick: int
    t: float
    robot: int


class Finished(msgspec.Struct, frozen=True, tag=True):
    tick: int
    t: float
    all_reached: bool
    reason: FinishReason
    # robot id -> the world's tag under that robot's binding key: an agent ends only on a
    # Finished that carries a valid tag for one of its robots (a forged one ends nobody)
    macs: dict[int, bytes] = {}


Event = Started | Reached | Collided | AgentLost | AgentJoined | Finished


# --- codecs -------------------------------------------------------------------------------


class BadMessage(ValueError):
    """A payload that was refused; ``kind`` names the reason for per-kind counters."""

    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(f"{kind}: {detail}")
        self.kind = kind


_ENC = msgspec.msgpack.Encoder()
_DECODERS: dict[Any, msgspec.msgpack.Decoder[Any]] = {
    t: msgspec.msgpack.Decoder(t)
    for t in (Scan, Command, Task, TaskQuery, TaskRefusal, WorldState, PlanTrace, Event)
}


def encode(msg: msgspec.Struct) -> bytes:
    return _ENC.encode(msg)


def decode(data: bytes | bytearray | memoryview, typ: Any) -> Any:
    """Decode ``data`` as ``typ`` (a Struct or the ``Event`` union) or raise
    ``BadMessage(kind=...)``. Callers annotate the result (unions are not ``type[T]``)."""
    if len(data) > MAX_PAYLOAD:
        raise BadMessage("oversized", f"{len(data)} bytes > {MAX_PAYLOAD}")
    try:
        return _DECODERS[typ].decode(data)
    except msgspec.ValidationError as e:
        raise BadMessage("wrong_shape", str(e)) from None
    except msgspec.DecodeError as e:
        raise BadMessage("undecodable", str(e)) from None


def finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)
