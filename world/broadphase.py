"""Broad phase: which boxes can overlap, so the exact tests run on few pairs.

``BoxGrid`` / ``BoxLayer`` / ``BoxQuery``: a uniform grid, boxes registered in every cell they
touch, and queries that report each overlapping (query, box) pair exactly once (the generic
``shapes.point_in_polygons``, ``sonar.cast`` and the clearance search's later rounds use it).

``BlockGrid`` / ``Blocks``: the same grid, but a box is registered in every *block* (span x
span cells, named by its lowest cell) that meets it, so a query box no wider than span - 1
cells finds every box it can overlap by one lookup, the block of its lowest cell. Queries
get a superset of their overlapping boxes (the caller's exact test drops the rest, and an
extra candidate never changes a minimum), with few numpy calls whatever the number of
queries: the path the world takes every tick (``sonar.scan`` and ``shapes.clearance``).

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
_DENSE_RANGE = 16  # cell ranges up to this many cells are expanded as a dense block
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
    if wx_max * wy_max <= _DENSE_RANGE:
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


# --- blocks: one lookup per query ------------------------------------------------------------
# Boxes come as (4, N) rows lo_x, lo_y, hi_x, hi_y: numpy broadcasts an (N, 4) array against a
# (4,) one as N loops of 4 elements, several times slower than 4 loops of N. These run every
# tick on small arrays, so they call ufuncs and methods directly (numpy's Python wrappers,
# np.stack, np.flatnonzero, np.full, cost more than the work).


class BlockGrid(BoxGrid):
    """A ``BoxGrid`` whose *blocks* are ``span`` x ``span`` cells, each named by its lowest
    cell (block id = iy * nx + ix). ``register`` puts a box in every block that meets it;
    a query box whose cell range is at most ``span`` cells wide (``blocks`` says which are)
    meets only boxes registered in its own block: if it overlaps a box at a point p, the
    cell of p lies in both cell ranges (the cell map is monotone), so in the block of the
    query's lowest cell, where the box is registered."""

    def __init__(self, lo: ArrayLike, hi: ArrayLike, cell: float, span: int) -> None:
        super().__init__(lo, hi, cell)
        self.span = int(span)
        self.nx = int(self.shape[0])
        self.n_blocks = int(self.shape[0] * self.shape[1])
        self._origin4 = np.tile(self.origin, 2)[:, None]  # (4, 1)
        self._last4 = np.tile(self._last, 2)[:, None]
        self._inv = 1.0 / self.cell
        self.disc_memo: tuple[bytes, Blocks, FloatArray] | None = None  # see disc_blocks

    def box_cells(self, box: FloatArray) -> IntArray:
        """Cells (4, N) ix0 iy0 ix1 iy1 of boxes (4, N) [m], clamped to the grid."""
        rel = np.subtract(box, self._origin4)
        rel *= self._inv
        np.maximum(rel, 0.0, out=rel)
        np.minimum(rel, self._last4, out=rel)
        cells: IntArray = rel.astype(np.intp)
        return cells

    def blocks(self, box: FloatArray) -> tuple[IntArray, NDArray[np.bool_] | None]:
        """Block id (Q,) of query boxes (4, Q) (finite, lo <= hi), and None if every box
        fits in its block, else which do (Q,) bool."""
        c = self.box_cells(box)
        block: IntArray = c[1] * self.nx
        block += c[0]
        wide = c[2:] - c[:2]  # (2, Q) cells spanned - 1
        if block.size == 0 or int(np.maximum.reduce(wide, axis=None)) < self.span:
            return block, None
        return block, np.logical_and.reduce(wide < self.span, axis=0)

    def register(self, box: FloatArray) -> Blocks:
        """Boxes (4, S) (finite, lo <= hi) in every block that meets them."""
        c = self.box_cells(box)
        c0 = np.maximum(c[:2] - (self.span - 1), 0)
        item, block = _block_ranges(c0[0], c0[1], c[2], c[3], self.nx)
        # ids below 2**16 sort by radix (numpy's stable sort of 16-bit keys): fast
        key = block.astype(np.uint16) if self.n_blocks <= 1 << 16 else block
        order = key.argsort(kind="stable")
        count = np.bincount(block, minlength=self.n_blocks)
        # each block's first entry, without a cumsum over every block (slow on large grids);
        # an empty block's start is never read (``gather`` repeats it zero times)
        ordered = block.take(order)
        first = (ordered[1:] != ordered[:-1]).nonzero()[0]
        first += 1  # and entry 0, whose start is 0
        start = np.zeros(self.n_blocks, dtype=np.intp)
        start[ordered.take(first)] = first
        return Blocks(count, start, item.take(order))


def _block_ranges(
    ix0: IntArray, iy0: IntArray, ix1: IntArray, iy1: IntArray, nx: int
) -> tuple[IntArray, IntArray]:
    """Every cell (id iy * nx + ix) of each cell range [ix0, ix1] x [iy0, iy1] (n,): (range
    index (E,), cell id (E,)), by range index."""
    if ix0.size == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    wx, wy = ix1 - ix0 + 1, iy1 - iy0 + 1
    w, h = int(np.maximum.reduce(wx)), int(np.maximum.reduce(wy))
    base = iy0 * nx + ix0
    if w * h <= _DENSE_RANGE:  # small ranges (discs): a dense (n, w h) block, then the valid
        ky, kx = np.divmod(np.arange(w * h), w)
        valid = kx < wx[:, None]
        valid &= ky < wy[:, None]
        flat = valid.reshape(-1).nonzero()[0]
        cells = (base[:, None] + (ky * nx + kx)).reshape(-1).take(flat)
        return flat // (w * h), cells
    cnt = wx * wy
    item = np.arange(ix0.size).repeat(cnt)
    k = np.arange(item.size) - (np.cumsum(cnt) - cnt).repeat(cnt)
    ky, kx = np.divmod(k, wx.take(item))
    return item, base.take(item) + ky * nx + kx


@dataclass(frozen=True)
class Blocks:
    """Boxes by block (CSR): block b holds items[start[b] : start[b] + count[b]]."""

    count: IntArray  # (n_blocks,)
    start: IntArray  # (n_blocks,)
    items: IntArray  # (E,) box indices

    def gather(self, block: IntArray) -> tuple[IntArray, IntArray]:
        """Every (query index, box index) (K,) with the box in the query's block (Q,), by
        query index."""
        cnt = self.count.take(block)
        cum = cnt.cumsum()
        qi = np.arange(block.size).repeat(cnt)
        pos = (self.start.take(block) - cum + cnt).repeat(cnt)
        pos += np.arange(qi.size)
        return qi, self.items.take(pos)


def box4(box: FloatArray) -> FloatArray:
    """Registered boxes (4, S) as (S, 4) rows lo_x lo_y -hi_x -hi_y, for ``overlap``."""
    out = np.empty((box.shape[1], 4))
    out[:, :2] = box[:2].T
    np.negative(box[2:].T, out=out[:, 2:])
    return out


def query4(box: FloatArray) -> FloatArray:
    """Query boxes (4, Q) as (Q, 4) rows hi_x hi_y -lo_x -lo_y, for ``overlap``."""
    out = np.empty((box.shape[1], 4))
    out[:, :2] = box[2:].T
    np.negative(box[:2].T, out=out[:, 2:])
    return out


def overlap(
    boxes: FloatArray, queries: FloatArray, qi: IntArray, si: IntArray
) -> NDArray[np.bool_]:
    """Whether each candidate pair (qi, si) (K,) overlaps: boxes (S, 4) from ``box4``,
    queries (Q, 4) from ``query4``; box lo <= query hi and query lo <= box hi, as four
    comparisons of one (K, 4) array (negation is exact), read as one 32-bit word."""
    if qi.size <= _OVERLAP_ROWS:
        le = boxes.take(si, axis=0) <= queries.take(qi, axis=0)  # (K, 4) bool, C-contiguous
        ok: NDArray[np.bool_] = le.view(np.int32).reshape(-1) == 0x01010101
        return ok
    ok = np.empty(qi.size, dtype=bool)
    for a in range(0, qi.size, _OVERLAP_ROWS):  # (K, 4) temporaries stay small (in cache)
        b = a + _OVERLAP_ROWS
        le = boxes.take(si[a:b], axis=0) <= queries.take(qi[a:b], axis=0)
        np.equal(le.view(np.int32).reshape(-1), 0x01010101, out=ok[a:b])
    return ok


_OVERLAP_ROWS = 2048  # candidate pairs per (K, 4) comparison: larger ones run several times slower


def nonzero(mask: NDArray[np.bool_]) -> IntArray:
    """``np.flatnonzero`` of a 1-d mask without its Python wrapper."""
    index: IntArray = mask.nonzero()[0]
    return index


def filled(n: int, value: float) -> FloatArray:
    """``np.full(n, value)`` without its Python wrapper."""
    out = np.empty(n)
    out.fill(value)
    return out


DISC_PAD = 1e-3  # [m] growth of a disc's box beyond its radius in ``disc_blocks``


def disc_boxes(discs: FloatArray, grow: FloatArray | float) -> FloatArray:
    """Boxes (4, C) of discs (C, 3) x y r [m], each grown by ``grow`` [m] beyond its radius."""
    g = discs[:, 2] + grow
    box = np.empty((4, discs.shape[0]))
    np.subtract(discs[:, 0], g, out=box[0])
    np.subtract(discs[:, 1], g, out=box[1])
    np.add(discs[:, 0], g, out=box[2])
    np.add(discs[:, 1], g, out=box[3])
    return box


def disc_blocks(grid: BlockGrid, discs: FloatArray) -> tuple[Blocks, FloatArray]:
    """Discs (C, 3) registered on ``grid`` with their boxes grown by ``DISC_PAD`` beyond the
    radius, and those boxes as ``box4`` (C, 4); the grid keeps the last result and reuses it
    while the discs are the same bytes (a tick's clearance, after the step, and the next
    tick's scan see the same robots and movers). Callers whose own growth exceeds DISC_PAD
    register their own boxes."""
    key = discs.tobytes()
    hit = grid.disc_memo
    if hit is None or hit[0] != key:
        box = disc_boxes(discs, DISC_PAD)
        hit = grid.disc_memo = (key, grid.register(box), box4(box))
    return hit[1], hit[2]
