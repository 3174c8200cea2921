"""Differential-drive kinematics of the paper's eq. (2)-(4), vectorised over robots.

Model: each robot is a unicycle driven by two wheels on a common axle of separation L;
the body velocities are v = (vR + vL) / 2 and omega = (vR - vL) / L (DESIGN.md; the paper's
eq. (3) writes the second row with 1/(2D), which only matches if D is the half separation).
Wheel speeds are held constant over a step, so the pose moves along an exact circular arc
(a straight line when omega = 0): there is no Euler integration error, and two half steps
equal one full step.

Acceleration limits (``limit_acceleration``, not in the paper, whose model is pure
kinematics): the body velocities v and omega may change by at most the P3-DX's accelerations
per step, as MobileSim models the robot (MobileSim/AMRISim ``PioneerRobotModels.world.inc``,
``define pioneer position``: ``accel [0.3 0 1.74]``, ``decel [0.6 0 1.74]``, i.e. 0.3 m/s²
while |v| grows, 0.6 m/s² while it shrinks, 1.74 rad/s² either way). The velocity reached at
the end of a step is held over the whole step, as the wheel speeds are: against the
firmware's ramp, that leads by half a step's change (at dt = 0.05 s: 7.5 mm/s accelerating,
15 mm/s braking, 0.044 rad/s turning).

Not modelled: wheel slip, motor dynamics, odometry noise, wheel-speed saturation (the
caller clips to `max_wheel_speed`), and the offset d between the axle centre and the centre
of mass (eq. (1)): the pose is the axle centre, point A of the paper's Fig. 1.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from vtpc.protocol.types import FloatArray


def wrap_angle(theta: ArrayLike) -> FloatArray:
    """Wrap angles [rad] to [-pi, pi).

    theta: any shape, float. Returns a new float array of the same shape.
    """
    t = np.asarray(theta, dtype=np.float64)
    wrapped = np.mod(t + np.pi, 2.0 * np.pi) - np.pi
    # np.mod of a tiny negative number rounds up to exactly 2*pi, which would give +pi.
    return np.where(wrapped >= np.pi, wrapped - 2.0 * np.pi, wrapped)


def wheel_to_body(
    v_right: ArrayLike, v_left: ArrayLike, wheel_base: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Wheel speeds to body velocities, eq. (3): v = (vR + vL) / 2, omega = (vR - vL) / L.

    v_right, v_left: (N,) or float [m/s]; wheel_base: (N,) or float [m], > 0.
    Returns (v (N,) [m/s], omega (N,) [rad/s]) broadcast to a common shape (0-d for floats).
    """
    vr = np.asarray(v_right, dtype=np.float64)
    vl = np.asarray(v_left, dtype=np.float64)
    base = np.asarray(wheel_base, dtype=np.float64)
    return 0.5 * (vr + vl), (vr - vl) / base


_EPS = float(np.finfo(np.float64).eps)


def sinc(x: FloatArray) -> FloatArray:
    """``np.sinc`` of a float array, the same operations (so the same bits) without its
    Python overhead: sin(pi x) / (pi x), with pi x = 0 replaced by the machine epsilon."""
    y = np.pi * x
    y = np.where(y, y, _EPS)
    result: FloatArray = np.sin(y) / y
    return result


def step(
    poses: ArrayLike,
    v_right: ArrayLike,
    v_left: ArrayLike,
    wheel_base: ArrayLike,
    dt: float,
) -> FloatArray:
    """Advance every robot by one time step of constant wheel speeds, integrating eq. (4) exactly.

    poses: (N, 3) float [x m, y m, theta rad]; v_right, v_left: (N,) or float [m/s];
    wheel_base: (N,) or float [m], > 0; dt: [s], >= 0.
    Returns new poses (N, 3) with theta wrapped to [-pi, pi); the inputs are not modified.

    The arc is written as its chord: the robot moves 2 R sin(dtheta/2) = v dt sinc(dtheta/2)
    along the mean heading theta + dtheta/2. This is exact for every omega and needs no
    special case (and no division by omega) in the straight-line limit.
    """
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"poses must have shape (N, 3), got {p.shape}")
    v, omega = wheel_to_body(v_right, v_left, wheel_base)
    dtheta = omega * dt
    # np.sinc(x) = sin(pi x) / (pi x), so np.sinc(dtheta / (2 pi)) = sin(dtheta/2) / (dtheta/2).
    chord = v * dt * sinc(dtheta / (2.0 * np.pi))
    heading = p[:, 2] + 0.5 * dtheta
    out = np.empty_like(p)
    out[:, 0] = p[:, 0] + chord * np.cos(heading)
    out[:, 1] = p[:, 1] + chord * np.sin(heading)
    out[:, 2] = wrap_angle(p[:, 2] + dtheta)
    return out


def limit_acceleration(
    v: ArrayLike,
    omega: ArrayLike,
    v_cmd: ArrayLike,
    omega_cmd: ArrayLike,
    dt: float,
    max_accel: ArrayLike,
    max_decel: ArrayLike,
    max_rot_accel: ArrayLike,
) -> tuple[FloatArray, FloatArray]:
    """Body velocities after one step toward the commanded ones under acceleration limits.

    v, v_cmd: (N,) [m/s] the last applied and the commanded linear velocity; omega,
    omega_cmd: (N,) [rad/s] the same for the rotation; dt: [s], >= 0; max_accel: (N,) or
    float [m/s²] while |v| grows; max_decel: [m/s²] while |v| shrinks; max_rot_accel:
    [rad/s²] either way; each > 0. Returns (v (N,), omega (N,)), each within its limit of
    the last one. Braking through zero brakes at max_decel until v = 0 and speeds up at
    max_accel for the rest of the step. The inputs are not modified.
    """
    v0 = np.asarray(v, dtype=np.float64)
    vc = np.asarray(v_cmd, dtype=np.float64)
    acc = np.asarray(max_accel, dtype=np.float64)
    dec = np.asarray(max_decel, dtype=np.float64)
    speed = np.abs(v0)
    sign = np.sign(v0)
    braking = sign * (vc - v0) < 0.0  # the command lies toward zero (or beyond) from v
    # braking: the lowest signed speed reachable in dt (negative once it crosses zero)
    left = speed - dec * dt
    reach = np.where(left >= 0.0, left, -acc * (dt - speed / dec))
    v_brake = sign * np.maximum(sign * vc, reach)
    v_new = np.where(braking, v_brake, _toward(v0, vc, acc * dt))
    rot = np.asarray(max_rot_accel, dtype=np.float64) * dt
    w_new = _toward(
        np.asarray(omega, dtype=np.float64), np.asarray(omega_cmd, dtype=np.float64), rot
    )
    return v_new, w_new


def _toward(x: FloatArray, target: FloatArray, step: FloatArray) -> FloatArray:
    """x moved toward target by at most step (>= 0), landing on it exactly when in reach."""
    delta = target - x
    moved: FloatArray = np.where(np.abs(delta) <= step, target, x + np.sign(delta) * step)
    return moved


def body_to_wheel(
    v: ArrayLike, omega: ArrayLike, wheel_base: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Body velocities to wheel speeds, eq. (3) inverted: vR = v + omega L / 2, vL = v -
    omega L / 2. v: (N,) [m/s]; omega: (N,) [rad/s]; wheel_base: (N,) or float [m]."""
    half = 0.5 * np.asarray(omega, dtype=np.float64) * np.asarray(wheel_base, dtype=np.float64)
    v_a = np.asarray(v, dtype=np.float64)
    return v_a + half, v_a - half
