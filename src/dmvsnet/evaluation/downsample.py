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

from dmvsnet.evaluation.hash_grid import HashGrid, column_hash, find
from dmvsnet.compiled_threads import compiled_threads

logger = logging.getLogger(__name__)

_JIT = dict(cache=True, error_model="numpy")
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
                    column = column_hash(cx, cy)
                    for cz in range(z0, z1 + 1):
                        slot, _ = find(table, column, cx, cy, cz)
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
    grid = HashGrid.build(points, 2.0 * min_dist)
    with compiled_threads() as threads:
        chunks = max(1, min(4 * threads, n // _CHUNK_POINTS))  # a few runs per thread: balance
        kept = _reduce(grid.local, grid.position, order, float(min_dist), grid.origin, grid.inv_cell,
                       grid.table, chunks)
    logger.debug("reduce_points: kept %d of %d points", int(kept.sum()), n)
    return kept


def reduce_points_loop(points: np.ndarray, min_dist: float, order: Optional[np.ndarray] = None) -> np.ndarray:
    """Per-point reference of :func:`reduce_points` (same arguments and result), one ball query per
    visited point exactly like the DTU scripts' loop. Slow; for tests and benchmarks."""
    points = np.asarray(points, dtype=np.float64)
    order = visiting_order(len(points)) if order is None else np.asarray(order, dtype=np.int64)
    _check(points, order)
    from scipy.spatial import cKDTree  # here: the evaluation itself never needs its slow import
    tree = cKDTree(points)
    keep = np.ones(len(points), dtype=bool)
    for i in order:
        if keep[i]:
            keep[tree.query_ball_point(points[i], min_dist)] = False
            keep[i] = True
    return keep


__all__ = ["visiting_order", "reduce_points", "reduce_points_loop"]
