"""MVSNet view selection (the colmap2mvsnet scheme) and depth ranges from visible points.

score(i, j) = sum over points p seen by both views of G(theta_ij(p)), with theta the triangulation
angle at p in degrees and G a Gaussian around theta_0 = 5 degrees with sigma 1 below and 10 above.
"""
from __future__ import annotations

from typing import List, Sequence, Tuple

import numpy as np

from dmvsnet.io.pair import ViewPair


def triangulation_weight(theta_deg: np.ndarray, theta0: float = 5.0, sigma_low: float = 1.0,
                         sigma_high: float = 10.0) -> np.ndarray:
    """Gaussian weight of triangulation angles (degrees): sigma_low below theta0, sigma_high above."""
    theta_deg = np.asarray(theta_deg, dtype=np.float64)
    sigma = np.where(theta_deg <= theta0, sigma_low, sigma_high)
    return np.exp(-((theta_deg - theta0) ** 2) / (2.0 * sigma ** 2))


def view_selection_scores(points: np.ndarray, visibility: np.ndarray, centers: np.ndarray,
                          **weight_kwargs) -> np.ndarray:
    """Pairwise view scores.

    Args:
        points: (P, 3) world points.
        visibility: (V, P) bool, True where view v sees point p.
        centers: (V, 3) camera centres in world coordinates.
    Returns:
        (V, V) symmetric scores with a zero diagonal.
    """
    points = np.asarray(points, dtype=np.float64)
    vis = np.asarray(visibility, dtype=bool)
    centers = np.asarray(centers, dtype=np.float64)
    num_views = centers.shape[0]
    rays = points[None, :, :] - centers[:, None, :]  # (V, P, 3)
    rays /= np.linalg.norm(rays, axis=2, keepdims=True) + 1e-12
    scores = np.zeros((num_views, num_views))
    for i in range(num_views):
        for j in range(i + 1, num_views):
            shared = vis[i] & vis[j]
            if not shared.any():
                continue
            cos = np.clip(np.sum(rays[i, shared] * rays[j, shared], axis=1), -1.0, 1.0)
            s = triangulation_weight(np.degrees(np.arccos(cos)), **weight_kwargs).sum()
            scores[i, j] = scores[j, i] = s
    return scores


def select_views(scores: np.ndarray, num_src: int = 10, view_ids: Sequence[int] = None) -> List[ViewPair]:
    """For each view the ``num_src`` best-scoring other views with a positive score, best first."""
    scores = np.asarray(scores)
    ids = list(range(scores.shape[0])) if view_ids is None else list(view_ids)
    pairs = []
    for i, ref in enumerate(ids):
        order = [j for j in np.argsort(-scores[i], kind="stable") if j != i and scores[i, j] > 0][:num_src]
        pairs.append(ViewPair(ref, [ids[j] for j in order], [float(scores[i, j]) for j in order]))
    return pairs


def depth_range_from_depths(depths: np.ndarray, num_depth: int = 192, low_pct: float = 1.0,
                            high_pct: float = 99.0, margin: Tuple[float, float] = (0.75, 1.25)
                            ) -> Tuple[float, float]:
    """``(depth_min, depth_interval)`` covering the visible depths of one view.

    Robust percentiles widened by ``margin`` (as colmap2mvsnet does), interval = range / (num_depth - 1).
    """
    z = np.asarray(depths, dtype=np.float64)
    z = z[np.isfinite(z) & (z > 0)]
    if z.size == 0:
        raise ValueError("no positive depths to derive a depth range from")
    lo = np.percentile(z, low_pct) * margin[0]
    hi = np.percentile(z, high_pct) * margin[1]
    return float(lo), float((hi - lo) / (num_depth - 1))


__all__ = ["triangulation_weight", "view_selection_scores", "select_views", "depth_range_from_depths"]
