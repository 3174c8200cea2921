"""Zero-order Sugeno fuzzy position controller (the paper's §III, Figs. 3-6, Tables I-II).

Osmic, Velagic & Tahirovic, "Mobile Robot Motion Planning Based on a Concept of Attractive
and Repulsive Forces and Variable Target and Robot Perception Circles". Two inputs: the
distance R [m] from the robot to its (intermediate) target, with the labels SM, BG (Fig. 4),
and the heading error Δθ = θt - θ [rad] (eq. 5), with NE, NEZ, ZE, POZ, PO (Fig. 5). Two
outputs: u1 = right wheel and u2 = left wheel speed [m/s], each with the singletons SM, ME,
BG (Fig. 6). Ten rules per output, Tables I-II; product t-norm, weighted-average
defuzzification. §III's behaviour: pivot in place beyond a "critical" angle error, correct
while driving below it, full speed on both wheels when the error is "zero".

Where the paper contradicts itself, and what we chose:

- Sign convention of Tables I-II. The paper fixes it: θ counter-clockwise from the X axis
  (eq. 2), ω = (vR - vL)/D with u1 = vR the right wheel (eq. 3, §II: "u1 = vR, u2 = vL"),
  and Δθ = θt - θ (eq. 5), so a target to the left (Δθ > 0, PO) must make u1 > u2. Its
  printed tables contradict that: R = BG, Δθ = PO gives u1 = SM < u2 = ME, i.e. ω < 0, a
  right turn, away from the target. The tables are kept exactly as printed (`RULES_U1`,
  `RULES_U2`) and their columns are read as labels of the error e = θ - θt = -Δθ: a target
  to the left fires the NE/NEZ columns, the right wheel runs faster and the robot turns
  left, towards it, as eqs. (3) and (5) require. `memberships_dtheta` returns the labels of
  Δθ itself (Fig. 5); the mirroring is only in how rules pick their column.

What the paper leaves unspecified, and what we chose:

- Output singletons, as fractions of the maximum wheel speed: SM = 0 (a wheel at rest, so
  the all-SM row R = SM brings the robot to rest on the target and the approach slows down
  smoothly instead of overshooting), ME = 0.5, BG = 1 (§III: "the maximum allowed
  velocities" once the angle error is about zero).
- R memberships: SM falls linearly from 1 at R = 0 to 0 at `r_slow` = 0.3 m; BG is its
  complement (SM + BG = 1). Both wheels therefore scale like R / r_slow near the target: an
  exponential approach (speed ∝ distance) that cannot overshoot with dt = 0.05 s, and full
  speed on way-points farther than r_slow (the VTPC look-ahead is 0.6 m).
- Δθ memberships: ZE is the triangle (-a1, 0, a1); NEZ = (-a2, -a1, 0) and POZ = (0, a1, a2);
  NE and PO are shoulders that reach 1 at |Δθ| ≥ a2. Adjacent labels cross linearly, so the
  five form a partition of unity over [-π, π] (Δθ is wrapped there first). a1 = 0.15 rad is
  the "zero error" threshold: small, for a stiff heading loop, so the lateral error to the
  target line decays fast (ω ≈ 0.5·vmax·Δθ / (a1·L) below a1). a2 = 0.6 rad is §III's
  "critical value": beyond it the (ME, SM) rule pivots the robot on its stopped wheel.
- Membership functions are built with scikit-fuzzy (`trimf`, `trapmf`) on a fine universe
  once, at construction, with every breakpoint in the universe; at run time they are read
  back by linear interpolation on those tables (skfuzzy's `control` API costs milliseconds
  a call). Beyond the R universe the tables hold their last value (SM = 0, BG = 1).
  We load scikit-fuzzy's own membership module (`skfuzzy/membership/generatemf.py`, which
  needs only numpy) from the installed package without running the package's `__init__`,
  which imports every skfuzzy subpackage and with them scipy and networkx: 37 MB of RSS
  and 0.7 s of start-up in every agent process, for two functions. tests/test_fuzzy.py
  checks they are the very functions `import skfuzzy` exports.

- Target behind the robot. Δθ near ±π flips sign from one pulse to the next (a way-point
  pushed straight back by repulsion), and the tables then alternate the left and the right
  pivot, each of which carries the robot's centre forward. `control` (not the stateless
  `wheel_speeds`) therefore latches the turn direction while |Δθ| > π/2 and releases it
  once the target is in front again. Both sides are saturated NE/PO there, so the latch
  changes which pivot, never how strong.

Not done here: no obstacle avoidance (that is the VTPC planner's job), no acceleration
limits (the world's kinematics clips wheel speeds), no stopping rule (the caller decides when
the 0.01 m goal tolerance is met).
"""

from __future__ import annotations

import bisect
import importlib.util
import math
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np
import numpy.typing as npt


def _skfuzzy_membership() -> ModuleType:
    """scikit-fuzzy's ``membership/generatemf.py`` as a module, without importing the
    ``skfuzzy`` package (see the module docstring)."""
    spec = importlib.util.find_spec("skfuzzy")  # locates the package, does not run it
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("scikit-fuzzy is not installed (pip install scikit-fuzzy)")
    path = Path(next(iter(spec.submodule_search_locations))) / "membership" / "generatemf.py"
    mod_spec = importlib.util.spec_from_file_location("_vtpc_skfuzzy_generatemf", path)
    if mod_spec is None or mod_spec.loader is None:
        raise ImportError(f"cannot load scikit-fuzzy's membership functions from {path}")
    module = importlib.util.module_from_spec(mod_spec)
    mod_spec.loader.exec_module(module)
    return module


skfuzzy = _skfuzzy_membership()  # trimf, trapmf: scikit-fuzzy's own code

LATCH_ANGLE = math.pi / 2  # [rad] beyond it `control` keeps its turn direction

# Output labels (Fig. 6) and their indices in the rule tables.
SM, ME, BG = 0, 1, 2
OUTPUT_LABELS = ("SM", "ME", "BG")
R_LABELS = ("SM", "BG")
DTHETA_LABELS = ("NE", "NEZ", "ZE", "POZ", "PO")

# Tables I (u1, right wheel) and II (u2, left wheel), exactly as printed.
# Rows: R = SM, BG. Columns: NE, NEZ, ZE, POZ, PO. Entries index OUTPUT_LABELS.
RULES_U1 = np.array([[SM, SM, SM, SM, SM], [ME, BG, BG, ME, SM]], dtype=np.intp)
RULES_U2 = np.array([[SM, SM, SM, SM, SM], [SM, ME, BG, BG, ME]], dtype=np.intp)
RULES_U1.flags.writeable = False
RULES_U2.flags.writeable = False

_TWO_PI = 2.0 * math.pi


def wrap_angle(angle: float) -> float:
    """`angle` [rad] wrapped to [-π, π)."""
    return (angle + math.pi) % _TWO_PI - math.pi


@dataclass(frozen=True)
class FuzzyParams:
    """Breakpoints and singletons the paper does not give (see the module docstring)."""

    r_slow: float = 0.3  # [m] R where SM reaches 0 and BG reaches 1
    zero_angle: float = 0.15  # [rad] a1: ZE peak half-width, NEZ/POZ peaks
    critical_angle: float = 0.6  # [rad] a2: NE/PO reach 1 (pivot on the stopped wheel)
    singletons: tuple[float, float, float] = (0.0, 0.5, 1.0)  # [fraction of vmax] SM, ME, BG
    samples: int = 1441  # [-] grid points per universe (the breakpoints are added to it)

    def __post_init__(self) -> None:
        if not self.r_slow > 0.0:
            raise ValueError(f"r_slow must be > 0 m, got {self.r_slow}")
        if not 0.0 < self.zero_angle < self.critical_angle <= math.pi:
            raise ValueError(
                "need 0 < zero_angle < critical_angle <= pi rad, got "
                f"{self.zero_angle}, {self.critical_angle}"
            )
        if len(self.singletons) != 3 or not all(0.0 <= s <= 1.0 for s in self.singletons):
            raise ValueError(f"singletons must be 3 fractions in [0, 1], got {self.singletons}")
        if self.samples < 2:
            raise ValueError(f"samples must be >= 2, got {self.samples}")


def _universe(lo: float, hi: float, breakpoints: list[float], samples: int) -> np.ndarray:
    """Sorted grid over [lo, hi] that contains every breakpoint exactly."""
    return np.union1d(np.linspace(lo, hi, samples), np.asarray(breakpoints, dtype=float))


class _Sampled:
    """Membership functions sampled on one grid, read back by linear interpolation.

    The functions are piecewise linear with every kink on the grid, so the read-back is
    exact (to rounding); outside the grid the end values are held.
    """

    def __init__(self, grid: np.ndarray, columns: list[np.ndarray]) -> None:
        table = np.stack(columns, axis=1)  # (N, M): one column per label
        self._grid: list[float] = grid.tolist()  # bisect on a list beats numpy on a scalar
        self._table = table
        self._step = np.diff(table, axis=0)  # (N-1, M) increments per cell

    def __call__(self, x: float) -> npt.NDArray[np.float64]:
        grid = self._grid
        lo = min(max(bisect.bisect_right(grid, x) - 1, 0), len(grid) - 2)
        frac = min(max((x - grid[lo]) / (grid[lo + 1] - grid[lo]), 0.0), 1.0)
        result: npt.NDArray[np.float64] = self._table[lo] + frac * self._step[lo]
        return result


class FuzzyController:
    """Sugeno controller: (R [m], Δθ [rad]) -> (v_right, v_left) [m/s], Tables I-II."""

    def __init__(self, max_wheel_speed: float, params: FuzzyParams = FuzzyParams()) -> None:
        if not (math.isfinite(max_wheel_speed) and max_wheel_speed > 0.0):
            raise ValueError(f"max_wheel_speed must be > 0 m/s, got {max_wheel_speed}")
        self.max_wheel_speed = float(max_wheel_speed)  # [m/s]
        self.params = params
        self._turn = 0  # latched pivot direction (+1 left, -1 right, 0 none), see `control`
        r1, a1, a2, pi = params.r_slow, params.zero_angle, params.critical_angle, math.pi

        # R [m] (Fig. 4): SM falls over [0, r_slow], BG rises over it and then stays at 1.
        r_grid = _universe(0.0, 2.0 * r1, [0.0, r1], params.samples)
        r_top = float(r_grid[-1])
        self._mu_r = _Sampled(
            r_grid,
            [
                skfuzzy.trimf(r_grid, [0.0, 0.0, r1]),  # SM
                skfuzzy.trapmf(r_grid, [0.0, r1, r_top, r_top]),  # BG
            ],
        )
        # Δθ [rad] (Fig. 5): shoulders NE, PO beyond ±a2; triangles NEZ, ZE, POZ.
        d_grid = _universe(-pi, pi, [-pi, -a2, -a1, 0.0, a1, a2, pi], params.samples)
        self._mu_d = _Sampled(
            d_grid,
            [
                skfuzzy.trapmf(d_grid, [-pi, -pi, -a2, -a1]),  # NE
                skfuzzy.trimf(d_grid, [-a2, -a1, 0.0]),  # NEZ
                skfuzzy.trimf(d_grid, [-a1, 0.0, a1]),  # ZE
                skfuzzy.trimf(d_grid, [0.0, a1, a2]),  # POZ
                skfuzzy.trapmf(d_grid, [a1, a2, pi, pi]),  # PO
            ],
        )

        # Rule consequents [m/s]. The tables' columns are labels of e = θ - θt = -Δθ (module
        # docstring), so column j of a table fires with μ_Δθ of label 4 - j: mirror them.
        # Row k of this (3, 10) matrix times the flattened (2, 5) rule weights gives the
        # weighted-average numerators of u1, u2 and (row of ones) the denominator.
        speeds = np.asarray(params.singletons, dtype=float) * self.max_wheel_speed
        self._consequents = np.stack(
            [
                speeds[RULES_U1][:, ::-1].ravel(),
                speeds[RULES_U2][:, ::-1].ravel(),
                np.ones(RULES_U1.size),
            ]
        )

    def memberships_R(self, R: float) -> npt.NDArray[np.float64]:
        """(2,) degrees of (SM, BG) for the distance `R` [m] >= 0 (Fig. 4)."""
        return self._mu_r(R)

    def memberships_dtheta(self, dtheta: float) -> npt.NDArray[np.float64]:
        """(5,) degrees of (NE, NEZ, ZE, POZ, PO) for Δθ = `dtheta` [rad], wrapped first
        (Fig. 5)."""
        return self._mu_d(wrap_angle(dtheta))

    def wheel_speeds(self, R: float, dtheta: float) -> tuple[float, float]:
        """(v_right, v_left) [m/s] in [0, max_wheel_speed] for distance `R` [m] >= 0 and
        heading error `dtheta` = θt - θ [rad] (any value; wrapped to [-π, π))."""
        if not (math.isfinite(R) and math.isfinite(dtheta)) or R < 0.0:
            raise ValueError(f"need finite R >= 0 and finite dtheta, got R={R}, dtheta={dtheta}")
        # Product t-norm: rule (i, j) fires with μ_R[i] · μ_Δθ[j], (2, 5).
        weights = self.memberships_R(R)[:, None] * self.memberships_dtheta(dtheta)
        # total = ΣμR · ΣμΔθ = 1 (two partitions of unity), never 0.
        u1, u2, total = (self._consequents @ weights.ravel()).tolist()
        vmax = self.max_wheel_speed
        # A convex combination of singletons in [0, vmax]; the clamp only absorbs rounding.
        return min(max(u1 / total, 0.0), vmax), min(max(u2 / total, 0.0), vmax)

    def control(self, pose: npt.ArrayLike, target: npt.ArrayLike) -> tuple[float, float]:
        """(v_right, v_left) [m/s] driving `pose` (3,) x y θ [m, m, rad] to `target` (2,) [m]."""
        x, y, theta = np.asarray(pose, dtype=float).reshape(3).tolist()
        tx, ty = np.asarray(target, dtype=float).reshape(2).tolist()
        dx, dy = tx - x, ty - y
        R = math.hypot(dx, dy)
        dtheta = wrap_angle(math.atan2(dy, dx) - theta) if R > 0.0 else 0.0
        # Turn-direction latch: with the target behind (|Δθ| > LATCH_ANGLE) keep pivoting
        # the way we started, or Δθ flipping between +π and -π would alternate the pivots.
        if abs(dtheta) > LATCH_ANGLE:
            if self._turn == 0:
                self._turn = 1 if dtheta >= 0.0 else -1
            dtheta = self._turn * abs(dtheta)
        else:
            self._turn = 0
        return self.wheel_speeds(R, dtheta)
