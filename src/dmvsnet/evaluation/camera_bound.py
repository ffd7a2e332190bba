"""How much depth accuracy a set of estimated cameras allows, whatever the matcher.

A depth map computed with estimated cameras inherits their error: a pixel matched exactly in a
source view still lands at the wrong depth when the cameras that triangulate it are off. Triangulating
the *true* correspondences (from the true depth and true cameras) with the *estimated* cameras gives
the depth a perfect matcher would produce with them; its agreement with the truth bounds what any
depth network can reach with those cameras. Depth is compared after scaling by the median, as the
scale of an SfM model is arbitrary.
"""
from __future__ import annotations

from typing import Tuple

import numpy as np

Camera = Tuple[np.ndarray, np.ndarray]  # (intrinsic (3, 3), world-to-camera extrinsic (4, 4)), dmvsnet pixels


def _rays(camera: Camera, u: np.ndarray, v: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Centre ``(3,)`` and world directions ``(N, 3)`` of pixels (u, v), scaled to unit depth."""
    k, e = np.asarray(camera[0], np.float64), np.asarray(camera[1], np.float64)
    rotation, translation = e[:3, :3], e[:3, 3]
    pixels = np.stack([u, v, np.ones_like(u)])
    return -rotation.T @ translation, (rotation.T @ np.linalg.solve(k, pixels)).T


def project(camera: Camera, points: np.ndarray) -> np.ndarray:
    """``(N, 2)`` pixels of world ``points`` ``(N, 3)``."""
    k, e = np.asarray(camera[0], np.float64), np.asarray(camera[1], np.float64)
    p = k @ (e[:3, :3] @ points.T + e[:3, 3:4])
    return (p[:2] / p[2]).T


def triangulated_depth(reference: Camera, source: Camera, u: np.ndarray, v: np.ndarray, matches: np.ndarray
                       ) -> np.ndarray:
    """Depth in ``reference`` of the point nearest both rays: reference pixels (u, v) ``(N,)`` and their
    ``matches`` ``(N, 2)`` in ``source`` (the midpoint method; NaN where the rays are parallel)."""
    c0, d0 = _rays(reference, u, v)
    c1, d1 = _rays(source, matches[:, 0], matches[:, 1])
    w = c0 - c1
    a, b, c = (d0 * d0).sum(1), (d0 * d1).sum(1), (d1 * d1).sum(1)
    d, e = d0 @ w, d1 @ w
    denominator = a * c - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = (b * e - c * d) / denominator
    return np.where(np.abs(denominator) > 1e-12 * a * c, depth, np.nan)


def camera_limited_depth(depth: np.ndarray, true_ref: Camera, true_src: Camera, est_ref: Camera,
                         est_src: Camera) -> np.ndarray:
    """The depth a perfect matcher gives the reference view with the estimated cameras.

    Args:
        depth: ``(H, W)`` true depth of the reference view (0 or non-finite: none); the cameras in
            dmvsnet's pixel convention at that size (true ones, and the estimated ones in their own
            frame and scale).
    Returns:
        ``(H, W)`` depth in the estimated reference camera's scale (NaN where none).
    """
    depth = np.asarray(depth, np.float64)
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w]
    has = np.isfinite(depth) & (depth > 0)
    u, v, z = u[has].astype(np.float64), v[has].astype(np.float64), depth[has]
    centre, directions = _rays(true_ref, u, v)
    matches = project(true_src, centre + directions * z[:, None])
    out = np.full((h, w), np.nan)
    out[has] = triangulated_depth(est_ref, est_src, u, v, matches)
    return out


__all__ = ["Camera", "project", "triangulated_depth", "camera_limited_depth"]
