"""The QoS of every key vtpc publishes on (DESIGN.md, "Zenoh keys", column QoS), one named
profile per key beside its builder in ``keys.py``; publishers are declared with
``session.declare_publisher(keys.scan(world, k), **qos.SCAN)``.

Why these:

- ``SCAN`` / ``CMD``: the control loop. Highest priority and express (sent at once, never
  batched); DROP, because a late scan or command is worth nothing: lockstep re-sends a scan
  whose command has not come back, realtime uses the next one. (The REAL_TIME queue is sized
  for the lockstep burst in ``zenoh_cfg.TX_QUEUE``.)
- ``TRACE``: planner internals for the viewer, lowest data priority, dropped under load.
- ``STATE``: the ground truth each tick, for the viewer and tests; DROP, the next one follows.
- ``EVENTS``: rare and each one matters (``Finished`` ends the agents): above the data,
  reliable, and BLOCK rather than drop.

Keys of a profile are the keyword arguments of ``Session.declare_publisher``; a key left out
is Zenoh's default.
"""

from __future__ import annotations

from typing import Final, TypedDict

import zenoh


class Qos(TypedDict, total=False):
    """Keyword arguments of ``zenoh.Session.declare_publisher``, type-checked at the call."""

    priority: zenoh.Priority
    congestion_control: zenoh.CongestionControl
    express: bool
    reliability: zenoh.Reliability


_CONTROL: Final[Qos] = {
    "priority": zenoh.Priority.REAL_TIME,
    "congestion_control": zenoh.CongestionControl.DROP,
    "express": True,
}
SCAN: Final[Qos] = _CONTROL  # world -> agent K, keys.scan
CMD: Final[Qos] = _CONTROL  # agent K -> world, keys.cmd
TRACE: Final[Qos] = {  # agent K -> viz, keys.trace
    "priority": zenoh.Priority.DATA_LOW,
    "congestion_control": zenoh.CongestionControl.DROP,
}
STATE: Final[Qos] = {  # world -> viz/tests, keys.state
    "priority": zenoh.Priority.DATA,
    "congestion_control": zenoh.CongestionControl.DROP,
}
EVENTS: Final[Qos] = {  # world -> all, keys.events
    "priority": zenoh.Priority.INTERACTIVE_HIGH,
    "congestion_control": zenoh.CongestionControl.BLOCK,
    "reliability": zenoh.Reliability.RELIABLE,
}
