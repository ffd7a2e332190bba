"""Each view's depth range from the sparse points of a model: the span its depth hypotheses cover."""
from __future__ import annotations

from typing import Tuple

import numpy as np

from dmvsnet.geometry.view_selection import depth_range_from_depths

# A view's depth range comes from the sparse points seen by at least this many of the scene's views,
# where it sees RANGE_MIN_POINTS of them: two-view points include mismatches that triangulate close to
# the cameras with a small reprojection error. On rendered photo sweeps (8 views, median depth 600) 24
# of one view's 510 points lay at depth 12-16, all seen twice, and moved its range's start from 177 to
# 12; over the 144 views of 6 runs on 3 sets, 16 ranges began at 12-80 from all points, none outside
# 160-422 from points seen 3 or more times (docs/runs/photo-path-mapping.md).
RANGE_MIN_TRACK = 3
RANGE_MIN_POINTS = 20


def range_points(vis: np.ndarray, view: int) -> np.ndarray:
    """``(P,)`` the points that set ``view``'s depth range: those it sees that :data:`RANGE_MIN_TRACK`
    views see, where there are :data:`RANGE_MIN_POINTS` of them, else all it sees. ``vis``: ``(V, P)``."""
    seen = vis[view]
    multi = seen & (vis.sum(axis=0) >= RANGE_MIN_TRACK)
    return multi if multi.sum() >= RANGE_MIN_POINTS else seen


def view_depth_range(points: np.ndarray, seen: np.ndarray, E: np.ndarray, num_depth: int = 192
                     ) -> Tuple[float, float]:
    """``(depth_min, depth_interval)`` of one view from the depths of the sparse points it observes.

    Args:
        points: (P, 3) world points; seen: (P,) bool, the view's observations; E: (4, 4) world-to-camera.
    """
    z = points[seen] @ E[2, :3] + E[2, 3]
    return depth_range_from_depths(z, num_depth=num_depth)


__all__ = ["range_points", "view_depth_range", "RANGE_MIN_TRACK", "RANGE_MIN_POINTS"]
