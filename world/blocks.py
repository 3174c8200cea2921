"""Blocks: the broad phase the world runs every tick (``sonar.scan`` and
``shapes.clearance``), one lookup per query.

``BlockGrid`` / ``Blocks``: a ``BoxGrid`` (world/broadphase.py) whose boxes are registered
in every *block* (span x span cells, named by its lowest cell) that meets them, so a query
box no wider than span - 1 cells finds every box it can overlap by one lookup, the block of
its lowest cell. Queries get a superset of their overlapping boxes (the caller's exact test
drops the rest, and an extra candidate never changes a minimum), with few numpy calls
whatever the number of queries. ``box4`` / ``query4`` / ``overlap`` test the candidate pairs'
boxes; ``disc_blocks`` registers a tick's discs once for the clearance and the next scan.

Boxes come as (4, N) rows lo_x, lo_y, hi_x, hi_y: numpy broadcasts an (N, 4) array against a
(4,) one as N loops of 4 elements, several times slower than 4 loops of N. These run every
tick on small arrays, so they call ufuncs and methods directly (numpy's Python wrappers,
np.stack, np.flatnonzero, np.full, cost more than the work).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vtpc.protocol.types import FloatArray, IntArray
from vtpc.world.broadphase import DENSE_RANGE, BoxGrid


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
    if w * h <= DENSE_RANGE:  # small ranges (discs): a dense (n, w h) block, then the valid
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
