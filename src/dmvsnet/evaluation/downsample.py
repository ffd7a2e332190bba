"""Greedy minimum-distance point reduction (the DTU protocol's ``reducePts_haa``).

The DTU scripts visit the points in a random order and keep a point unless an earlier kept point lies
within ``min_dist`` of it (ball search, distance ``<= min_dist``); each kept point removes its
neighbours. The result is the greedy independent set of the "within ``min_dist``" graph for that
order: a point is kept iff no earlier point within ``min_dist`` is kept.

:func:`reduce_points` decides that rule directly, in compiled code, walking the points in space
rather than in visiting order (each point after its undecided earlier neighbours). A hash grid of
cells of side ``2 min_dist``, laid out in Morton order, gives each ball's candidates as 2 x 2 x 2
contiguous runs; runs of space are decided in parallel without shared writes.

:func:`reduce_points_loop` is the per-point KD-tree loop it is tested and benchmarked against.
"""
from __future__ import annotations

import logging
from typing import Optional

import numba
import numpy as np
from scipy.spatial import cKDTree

from dmvsnet.parallel import compiled_threads

logger = logging.getLogger(__name__)

_JIT = dict(cache=True, error_model="numpy")
# A cell's key packs its coordinates modulo 2^21. Cells 2^21 apart along an axis (420 m at 0.2 mm)
# share a key; that only adds far points to a candidate list, which the exact distance test rejects.
_BITS = 21
_MASK = (1 << _BITS) - 1
_CHUNK_POINTS = 10_000  # fewest points per parallel run of space


def visiting_order(num_points: int, seed: Optional[int] = 0) -> np.ndarray:
    """The order in which the greedy reduction visits points: a seeded random permutation (the DTU
    scripts use ``randperm``) or, with ``seed=None``, the input order. Returns (N,) int64."""
    if seed is None:
        return np.arange(num_points, dtype=np.int64)
    return np.random.default_rng(seed).permutation(num_points).astype(np.int64)


def _check(points: np.ndarray, order: np.ndarray) -> None:
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError("points must be finite")
    n = len(points)
    if order.shape != (n,) or (n and (order.min() < 0 or order.max() >= n
                                      or np.bincount(order, minlength=n).max() != 1)):
        raise ValueError("order must be a permutation of range(N)")


@numba.njit(inline="always", **_JIT)
def _column_hash(cx, cy):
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
def _find(table, column, cx, cy, cz):
    """Slot of cell (cx, cy, cz) in the open-addressing ``table`` (rows: key, first point, point
    count; key -1 = empty): the cell's slot, or the empty slot where it would go."""
    mask = np.uint64(table.shape[0] - 1)
    key = ((cx & _MASK) << (2 * _BITS)) | ((cy & _MASK) << _BITS) | (cz & _MASK)
    i = np.int64((column + np.uint64(cz & _MASK)) & mask)
    while table[i, 0] != key and table[i, 0] != -1:
        i = np.int64((np.uint64(i) + np.uint64(1)) & mask)
    return i, key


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
def _cells(points, origin, inv_cell):
    """Integer cell coordinates ``(N, 3)`` of ``points`` for cells of side ``1 / inv_cell``."""
    cells = np.empty(points.shape, np.int64)
    for p in numba.prange(points.shape[0]):
        for a in range(3):
            cells[p, a] = np.int64(np.floor((points[p, a] - origin[a]) * inv_cell))
    return cells


@numba.njit(**_JIT)
def _hash_cells(cells, table_bits):
    """Insert the cells of all points into a ``2^table_bits``-slot table (rows: key, first point,
    point count), first points in Morton order of the cells (neighbouring cells, neighbouring
    memory). Returns the table, each point's slot and its place within its cell, or an empty table
    when the cells fill more than half of the slots (retry with a larger one)."""
    n = cells.shape[0]
    table = np.full((np.int64(1) << table_bits, 3), -1, np.int64)
    slot_of = np.empty(n, np.int64)
    place = np.empty(n, np.int64)
    used = 0
    for p in range(n):
        i, key = _find(table, _column_hash(cells[p, 0], cells[p, 1]), cells[p, 0], cells[p, 1], cells[p, 2])
        if table[i, 0] == -1:
            used += 1
            if 2 * used > table.shape[0]:
                return table[:0], slot_of, place
            table[i, 0] = key
            table[i, 2] = 0
        place[p] = table[i, 2]
        table[i, 2] += 1
        slot_of[p] = i
    occupied = np.empty(used, np.int64)
    code = np.empty(used, np.int64)
    m = 0
    for i in range(table.shape[0]):
        key = table[i, 0]
        if key != -1:
            occupied[m] = i
            code[m] = _spread(key >> (2 * _BITS)) | (_spread(key >> _BITS) << 1) | (_spread(key) << 2)
            m += 1
    total = 0
    for j in np.argsort(code):
        table[occupied[j], 1] = total
        total += table[occupied[j], 2]
    return table, slot_of, place


@numba.njit(parallel=True, **_JIT)
def _layout(points, table, slot_of, place):
    """The points cell by cell (``local`` (N, 3)) and ``position`` (N,): where each point went."""
    n = points.shape[0]
    local = np.empty((n, 3), np.float64)
    position = np.empty(n, np.int64)
    for p in numba.prange(n):
        k = table[slot_of[p], 1] + place[p]
        local[k, 0] = points[p, 0]
        local[k, 1] = points[p, 1]
        local[k, 2] = points[p, 2]
        position[p] = k
    return local, position


@numba.njit(**_JIT)
def _decide(local, rank, radius, origin, inv_cell, table, k0, k1, state, stack):
    """Greedy decision (``state`` 1 kept, 2 removed) of the local points ``k0 .. k1 - 1``.

    A point is kept iff no earlier-ranked point within ``radius`` is kept, so it is decided after
    its undecided earlier neighbours (an explicit stack; chains of decreasing rank are short). Cells
    are twice the radius wide: a ball meets 2 x 2 x 2 of them.
    """
    radius2 = radius * radius
    reach = radius * (1 + 1e-9)  # the cell range covers the ball despite rounding
    for first in range(k0, k1):
        if state[first] != 0:
            continue
        top = 0
        stack[0] = first
        while top >= 0:
            p = stack[top]
            x, y, z = local[p, 0], local[p, 1], local[p, 2]
            x0 = np.int64(np.floor((x - reach - origin[0]) * inv_cell))
            x1 = np.int64(np.floor((x + reach - origin[0]) * inv_cell))
            y0 = np.int64(np.floor((y - reach - origin[1]) * inv_cell))
            y1 = np.int64(np.floor((y + reach - origin[1]) * inv_cell))
            z0 = np.int64(np.floor((z - reach - origin[2]) * inv_cell))
            z1 = np.int64(np.floor((z + reach - origin[2]) * inv_cell))
            verdict = 1
            pending = -1
            for cx in range(x0, x1 + 1):
                for cy in range(y0, y1 + 1):
                    column = _column_hash(cx, cy)
                    for cz in range(z0, z1 + 1):
                        slot, _ = _find(table, column, cx, cy, cz)
                        if table[slot, 0] == -1:
                            continue
                        for q in range(table[slot, 1], table[slot, 1] + table[slot, 2]):
                            if rank[q] >= rank[p] or state[q] == 2:
                                continue
                            ex = local[q, 0] - x
                            ey = local[q, 1] - y
                            ez = local[q, 2] - z
                            if ex * ex + ey * ey + ez * ez <= radius2:
                                if state[q] == 1:
                                    verdict = 2  # an earlier neighbour is kept
                                    break
                                pending = q
                        if verdict == 2:
                            break
                    if verdict == 2:
                        break
                if verdict == 2:
                    break
            if verdict == 2:
                state[p] = 2
                top -= 1
            elif pending >= 0:
                top += 1
                stack[top] = pending
            else:
                state[p] = 1
                top -= 1


@numba.njit(parallel=True, **_JIT)
def _reduce(local, position, order, radius, origin, inv_cell, table, chunks):
    """Kept mask in input order. The local (spatially ordered) points are split into ``chunks`` runs
    decided in parallel; each run memoises decisions in its own state array, so threads share no
    writable memory (a run may re-decide a few points of its neighbours, with the same result)."""
    n = local.shape[0]
    rank = np.empty(n, np.int64)
    for r in numba.prange(n):
        rank[position[order[r]]] = r
    kept_local = np.zeros(n, np.bool_)
    for c in numba.prange(chunks):
        k0 = n * c // chunks
        k1 = n * (c + 1) // chunks
        state = np.zeros(n, np.int8)
        stack = np.empty(n, np.int64)
        _decide(local, rank, radius, origin, inv_cell, table, k0, k1, state, stack)
        for k in range(k0, k1):
            kept_local[k] = state[k] == 1
    kept = np.empty(n, np.bool_)
    for p in numba.prange(n):
        kept[p] = kept_local[position[p]]
    return kept


def reduce_points(points: np.ndarray, min_dist: float, order: Optional[np.ndarray] = None) -> np.ndarray:
    """Greedy reduction so that no two kept points are within ``min_dist`` of each other.

    Args:
        points: (N, 3) float coordinates.
        min_dist: neighbourhood radius (inclusive), e.g. 0.2 mm for DTU.
        order: (N,) permutation giving the visiting order; default :func:`visiting_order` ``(N, 0)``.
    Returns:
        (N,) bool mask of kept points, identical to :func:`reduce_points_loop` for the same order.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    n = len(points)
    order = visiting_order(n) if order is None else np.asarray(order, dtype=np.int64)
    _check(points, order)
    if n == 0:
        return np.zeros(0, dtype=bool)
    if not min_dist > 0:
        raise ValueError(f"min_dist must be positive, got {min_dist}")
    origin = points.min(axis=0)
    inv_cell = 1.0 / (2.0 * min_dist)
    cells = _cells(points, origin, inv_cell)
    # A surface cloud has a few points per cell: start with N / 2 slots, grow if it fills up.
    table_bits = max(4, int(np.ceil(np.log2(max(n // 2, 1)))))
    while True:
        table, slot_of, place = _hash_cells(cells, table_bits)
        if len(table):
            break
        table_bits += 2
    del cells
    local, position = _layout(points, table, slot_of, place)
    del slot_of, place
    with compiled_threads() as threads:
        chunks = max(1, min(4 * threads, n // _CHUNK_POINTS))  # a few runs per thread: balance
        kept = _reduce(local, position, order, float(min_dist), origin, inv_cell, table, chunks)
    logger.debug("reduce_points: kept %d of %d points", int(kept.sum()), n)
    return kept


def reduce_points_loop(points: np.ndarray, min_dist: float, order: Optional[np.ndarray] = None) -> np.ndarray:
    """Per-point reference of :func:`reduce_points` (same arguments and result), one ball query per
    visited point exactly like the DTU scripts' loop. Slow; for tests and benchmarks."""
    points = np.asarray(points, dtype=np.float64)
    order = visiting_order(len(points)) if order is None else np.asarray(order, dtype=np.int64)
    _check(points, order)
    tree = cKDTree(points)
    keep = np.ones(len(points), dtype=bool)
    for i in order:
        if keep[i]:
            keep[tree.query_ball_point(points[i], min_dist)] = False
            keep[i] = True
    return keep


__all__ = ["visiting_order", "reduce_points", "reduce_points_loop"]
