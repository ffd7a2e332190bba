"""Greedy minimum-distance point reduction (the DTU protocol's ``reducePts_haa``).

The DTU scripts visit the points in a random order and keep a point unless an earlier kept point lies
within ``min_dist`` of it (ball search, distance ``<= min_dist``); each kept point removes its
neighbours. :func:`reduce_points` computes exactly that set in compiled code on a hash grid of cells
of side ``2 min_dist``: a point's ball meets 2 x 2 x 2 cells, each one contiguous run of points, so
a kept point checks a few dozen candidates instead of running a tree query, and a removed point
costs one test.

:func:`reduce_points_loop` is the per-point KD-tree loop it is tested and benchmarked against.
"""
from __future__ import annotations

import logging
from typing import Optional

import numba
import numpy as np
from scipy.spatial import cKDTree

logger = logging.getLogger(__name__)

_JIT = dict(cache=True, error_model="numpy")
# A cell's key packs its coordinates modulo 2^21. Cells 2^21 apart along an axis (420 m at 0.2 mm)
# share a key; that only adds far points to a candidate list, which the exact distance test rejects.
_BITS = 21
_MASK = (1 << _BITS) - 1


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


@numba.njit(**_JIT)
def _cells(points, origin, inv_cell):
    """Integer cell coordinates ``(N, 3)`` of ``points`` for cells of side ``1 / inv_cell``."""
    cells = np.empty(points.shape, np.int64)
    for p in range(points.shape[0]):
        for a in range(3):
            cells[p, a] = np.int64(np.floor((points[p, a] - origin[a]) * inv_cell))
    return cells


@numba.njit(**_JIT)
def _grid(points, cells, table_bits):
    """Hash grid: the cell table (rows: key, first point, point count) and the points laid out cell
    by cell (``local`` (N, 3)) with ``position`` (N,): where each input point went. Returns an empty
    table when the cells fill more than half of ``2^table_bits`` slots (retry with a larger one)."""
    n = points.shape[0]
    table = np.full((np.int64(1) << table_bits, 3), -1, np.int64)
    slot_of = np.empty(n, np.int64)
    used = 0
    for p in range(n):
        i, key = _find(table, _column_hash(cells[p, 0], cells[p, 1]), cells[p, 0], cells[p, 1], cells[p, 2])
        if table[i, 0] == -1:
            used += 1
            if 2 * used > table.shape[0]:
                return table[:0], points[:0], slot_of[:0]
            table[i, 0] = key
            table[i, 2] = 0
        table[i, 2] += 1
        slot_of[p] = i
    total = 0
    for i in range(table.shape[0]):
        if table[i, 0] != -1:
            table[i, 1] = total
            total += table[i, 2]
    fill = table[:, 1].copy()
    local = np.empty((n, 3), np.float64)
    position = np.empty(n, np.int64)
    for p in range(n):
        k = fill[slot_of[p]]
        fill[slot_of[p]] += 1
        local[k] = points[p]
        position[p] = k
    return table, local, position


@numba.njit(**_JIT)
def _greedy(local, visit, radius, origin, inv_cell, table):
    """Visit ``visit`` (positions in ``local``); a point not yet removed is kept and removes every
    point within ``radius``. Cells are twice the radius wide, so a ball meets 2 x 2 x 2 of them."""
    n = local.shape[0]
    removed = np.zeros(n, np.bool_)
    kept = np.zeros(n, np.bool_)
    radius2 = radius * radius
    reach = radius * (1 + 1e-9)  # the cell range covers the ball despite rounding
    for i in visit:
        if removed[i]:
            continue
        kept[i] = True
        x, y, z = local[i, 0], local[i, 1], local[i, 2]
        x0 = np.int64(np.floor((x - reach - origin[0]) * inv_cell))
        x1 = np.int64(np.floor((x + reach - origin[0]) * inv_cell))
        y0 = np.int64(np.floor((y - reach - origin[1]) * inv_cell))
        y1 = np.int64(np.floor((y + reach - origin[1]) * inv_cell))
        z0 = np.int64(np.floor((z - reach - origin[2]) * inv_cell))
        z1 = np.int64(np.floor((z + reach - origin[2]) * inv_cell))
        for cx in range(x0, x1 + 1):
            for cy in range(y0, y1 + 1):
                column = _column_hash(cx, cy)
                for cz in range(z0, z1 + 1):
                    slot, _ = _find(table, column, cx, cy, cz)
                    if table[slot, 0] == -1:
                        continue
                    for k in range(table[slot, 1], table[slot, 1] + table[slot, 2]):
                        ex = local[k, 0] - x
                        ey = local[k, 1] - y
                        ez = local[k, 2] - z
                        if ex * ex + ey * ey + ez * ez <= radius2:
                            removed[k] = True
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
        table, local, position = _grid(points, cells, table_bits)
        if len(table):
            break
        table_bits += 2
    del cells
    kept = _greedy(local, position[order], float(min_dist), origin, inv_cell, table)[position]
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
