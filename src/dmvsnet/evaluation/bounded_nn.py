"""Nearest-neighbour distances that are only needed below a bound.

The DTU protocol uses a distance only when it is below 20 mm. A KD-tree search for a point far from
the reference (a floater, or a reference point in a hole of the cloud) visits every node within the
bound, and those searches dominated the whole evaluation. Here a grid of bound-sized cells answers
"is any reference point within the bound?" for all points at once. A point whose own cell and 26
neighbours hold no reference point is farther than the bound: a reference point within the bound
differs from it by less than one cell along every axis, so it would lie in one of those 27 cells. Only
the remaining points are searched, with the bound as the search radius. The distances below the
bound are exactly the KD-tree's.

The searched points are visited in the order of a grid of ``bound / 10`` cells: neighbouring queries then
walk the same tree nodes, which halves the search time against the cloud's own (file or shuffled) order.
"""
from __future__ import annotations

from typing import Optional

import numpy as np
from scipy.spatial import cKDTree


def _cell_keys(cells: np.ndarray, low: np.ndarray, dims: np.ndarray) -> np.ndarray:
    """Linear int64 keys of integer cells ``(N, 3)`` in a box starting at ``low`` of size ``dims``."""
    c = cells - low
    return (c[:, 0] * dims[1] + c[:, 1]) * dims[2] + c[:, 2]


class NearCells:
    """The cells of size ``bound`` within one cell of a reference point (the reference's 27-neighbourhood
    dilation), for the test :meth:`may_be_near`."""

    def __init__(self, reference: np.ndarray, bound: float):
        if not bound > 0:
            raise ValueError(f"bound must be positive, got {bound}")
        self.bound = float(bound)
        cells = np.floor(reference / self.bound).astype(np.int64)
        self.low = cells.min(0) - 1 if len(cells) else np.zeros(3, np.int64)
        high = cells.max(0) + 1 if len(cells) else np.zeros(3, np.int64)
        self.dims = high - self.low + 1
        occupied = np.unique(_cell_keys(cells, self.low, self.dims))  # 1-D keys: a fast unique
        # the margin of one cell keeps every neighbour's key inside the box
        offsets = [(i * self.dims[1] + j) * self.dims[2] + k
                   for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)]
        self.keys = np.unique((occupied[:, None] + np.asarray(offsets)[None]).ravel())

    def may_be_near(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: False where no reference point is within ``bound`` of the point (certain); True
        where one may be."""
        cells = np.floor(points / self.bound).astype(np.int64)
        inside = ((cells >= self.low) & (cells < self.low + self.dims)).all(1)
        out = np.zeros(len(points), dtype=bool)
        if not len(self.keys) or not inside.any():
            return out
        keys = _cell_keys(cells[inside], self.low, self.dims)
        pos = np.clip(np.searchsorted(self.keys, keys), 0, len(self.keys) - 1)
        out[inside] = self.keys[pos] == keys
        return out


def bounded_nearest(query: np.ndarray, reference: np.ndarray, bound: float,
                    tree: Optional[cKDTree] = None) -> np.ndarray:
    """Distance of each ``query`` point ``(N, 3)`` to its nearest ``reference`` point ``(M, 3)``, exact
    where it is below ``bound`` and ``bound`` elsewhere. Returns (N,) float64. ``tree``: a KD-tree of
    ``reference``, if one is already built."""
    dist = np.full(len(query), float(bound))
    if len(reference) == 0 or len(query) == 0:
        return dist
    candidates = np.flatnonzero(NearCells(reference, bound).may_be_near(query))
    if len(candidates) == 0:
        return dist
    cells = np.floor(query[candidates] / (bound / 10)).astype(np.int64)
    low = cells.min(0)
    candidates = candidates[np.argsort(_cell_keys(cells, low, cells.max(0) - low + 1), kind="stable")]
    # unbalanced, uncompacted: builds in half the time, searches as fast (measured on fused-cloud-like data)
    tree = tree if tree is not None else cKDTree(reference, balanced_tree=False, compact_nodes=False)
    d, _ = tree.query(query[candidates], k=1, distance_upper_bound=bound, workers=-1)
    dist[candidates] = np.minimum(d, bound)
    return dist


__all__ = ["NearCells", "bounded_nearest"]
