"""Cam files and view pairs of rendered scenes.

Depth range of a view: the exact minimum and maximum of its rendered (visible) depths, widened by
``depth_margin`` of the range on both sides; ``num_depth`` planes from depth_min to depth_max, so
depth_interval = (depth_max - depth_min) / (num_depth - 1). View pairs: the MVSNet score (Gaussian
weights of triangulation angles, see :mod:`dmvsnet.geometry.view_selection`) over surface points each
camera sees, the ``num_src`` best source views per reference view.
"""
from __future__ import annotations

from typing import List, Sequence, Tuple

import numpy as np

from dmvsnet.synthetic.cameras import Camera
from dmvsnet.errors import DMVSNetError
from dmvsnet.geometry.camera import scaled_intrinsics
from dmvsnet.geometry.view_selection import select_views, view_selection_scores
from dmvsnet.io.cams import CamFile
from dmvsnet.io.pair import ViewPair


def depth_bounds(depth: np.ndarray) -> Tuple[float, float]:
    """(min, max) of the valid (> 0) depths; (inf, 0) when there are none."""
    z = depth[depth > 0]
    if z.size == 0:
        return float("inf"), 0.0
    return float(z.min()), float(z.max())


def depth_range(zmin: float, zmax: float, num_depth: int, margin: float) -> Tuple[float, float, float]:
    """``(depth_min, depth_interval, depth_max)`` covering [zmin, zmax] with ``margin`` of the range added
    on both sides (and at least 0.1 % of the depth, so a flat view still gets a usable range)."""
    if not (np.isfinite(zmin) and zmax > 0):
        raise DMVSNetError("a view sees no surface at all, so it has no depth range; "
                           "check the rig (distance, elevation) against the scene")
    pad = max(margin * (zmax - zmin), 1e-3 * zmax)
    lo = max(zmin - pad, 1e-3 * zmin)
    hi = zmax + pad
    return lo, (hi - lo) / (num_depth - 1), hi


def cam_file(camera: Camera, zmin: float, zmax: float, num_depth: int, margin: float,
             intrinsic_scale: float = 1.0, full_depth_line: bool = False) -> CamFile:
    """The MVSNet cam file of ``camera`` (float64, written at full precision).

    Args:
        intrinsic_scale: factor on K's first two rows (0.25 for DTU's training cams, which describe the
            image downsampled 4x).
        full_depth_line: write ``depth_min depth_interval num_depth depth_max`` (BlendedMVS) instead of
            ``depth_min depth_interval``.
    """
    lo, interval, hi = depth_range(zmin, zmax, num_depth, margin)
    K = scaled_intrinsics(np.array(camera.intrinsic, dtype=np.float64), intrinsic_scale)
    cam = CamFile(np.array(camera.extrinsic, dtype=np.float64), K, lo, interval)
    if full_depth_line:
        cam.num_depth, cam.depth_max = float(num_depth), hi
    return cam


def pair_scores(cameras: Sequence[Camera], points: np.ndarray, visibility: np.ndarray) -> np.ndarray:
    """(V, V) MVSNet view-selection scores over ``points`` (P, 3) seen per ``visibility`` (V, P)."""
    centers = np.stack([c.center for c in cameras])
    return view_selection_scores(points, visibility, centers)


def view_pairs(scores: np.ndarray, num_src: int) -> List[ViewPair]:
    return select_views(scores, num_src=num_src)


__all__ = ["depth_bounds", "depth_range", "cam_file", "pair_scores", "view_pairs"]
