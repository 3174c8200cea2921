"""Broad phase: which boxes can overlap, so the exact tests run on few pairs.

``BoxGrid`` / ``BoxLayer`` / ``BoxQuery``: a uniform grid, boxes registered in every cell they
touch, and queries that report each overlapping (query, box) pair exactly once (the generic
``shapes.point_in_polygons``, ``sonar.cast`` and the clearance search's later rounds use it).

``BlockGrid`` (world/blocks.py) is the same grid with one lookup per query: the path the
world takes every tick.

Every grid maps a point to its cell monotonically (clamped at the border), so two boxes
that overlap share a cell: nothing is missed, the exact arithmetic is the caller's.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vtpc.protocol.types import FloatArray, IntArray

CULL_MIN_WORK = 1 << 14  # queries x shapes below which brute force is faster (measured)
CULL_MIN_QUERIES = 8  # fewer queries than this: building a grid costs more than it saves
_GRID_MAX_CELLS = 1 << 18  # a grid over a larger extent gets coarser cells
_PAIR_BATCH = 1 << 14  # candidate pairs per batch: temporaries stay in cache
DENSE_RANGE = 16  # cell ranges up to this many cells are expanded as a dense block
_MODERATE = 1e100  # [m] beyond this squares could overflow: brute force (same results anyway)
# Box slack [m]: boxes are grown by SLACK_ABS + SLACK_REL * |largest coordinate| so that float
# rounding in the exact tests can never reach outside them.
SLACK_ABS = 1e-6
SLACK_REL = 1e-12


class BoxGrid:
    """A uniform grid frame for broad-phase culling: cells of side ``cell`` [m] from
    ``origin`` (2,) [m], ``shape`` (2,) cells. Points and boxes outside are clamped to the
    border cells, which keeps every overlapping pair (clamping is monotone) at some cost.
    Boxes are registered in layers (``layer``); ``query`` bins query boxes once for any
    number of layers. It finds boxes, not shapes: the exact test is the caller's."""

    def __init__(self, lo: ArrayLike, hi: ArrayLike, cell: float) -> None:
        """A frame over the extent of boxes lo, hi (B, 2) [m] (or the unit square if B = 0)."""
        lo_a = np.asarray(lo, dtype=np.float64).reshape(-1, 2)
        hi_a = np.asarray(hi, dtype=np.float64).reshape(-1, 2)
        self.origin = lo_a.min(axis=0) if lo_a.size else np.zeros(2)
        top = hi_a.max(axis=0) if hi_a.size else np.ones(2)
        span = np.maximum(top - self.origin, 0.0)
        sx, sy = float(span[0]), float(span[1])
        # no finer than _GRID_MAX_CELLS cells: (sx / cell + 1) (sy / cell + 1) <= max
        floor = max(math.sqrt(sx * sy / _GRID_MAX_CELLS), max(sx, sy) / _GRID_MAX_CELLS, 1e-9)
        cell = max(float(cell), floor)
        while (sx / cell + 1.0) * (sy / cell + 1.0) > _GRID_MAX_CELLS:
            cell *= 1.5
        self.cell = cell
        self.shape = (np.floor(span / cell) + 1).astype(np.intp)
        self._last = (self.shape - 1).astype(np.float64)

    def cells(self, points: FloatArray) -> IntArray:
        """Cell (N, 2) [ix, iy] of each point (N, 2) [m], clamped to the grid."""
        rel = np.minimum(np.maximum((points - self.origin) / self.cell, 0.0), self._last)
        cells: IntArray = rel.astype(np.intp)
        return cells

    def layer(self, lo: FloatArray, hi: FloatArray) -> BoxLayer:
        """Register boxes lo, hi (S, 2) [m] (finite, lo <= hi) in every cell they touch."""
        box, cell, flag = _cell_ranges(self.cells(lo), self.cells(hi), int(self.shape[0]))
        order = np.argsort(cell, kind="stable")
        count = np.bincount(cell, minlength=int(self.shape[0] * self.shape[1]))
        return BoxLayer(lo, hi, box[order], flag[order], count, np.cumsum(count) - count)

    def query(self, lo: FloatArray, hi: FloatArray) -> BoxQuery:
        """Bin query boxes lo, hi (Q, 2) [m] (finite, lo <= hi)."""
        owner, cell, flag = _cell_ranges(self.cells(lo), self.cells(hi), int(self.shape[0]))
        return BoxQuery(
            lo[:, 0].copy(), lo[:, 1].copy(), hi[:, 0].copy(), hi[:, 1].copy(), owner, cell, flag
        )


@dataclass(frozen=True)
class BoxQuery:
    lo_x: FloatArray  # (Q,) [m] query boxes, one array per coordinate (fast gathers)
    lo_y: FloatArray
    hi_x: FloatArray
    hi_y: FloatArray
    owner: IntArray  # (E,) query of each registration, non-decreasing
    cell: IntArray  # (E,) its cell id
    flag: NDArray[np.uint8]  # (E,) bit 0: first column of the query's range, bit 1: first row


class BoxLayer:
    """Boxes registered in every cell they touch, grouped by cell (CSR)."""

    def __init__(
        self,
        lo: FloatArray,
        hi: FloatArray,
        box: IntArray,
        flag: NDArray[np.uint8],
        count: IntArray,
        start: IntArray,
    ) -> None:
        self.lo_x, self.lo_y = lo[:, 0].copy(), lo[:, 1].copy()
        self.hi_x, self.hi_y = hi[:, 0].copy(), hi[:, 1].copy()
        self._box, self._flag, self._count, self._start = box, flag, count, start

    def __len__(self) -> int:
        return self.lo_x.size

    def pairs(self, q: BoxQuery, exact: bool = True) -> Iterator[tuple[IntArray, IntArray]]:
        """Batches of (query index (K,), box index (K,)), non-decreasing in the query index.

        Every pair of overlapping boxes comes exactly once: a pair is reported only in the
        lowest cell of the intersection of the two cell ranges (where the query's or the
        box's first column meets the query's or the box's first row). With ``exact`` False,
        pairs whose boxes only share a cell come too.
        """
        if self._box.size == 0 or q.cell.size == 0:
            return
        cnt = self._count[q.cell]
        busy = np.flatnonzero(cnt)
        if busy.size == 0:
            return
        cnt = cnt[busy]
        owner, flag = q.owner[busy], q.flag[busy]
        cum = np.cumsum(cnt)
        # per entry: position of its first pair in the layer minus its first pair overall
        offset = self._start[q.cell[busy]] - (cum - cnt)
        cuts = np.searchsorted(cum, np.arange(_PAIR_BATCH, int(cum[-1]), _PAIR_BATCH))
        edges = [0, *np.unique(cuts).tolist(), cnt.size]
        for e0, e1 in itertools.pairwise(edges):
            if e1 <= e0:
                continue
            n = cnt[e0:e1]
            base = int(cum[e0] - n[0])
            qi = np.repeat(owner[e0:e1], n)
            pos = np.arange(base, base + qi.size) + np.repeat(offset[e0:e1], n)
            si = self._box.take(pos)
            keep = (np.repeat(flag[e0:e1], n) | self._flag.take(pos)) == 3
            if exact:
                keep &= q.lo_x.take(qi) <= self.hi_x.take(si)
                keep &= self.lo_x.take(si) <= q.hi_x.take(qi)
                keep &= q.lo_y.take(qi) <= self.hi_y.take(si)
                keep &= self.lo_y.take(si) <= q.hi_y.take(qi)
            idx = np.flatnonzero(keep)
            yield qi.take(idx), si.take(idx)


def _cell_ranges(
    c0: IntArray, c1: IntArray, nx: int
) -> tuple[IntArray, IntArray, NDArray[np.uint8]]:
    """Every cell of each cell range [c0, c1] (n, 2): (range index (E,), cell id (E,), flags
    (E,): bit 0 = the range's first column, bit 1 = its first row), by range index."""
    w = c1 - c0 + 1
    if w.size == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0, np.uint8)
    wx_max, wy_max = int(w[:, 0].max()), int(w[:, 1].max())
    if wx_max * wy_max <= DENSE_RANGE:
        # small ranges (rays, discs): a dense (n, wx_max * wy_max) block, then the valid ones
        ky, kx = np.divmod(np.arange(wx_max * wy_max), wx_max)
        valid = (kx < w[:, 0:1]) & (ky < w[:, 1:2])
        flat = np.flatnonzero(valid)
        owner, k = np.divmod(flat, wx_max * wy_max)
        kx, ky = kx.take(k), ky.take(k)
    else:
        cnt = w[:, 0] * w[:, 1]
        owner = np.repeat(np.arange(c0.shape[0]), cnt)
        k = np.arange(owner.size) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        ky, kx = np.divmod(k, w[:, 0].take(owner))
    cells = (c0[:, 1].take(owner) + ky) * nx + c0[:, 0].take(owner) + kx
    flags = (kx == 0).view(np.uint8) | ((ky == 0).view(np.uint8) << 1)
    return owner, cells, flags


def group_boxes(
    lo: FloatArray, hi: FloatArray, size: int = 4, extent: float = 1.5
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Consecutive boxes lo, hi (S, 2) [m] merged into groups of up to ``size`` whose union
    spans at most ``extent`` [m] along each axis (a rectangle's four edges become one box):
    (members (G, size), -1 padded; union lo (G, 2); union hi (G, 2)). A pair with a group is
    a pair with each member, so the broad phase handles a quarter of the boxes."""
    rows: list[list[int]] = []
    x0 = y0 = x1 = y1 = 0.0
    for i, (a, b, c, d) in enumerate(np.concatenate([lo, hi], axis=1).tolist()):
        if rows and len(rows[-1]) < size:
            u0, v0, u1, v1 = min(x0, a), min(y0, b), max(x1, c), max(y1, d)
            if u1 - u0 <= extent and v1 - v0 <= extent:
                rows[-1].append(i)
                x0, y0, x1, y1 = u0, v0, u1, v1
                continue
        rows.append([i])
        x0, y0, x1, y1 = a, b, c, d
    members = np.full((len(rows), size), -1, dtype=np.intp)
    for g, row in enumerate(rows):
        members[g, : len(row)] = row
    safe = np.where(members >= 0, members, members[:, :1])  # pad with the first member
    return members, lo[safe].min(axis=1), hi[safe].max(axis=1)


def use_culling(
    culling: bool | None, queries: int, shapes: int, *arrays: ArrayLike, cached: bool = True
) -> bool:
    """Whether to take the culled path: asked for (or, if None, worth it for ``queries`` x
    ``shapes`` pairs, and, when the grid is not ``cached`` but built for this call, enough
    queries to pay for it) and every input finite and moderate (else brute force, whose
    results the culled path would only reproduce)."""
    if culling is False:
        return False
    if culling is None and (
        queries * shapes < CULL_MIN_WORK or (not cached and queries < CULL_MIN_QUERIES)
    ):
        return False
    return all(moderate(a) for a in arrays)


def moderate(a: ArrayLike) -> bool:
    """Every value finite and of magnitude below _MODERATE (a NaN max fails the test)."""
    x = np.asarray(a, dtype=np.float64)
    return x.size == 0 or bool(np.maximum.reduce(np.abs(x), axis=None) < _MODERATE)


def radii_of(radii: ArrayLike, n: int) -> FloatArray:
    """Radii (n,) [m] as floats, a scalar broadcast (``np.broadcast_to`` only when needed:
    it costs more than the rest of a small call)."""
    r = np.asarray(radii, dtype=np.float64)
    return r if r.shape == (n,) else np.broadcast_to(r, (n,))


def slack(*arrays: ArrayLike) -> float:
    """[m] Box growth that float rounding in the exact tests cannot exceed (see SLACK_*)."""
    scale = max(
        (float(np.maximum.reduce(np.abs(a), axis=None)) for a in arrays if np.size(a)),
        default=0.0,
    )
    return SLACK_ABS + SLACK_REL * scale


def fold(a: FloatArray, op: np.ufunc) -> FloatArray:
    """``op`` (np.minimum / np.maximum) over axis 1 of a (N, G, 2), as log2(G) elementwise
    calls: numpy's reductions over a short middle axis pay a loop setup per row."""
    while a.shape[1] > 1:
        h = a.shape[1] // 2
        folded = op(a[:, :h], a[:, h : 2 * h])
        a = folded if a.shape[1] % 2 == 0 else np.concatenate([folded, a[:, 2 * h :]], axis=1)
    result: FloatArray = a[:, 0]
    return result


def expand_groups(
    qi_group: np.ndarray, gi: np.ndarray, members: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Broad-phase (query, group) pairs -> (query, segment) pairs. qi_group, gi: (K,) int;
    members: (G, per_group) segment indices of each group, -1 = padding."""
    mem = members.take(gi, axis=0).ravel()  # (K * per_group,) the groups' segments
    flat = np.flatnonzero(mem >= 0)
    return qi_group.take(flat // members.shape[1]), mem.take(flat)
