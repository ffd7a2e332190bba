"""The Poisson octree depth chosen from the cloud itself, for runs where the user gives none.

A depth fits a cloud when each finest cell the surface passes through holds about one point or more:
deeper, most cells near the surface hold none and the solve follows the noise of single points
(bumpier, holes where the sampling is thin); shallower, detail the points carry is averaged away.
Measured on the demo's cloud and copies of it keeping 1/4, 1/16 and 1/64 of its points (docs/mesh.md),
the best-scoring depth was each time the finest whose occupied cells held 1.2 points or more on average.
"""
from __future__ import annotations

import numpy as np

from dmvsnet.mesh.poisson import cell_size

MIN_DEPTH = 5  # coarser than 32 cells a side is no surface a user wants


def cell_occupancy(points: np.ndarray, depth: int) -> float:
    """Points per occupied finest cell of a depth-``depth`` solve over ``points`` (N, 3): N over the
    number of distinct cells of that size (on a grid from the points' minimum corner) holding any."""
    cell = cell_size(points, depth)
    pts = np.asarray(points, np.float64)
    index = np.floor((pts - pts.min(axis=0)) / cell).astype(np.int64)
    side = int(index.max()) + 1
    keys = (index[:, 0] * side + index[:, 1]) * side + index[:, 2]  # (< 2^42 for depth 13)
    return len(pts) / len(np.unique(keys))


def choose_depth(points: np.ndarray, cell_points: float, max_depth: int) -> int:
    """The finest depth from ``max_depth`` down to :data:`MIN_DEPTH` whose occupied cells hold at least
    ``cell_points`` points each on average (:func:`cell_occupancy`); :data:`MIN_DEPTH` if none does.

    Args:
        points: (N, 3) the cloud's points.
    """
    for depth in range(max_depth, MIN_DEPTH, -1):
        if cell_occupancy(points, depth) >= cell_points:
            return depth
    return min(MIN_DEPTH, max_depth)


__all__ = ["MIN_DEPTH", "cell_occupancy", "choose_depth"]
