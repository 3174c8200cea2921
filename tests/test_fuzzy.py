"""Sugeno controller of §III (agents/fuzzy.py): Tables I-II, memberships, closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vtpc.agents.fuzzy import (
    BG,
    ME,
    RULES_U1,
    RULES_U2,
    SM,
    FuzzyController,
    FuzzyParams,
    wrap_angle,
)

VMAX = 0.5  # [m/s]
A1 = FuzzyParams().zero_angle  # 0.15 rad
A2 = FuzzyParams().critical_angle  # 0.6 rad
R_SLOW = FuzzyParams().r_slow  # 0.3 m
CTRL = FuzzyController(VMAX)


def test_defaults_are_the_documented_design() -> None:
    p = FuzzyParams()
    assert (p.r_slow, p.zero_angle, p.critical_angle) == (0.3, 0.15, 0.6)
    assert p.singletons == (0.0, 0.5, 1.0)


def test_rule_tables_are_tables_i_and_ii_as_printed() -> None:
    # Rows R = SM, BG; columns NE, NEZ, ZE, POZ, PO.
    assert RULES_U1.tolist() == [[SM, SM, SM, SM, SM], [ME, BG, BG, ME, SM]]
    assert RULES_U2.tolist() == [[SM, SM, SM, SM, SM], [SM, ME, BG, BG, ME]]
    assert not RULES_U1.flags.writeable and not RULES_U2.flags.writeable


@pytest.mark.parametrize(
    ("R", "expected"),
    [
        (0.0, (1.0, 0.0)),
        (0.15, (0.5, 0.5)),  # half of r_slow = 0.3
        (0.075, (0.75, 0.25)),  # SM = 1 - 0.075 / 0.3
        (0.3, (0.0, 1.0)),
        (100.0, (0.0, 1.0)),  # beyond the universe: held
    ],
)
def test_memberships_R(R: float, expected: tuple[float, float]) -> None:
    assert CTRL.memberships_R(R) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(
    ("dtheta", "expected"),
    [
        # (NE, NEZ, ZE, POZ, PO)
        (0.0, (0, 0, 1, 0, 0)),
        (0.075, (0, 0, 0.5, 0.5, 0)),  # half-way to a1 = 0.15
        (0.15, (0, 0, 0, 1, 0)),  # POZ peak at a1
        (0.375, (0, 0, 0, 0.5, 0.5)),  # (0.6 - 0.375) / (0.6 - 0.15) = 0.5
        (0.6, (0, 0, 0, 0, 1)),  # PO reaches 1 at a2
        (3.0, (0, 0, 0, 0, 1)),
        (-0.075, (0, 0.5, 0.5, 0, 0)),
        (-0.375, (0.5, 0.5, 0, 0, 0)),
        (-3.0, (1, 0, 0, 0, 0)),
        (2 * math.pi, (0, 0, 1, 0, 0)),  # wrapped to 0
        (0.15 - 4 * math.pi, (0, 0, 0, 1, 0)),  # wrapped to 0.15
    ],
)
def test_memberships_dtheta(dtheta: float, expected: tuple[float, ...]) -> None:
    assert CTRL.memberships_dtheta(dtheta) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(
    ("R", "dtheta", "expected"),
    [
        # R = BG, Δθ at the ZE peak: rule (BG, ZE) -> (BG, BG) = (vmax, vmax).
        (3.0, 0.0, (VMAX, VMAX)),
        # R = 0: the all-SM row -> both wheels at rest, whatever the angle.
        (0.0, 0.0, (0.0, 0.0)),
        (0.0, 2.0, (0.0, 0.0)),
        (0.0, -2.0, (0.0, 0.0)),
        # Target hard left (Δθ = +π/2 = PO of Δθ, read as column NE of e = -Δθ):
        # (BG, NE) -> (ME, SM) = (0.25, 0): right wheel faster, pivot left, towards it.
        (3.0, math.pi / 2, (0.5 * VMAX, 0.0)),
        # Hard right: column PO -> (SM, ME) = (0, 0.25), pivot right.
        (3.0, -math.pi / 2, (0.0, 0.5 * VMAX)),
        # Δθ = +a1 (POZ of Δθ = column NEZ) -> (BG, ME) = (0.5, 0.25): gentle left.
        (3.0, A1, (VMAX, 0.5 * VMAX)),
        (3.0, -A1, (0.5 * VMAX, VMAX)),
        # R = 0.15: SM = BG = 0.5 (the SM row gives 0), Δθ = 0.375: POZ = PO = 0.5 of Δθ ->
        # columns NEZ (BG, ME) and NE (ME, SM), each with weight 0.5 * 0.5 = 0.25:
        # u1 = 0.25 * 0.5 + 0.25 * 0.25 = 0.1875, u2 = 0.25 * 0.25 + 0.25 * 0 = 0.0625.
        (0.15, 0.375, (0.1875, 0.0625)),
        # R = 0.15, Δθ = 0: (BG, ZE) with weight 0.5 -> 0.5 * 0.5 = 0.25 on both wheels.
        (0.15, 0.0, (0.25, 0.25)),
    ],
)
def test_wheel_speeds_table_corners(
    R: float,
    dtheta: float,
    expected: tuple[float, float],
) -> None:
    assert CTRL.wheel_speeds(R, dtheta) == pytest.approx(expected, abs=1e-12)


def test_turns_towards_the_target_on_both_sides() -> None:
    # Under θ counter-clockwise, ω = (vR - vL) / L must have the sign of Δθ.
    for dtheta in (0.05, 0.1, 0.3, 1.0, 2.5):
        v_right, v_left = CTRL.wheel_speeds(2.0, dtheta)
        assert v_right > v_left
        v_right, v_left = CTRL.wheel_speeds(2.0, -dtheta)
        assert v_right < v_left


def test_control_from_pose_and_target() -> None:
    pose = np.array([1.0, 2.0, math.pi / 2])
    target = np.array([1.0, 5.0])
    pose_before, target_before = pose.copy(), target.copy()
    # Straight ahead, 3 m: (BG, ZE) -> (vmax, vmax).
    assert CTRL.control(pose, target) == pytest.approx((VMAX, VMAX), abs=1e-12)
    # Target at (-2, 2): θt = π, Δθ = π/2, hard left -> (ME, SM).
    assert CTRL.control(pose, (-2.0, 2.0)) == pytest.approx((0.25, 0.0), abs=1e-12)
    # On the target: R = 0 -> at rest.
    assert CTRL.control(pose, (1.0, 2.0)) == (0.0, 0.0)
    assert np.array_equal(pose, pose_before) and np.array_equal(target, target_before)


def test_scales_with_max_wheel_speed() -> None:
    ctrl = FuzzyController(1.2)
    assert ctrl.wheel_speeds(3.0, math.pi / 2) == pytest.approx((0.6, 0.0), abs=1e-12)


@pytest.mark.parametrize(
    ("R", "dtheta"), [(-0.1, 0.0), (math.nan, 0.0), (1.0, math.inf), (math.inf, 0.0)]
)
def test_rejects_bad_inputs(R: float, dtheta: float) -> None:
    with pytest.raises(ValueError, match="need finite R >= 0 and finite dtheta"):
        CTRL.wheel_speeds(R, dtheta)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"r_slow": 0.0}, "r_slow must be > 0 m"),
        ({"zero_angle": 0.7}, "need 0 < zero_angle < critical_angle"),  # >= critical_angle
        ({"critical_angle": 4.0}, "need 0 < zero_angle < critical_angle"),  # > pi
        ({"singletons": (0.0, 0.5, 1.5)}, r"singletons must be 3 fractions in \[0, 1\]"),
        ({"samples": 1}, "samples must be >= 2"),
    ],
)
def test_params_are_validated(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        FuzzyParams(**kwargs)  # type: ignore[arg-type]  # values are deliberately wrong


@pytest.mark.parametrize("vmax", [0.0, -1.0, math.nan])
def test_max_wheel_speed_is_validated(vmax: float) -> None:
    with pytest.raises(ValueError, match="max_wheel_speed must be > 0 m/s"):
        FuzzyController(vmax)


@given(R=st.floats(0.0, 1e3))
def test_memberships_R_partition_of_unity(R: float) -> None:
    mu = CTRL.memberships_R(R)
    assert mu.shape == (2,)
    assert np.all((mu >= -1e-12) & (mu <= 1 + 1e-12))
    assert mu.sum() == pytest.approx(1.0, abs=1e-12)


@given(dtheta=st.floats(-1e9, 1e9))
def test_memberships_dtheta_partition_of_unity(dtheta: float) -> None:
    mu = CTRL.memberships_dtheta(dtheta)
    assert mu.shape == (5,)
    assert np.all((mu >= -1e-12) & (mu <= 1 + 1e-12))
    assert mu.sum() == pytest.approx(1.0, abs=1e-12)


@given(
    R=st.floats(0.0, 1e6),
    dtheta=st.floats(-1e12, 1e12),
)
def test_outputs_within_wheel_limits(R: float, dtheta: float) -> None:
    v_right, v_left = CTRL.wheel_speeds(R, dtheta)
    assert 0.0 <= v_right <= VMAX and 0.0 <= v_left <= VMAX


@given(dtheta=st.floats(-100.0, 100.0))
def test_wrap_angle_range(dtheta: float) -> None:
    w = wrap_angle(dtheta)
    assert -math.pi <= w < math.pi
    assert math.cos(w) == pytest.approx(math.cos(dtheta), abs=1e-9)


# -- closed loop: the controller alone drives the robot onto the target ----------------------

WHEEL_BASE = 0.33  # [m] L, Pioneer 3-DX
DT = 0.05  # [s]
TOLERANCE = 0.01  # [m] §III: "until the difference ... falls below 0.01 m"


def _arc_step(
    pose: tuple[float, float, float], v_right: float, v_left: float
) -> tuple[float, float, float]:
    """Exact differential-drive motion for DT at constant wheel speeds (eqs. 2-4)."""
    x, y, theta = pose
    v = (v_right + v_left) / 2.0
    omega = (v_right - v_left) / WHEEL_BASE
    if abs(omega) < 1e-12:
        return x + v * DT * math.cos(theta), y + v * DT * math.sin(theta), theta
    theta_next = theta + omega * DT
    radius = v / omega
    return (
        x + radius * (math.sin(theta_next) - math.sin(theta)),
        y - radius * (math.cos(theta_next) - math.cos(theta)),
        theta_next,
    )


def _step_bound(vmax: float) -> int:
    # Worst case at vmax = 0.5: pivot through π at ω = ME / L = 0.25 / 0.33 = 0.76 rad/s
    # (4.2 s), 2 m at 0.5 m/s (4 s), then speed ∝ R / r_slow: 0.3 m -> 0.01 m at
    # vmax / r_slow = 1.67 /s takes ln(30) / 1.67 = 2.0 s; 10.2 s in all, 12 s with margin.
    # Every phase scales with 1 / vmax.
    return math.ceil(12.0 * (0.5 / vmax) / DT)


@pytest.mark.parametrize("vmax", [0.5, 1.2])
@pytest.mark.parametrize("heading_index", range(8))
@pytest.mark.parametrize("direction_index", range(8))
def test_closed_loop_reaches_every_target(
    vmax: float, heading_index: int, direction_index: int
) -> None:
    ctrl = FuzzyController(vmax)
    bearing = direction_index * math.pi / 4
    target = (2.0 * math.cos(bearing), 2.0 * math.sin(bearing))
    pose = (0.0, 0.0, heading_index * math.pi / 4)
    distances = []
    for _ in range(_step_bound(vmax)):
        R = math.hypot(target[0] - pose[0], target[1] - pose[1])
        distances.append(R)
        if R < TOLERANCE:
            break
        pose = _arc_step(pose, *ctrl.control(pose, target))
    else:
        pytest.fail(f"still {distances[-1]:.4f} m away after {len(distances)} steps")
    # No overshoot: inside r_slow the distance only ever shrinks.
    first_inside = next(i for i, d in enumerate(distances) if d < R_SLOW)
    assert np.all(np.diff(distances[first_inside:]) < 0.0)


def test_memberships_are_scikit_fuzzys_own_functions() -> None:
    """agents.fuzzy loads skfuzzy/membership/generatemf.py without the package's __init__
    (37 MB of scipy + networkx per agent); it must be the very code `import skfuzzy` exports."""
    import subprocess
    import sys

    import skfuzzy as full  # type: ignore[import-untyped]

    from vtpc.agents import fuzzy

    for name in ("trimf", "trapmf"):
        ours, theirs = getattr(fuzzy.skfuzzy, name), getattr(full, name)
        assert ours.__code__.co_filename == theirs.__code__.co_filename
        assert ours.__code__.co_code == theirs.__code__.co_code
    x = np.linspace(-4.0, 4.0, 801)
    np.testing.assert_array_equal(fuzzy.skfuzzy.trimf(x, [-1, 0, 2]), full.trimf(x, [-1, 0, 2]))
    np.testing.assert_array_equal(
        fuzzy.skfuzzy.trapmf(x, [-3, -1, 1, 3]), full.trapmf(x, [-3, -1, 1, 3])
    )
    # and an agent process really does not import scipy or networkx
    heavy = "{'scipy', 'networkx', 'skfuzzy'}"
    probe = f"import sys, vtpc.agents.node; print(sorted({heavy} & {{*sys.modules}}))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    # ... while it does load the memberships (else the probe above would hold vacuously)
    probe2 = (
        "import sys, vtpc.agents.node; f = sys.modules['vtpc.agents.fuzzy']; "
        "print(f.skfuzzy.trimf(__import__('numpy').array([0.5]), [0, 1, 2]).tolist(), "
        "sorted({'scipy', 'networkx', 'skfuzzy'} & {*sys.modules}))"
    )
    out = subprocess.run([sys.executable, "-c", probe2], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[0.5] []"
