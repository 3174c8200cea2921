"""A scan's ranges as numbers the grid and the empty-space test can use: NaN (no reading)
replaced, then clipped to the sonar's range.

Exactly ``np.minimum(np.nan_to_num(r, nan=nan), max_range)`` (±∞ go to ±the largest
float first, so +∞ ends at `max_range`), without `nan_to_num`'s Python-side checks: that
call alone cost 30 µs of a pulse, twice a pulse.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from vtpc.protocol.types import FloatArray

_LOWEST = float(np.finfo(np.float64).min)


def clipped(ranges: npt.ArrayLike, nan: float, max_range: float) -> FloatArray:
    """(S,) [m] `ranges` with NaN read as `nan` [m] and none beyond `max_range` [m]."""
    r = np.asarray(ranges, dtype=float)
    out: FloatArray = np.minimum(np.maximum(np.where(np.isnan(r), nan, r), _LOWEST), max_range)
    return out
