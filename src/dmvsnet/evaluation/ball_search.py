"""Exact nearest-neighbour distances below a bound, for the few queries the fine grid leaves unsettled.

:func:`~dmvsnet.evaluation.bounded_nn.bounded_nearest` settles almost every query in the 27 or 125
fine cells around it. What remains are points a few millimetres or more from the reference: floaters
of a fused cloud near the scanned object, or reference points over a hole in the cloud. Here the
reference is hashed into coarse cells (:data:`COARSE_CELLS_PER_BOUND` per bound) and each such query
reads the cells around it in order of the least distance any point of a cell can have from a point of
the query's cell, stopping as soon as that exceeds the best distance found so far (or the bound). Every
cell that may hold a point nearer than the answer is read, so the answer is exact; the cells read are
about those within the answer plus one coarse cell.

This replaces a KD-tree built for these queries, which for a cloud's floaters near an object had to
hold nearly the whole reference (1.4 M points, half a second) to answer a thousand queries.
"""
from __future__ import annotations

from typing import Optional, Tuple

import numba
import numpy as np

from dmvsnet.evaluation.hash_grid import HashGrid, nearest_in_cell
from dmvsnet.compiled_threads import compiled_threads

_JIT = dict(cache=True, error_model="numpy")
# Coarse cells per bound: cells of a quarter of the bound read about 500 cells at most per query; finer
# cells read more (empty) cells, coarser ones more points of the cells that are read.
COARSE_CELLS_PER_BOUND = 4
# Cells are placed by floor((p - origin) / cell); the lower bounds allow this much rounding (in cells).
_SLACK = 1e-8


def cell_offsets(cells_per_bound: int = COARSE_CELLS_PER_BOUND) -> Tuple[np.ndarray, np.ndarray]:
    """The cell offsets that can hold a point within the bound of a point of cell (0, 0, 0), in order of
    their least possible distance: ``offsets`` (K, 3) int64 and that distance in cells, ``lower`` (K,)
    float64 (less a rounding slack, never below 0)."""
    r = cells_per_bound + 1
    axis = np.arange(-r, r + 1)
    offsets = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    gaps = np.maximum(np.abs(offsets) - 1, 0)  # whole cells between the two cells, per axis
    lower = np.sqrt((gaps ** 2).sum(1).astype(np.float64))
    keep = lower < cells_per_bound
    order = np.argsort(lower[keep], kind="stable")
    return (np.ascontiguousarray(offsets[keep][order], dtype=np.int64),
            np.maximum(lower[keep][order] - _SLACK, 0.0))


@numba.njit(parallel=True, **_JIT)
def _ordered_search(query, start2, table, local, origin, inv_cell, offsets, lower, chunks):
    """Squared distance of each query to its nearest point of the grid where that is below ``start2``
    (per query: the squared bound, or less where a point at that distance is known); else ``start2``."""
    n = query.shape[0]
    best2 = np.empty(n)
    cell = 1.0 / inv_cell
    for c in numba.prange(chunks):
        for p in range(n * c // chunks, n * (c + 1) // chunks):
            x, y, z = query[p, 0], query[p, 1], query[p, 2]
            fx = (x - origin[0]) * inv_cell
            fy = (y - origin[1]) * inv_cell
            fz = (z - origin[2]) * inv_cell
            cx, cy, cz = np.int64(np.floor(fx)), np.int64(np.floor(fy)), np.int64(np.floor(fz))
            rx, ry, rz = fx - cx, fy - cy, fz - cz  # the query within its cell, in [0, 1]
            best = start2[p]
            for k in range(offsets.shape[0]):
                if (lower[k] * cell) ** 2 >= best:
                    break  # this cell and every later one are at least as far
                ox, oy, oz = offsets[k, 0], offsets[k, 1], offsets[k, 2]
                # the query's own gap to that cell, per axis (in cells, less the slack)
                gx = max(0.0, (ox - rx if ox > 0 else (rx - 1 - ox if ox < 0 else 0.0)) - _SLACK)
                gy = max(0.0, (oy - ry if oy > 0 else (ry - 1 - oy if oy < 0 else 0.0)) - _SLACK)
                gz = max(0.0, (oz - rz if oz > 0 else (rz - 1 - oz if oz < 0 else 0.0)) - _SLACK)
                if (gx * gx + gy * gy + gz * gz) * cell * cell >= best:
                    continue
                best = nearest_in_cell(table, local, x, y, z, cx + ox, cy + oy, cz + oz, best)
            best2[p] = best
    return best2


def coarse_grid(reference: np.ndarray, bound: float) -> HashGrid:
    """The reference ``(M, 3)`` hashed into the cells :func:`ball_nearest` reads (bound / 4)."""
    return HashGrid.build(reference, bound / COARSE_CELLS_PER_BOUND)


def ball_nearest(query: np.ndarray, grid: HashGrid, bound: float,
                 known2: Optional[np.ndarray] = None) -> np.ndarray:
    """Distance of each ``query`` point ``(N, 3)`` to its nearest point of ``grid`` (a
    :func:`coarse_grid` for ``bound``), exact below ``bound`` and ``bound`` elsewhere: (N,) float64.
    ``known2`` (N,): squared distances to points of the grid already found (e.g. by a finer search),
    which prune the cells read; inf or absent where none is known."""
    if not abs(COARSE_CELLS_PER_BOUND / grid.inv_cell - bound) <= 1e-9 * bound:
        raise ValueError(f"the grid's cells ({1 / grid.inv_cell}) are not those of coarse_grid for bound "
                         f"{bound}")
    offsets, lower = cell_offsets()
    query = np.ascontiguousarray(query, dtype=np.float64)
    if len(query) == 0:
        return np.zeros(0)
    with compiled_threads() as threads:
        chunks = max(1, min(16 * threads, len(query) // 64))
        start2 = np.full(len(query), float(bound) ** 2)
        if known2 is not None:
            start2 = np.minimum(start2, known2)
        best2 = _ordered_search(query, start2, grid.table, grid.local, grid.origin, grid.inv_cell, offsets,
                                lower, chunks)
    return np.minimum(np.sqrt(best2), bound)


__all__ = ["COARSE_CELLS_PER_BOUND", "cell_offsets", "coarse_grid", "ball_nearest"]
