"""A spatial hash grid of points: cubic cells in an open-addressing table, the points laid out cell by
cell in Morton order of the cells (neighbouring cells, neighbouring memory).

Shared by the greedy reduction (:mod:`~dmvsnet.evaluation.downsample`) and the bounded
nearest-neighbour search (:mod:`~dmvsnet.evaluation.bounded_nn`). Table rows are ``(key, first point,
point count)``; key -1 marks an empty slot. Use :func:`find` with :func:`column_hash` to look a cell up
in compiled code.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

_JIT = dict(cache=True, error_model="numpy")
# A cell's key packs its coordinates modulo 2^21. Cells 2^21 apart along an axis (420 m at 0.2 mm)
# share a key; that only adds far points to a candidate list, which the exact distance tests reject.
_BITS = 21
_MASK = (1 << _BITS) - 1


@numba.njit(inline="always", **_JIT)
def column_hash(cx, cy):
    """64-bit mix of a cell column (x, y); a cell's home slot is this plus its z, so the two cells of
    a column that a point's ball meets sit in neighbouring slots (usually one cache line)."""
    h = np.uint64(((cx & _MASK) << _BITS) | (cy & _MASK))
    h ^= h >> np.uint64(31)
    h *= np.uint64(0x7FB5D329728EA185)
    h ^= h >> np.uint64(27)
    h *= np.uint64(0x81DADEF4BC2DD44D)
    h ^= h >> np.uint64(33)
    return h


@numba.njit(inline="always", **_JIT)
def find(table, column, cx, cy, cz):
    """Slot of cell (cx, cy, cz) in the open-addressing ``table`` (rows: key, first point, point
    count; key -1 = empty): the cell's slot, or the empty slot where it would go."""
    mask = np.uint64(table.shape[0] - 1)
    key = ((cx & _MASK) << (2 * _BITS)) | ((cy & _MASK) << _BITS) | (cz & _MASK)
    i = np.int64((column + np.uint64(cz & _MASK)) & mask)
    while table[i, 0] != key and table[i, 0] != -1:
        i = np.int64((np.uint64(i) + np.uint64(1)) & mask)
    return i, key


@numba.njit(inline="always", **_JIT)
def nearest_in_cell(table, local, x, y, z, i, j, k, best):
    """The smaller of ``best`` and the squared distances from (x, y, z) to the points of cell (i, j, k)."""
    slot, _ = find(table, column_hash(i, j), i, j, k)
    if table[slot, 0] != -1:
        for q in range(table[slot, 1], table[slot, 1] + table[slot, 2]):
            ex = local[q, 0] - x
            ey = local[q, 1] - y
            ez = local[q, 2] - z
            d2 = ex * ex + ey * ey + ez * ez
            if d2 < best:
                best = d2
    return best


@numba.njit(inline="always", **_JIT)
def _spread(v):
    """The low 21 bits of ``v`` spread to every third bit (for Morton codes)."""
    v &= 0x1FFFFF
    v = (v | (v << 32)) & 0x1F00000000FFFF
    v = (v | (v << 16)) & 0x1F0000FF0000FF
    v = (v | (v << 8)) & 0x100F00F00F00F00F
    v = (v | (v << 4)) & 0x10C30C30C30C30C3
    v = (v | (v << 2)) & 0x1249249249249249
    return v


@numba.njit(parallel=True, **_JIT)
def _morton_cells(points, origin, inv_cell):
    """Per point: the Morton code of its cell (side ``1 / inv_cell`` from ``origin``, coordinates
    modulo 2^21). (N,) int64."""
    code = np.empty(points.shape[0], np.int64)
    for p in numba.prange(points.shape[0]):
        c = np.empty(3, np.int64)
        for a in range(3):
            c[a] = np.int64(np.floor((points[p, a] - origin[a]) * inv_cell))
        code[p] = _spread(c[0]) | (_spread(c[1]) << 1) | (_spread(c[2]) << 2)
    return code


@numba.njit(inline="always", **_JIT)
def _compact(v):
    """Inverse of :func:`_spread`: every third bit of ``v`` gathered into the low 21 bits."""
    v &= 0x1249249249249249
    v = (v | (v >> 2)) & 0x10C30C30C30C30C3
    v = (v | (v >> 4)) & 0x100F00F00F00F00F
    v = (v | (v >> 8)) & 0x1F0000FF0000FF
    v = (v | (v >> 16)) & 0x1F00000000FFFF
    v = (v | (v >> 32)) & 0x1FFFFF
    return v


@numba.njit(**_JIT)
def _table(sorted_codes):
    """The table of the cells of points sorted by Morton code: each run of equal codes is a cell whose
    first point is the run's start. Sized to twice the cells (a power of two), so lookups stay in cache."""
    n = sorted_codes.shape[0]
    cells = 1
    for k in range(1, n):
        cells += sorted_codes[k] != sorted_codes[k - 1]
    bits = 4
    while (np.int64(1) << bits) < 2 * cells:
        bits += 1
    table = np.full((np.int64(1) << bits, 3), -1, np.int64)
    start = 0
    for k in range(1, n + 1):
        if k < n and sorted_codes[k] == sorted_codes[start]:
            continue
        code = sorted_codes[start]
        cx, cy, cz = _compact(code), _compact(code >> 1), _compact(code >> 2)
        i, key = find(table, column_hash(cx, cy), cx, cy, cz)
        table[i, 0] = key
        table[i, 1] = start
        table[i, 2] = k - start
        start = k
    return table


@numba.njit(parallel=True, **_JIT)
def _layout(points, order):
    """The points in ``order`` (``local`` (N, 3)) and ``position`` (N,): where each point went."""
    n = points.shape[0]
    local = np.empty((n, 3), np.float64)
    position = np.empty(n, np.int64)
    for k in numba.prange(n):
        p = order[k]
        local[k, 0] = points[p, 0]
        local[k, 1] = points[p, 1]
        local[k, 2] = points[p, 2]
        position[p] = k
    return local, position


def column_bounds(points: np.ndarray):
    """Per-axis minimum and maximum of ``points`` (N, 3), N > 0: two (3,) arrays. Column by column,
    since NumPy's ``min(axis=0)`` over rows of three is several times slower (docs/performance.md)."""
    low = np.array([points[:, a].min() for a in range(points.shape[1])])
    high = np.array([points[:, a].max() for a in range(points.shape[1])])
    return low, high


@dataclass
class HashGrid:
    """Points ``(N, 3)`` hashed into cells of side ``1 / inv_cell`` from ``origin``.

    table: ``(2^k, 3)`` int64 rows (key, first point, count); local: ``(N, 3)`` float64 the points
    cell by cell; position: ``(N,)`` int64 where each input point went in ``local``.
    """

    table: np.ndarray
    local: np.ndarray
    position: np.ndarray
    origin: np.ndarray
    inv_cell: float

    @classmethod
    def build(cls, points: np.ndarray, cell: float) -> "HashGrid":
        """Hash ``points`` (N, 3) float64, N > 0, into cells of side ``cell``."""
        points = np.ascontiguousarray(points, dtype=np.float64)
        origin = column_bounds(points)[0]
        inv_cell = 1.0 / float(cell)
        code = _morton_cells(points, origin, inv_cell)
        # sorting by cell code puts each cell's points together, the cells in Morton order
        order = np.argsort(code)
        table = _table(code[order])
        local, position = _layout(points, order)
        return cls(table, local, position, origin, inv_cell)


__all__ = ["HashGrid", "column_bounds", "column_hash", "find", "nearest_in_cell"]
