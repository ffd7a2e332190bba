"""The similarity that maps one set of camera poses onto another (an SfM model onto the truth).

SfM fixes a scene up to a similarity (rotation, translation, scale). To score an SfM reconstruction
against ground truth, the reconstruction is mapped into the truth's frame by the similarity that best
maps its cameras onto the true ones. The rotation comes from the cameras' orientations (each camera
gives one estimate, averaged and projected onto SO(3)), the scale and translation from their centres by
least squares. Using orientations keeps the rotation well determined when the centres are nearly
collinear or close together (a stereo pair, a hand-held sweep), where centres alone (Umeyama) fail.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from dmvsnet.errors import DMVSNetError


def camera_center(extrinsic: np.ndarray) -> np.ndarray:
    """``(3,)`` centre of a world-to-camera ``(4, 4)`` extrinsic: ``-R^T t``."""
    e = np.asarray(extrinsic, np.float64)
    return -e[:3, :3].T @ e[:3, 3]


def _nearest_rotation(m: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(m)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


def similarity_from_cameras(source: Sequence[np.ndarray], target: Sequence[np.ndarray]) -> np.ndarray:
    """``(4, 4)`` matrix ``[[s R, t], [0, 1]]`` mapping world points of ``source``'s frame into
    ``target``'s, for the same cameras posed in both (world-to-camera ``(4, 4)`` extrinsics, in order).

    For camera i, ``R_target_i R = R_source_i``, so each gives ``R = R_target_i^T R_source_i``; their
    mean is projected onto SO(3). Then ``c_target_i = s R c_source_i + t`` in least squares.

    Raises:
        DMVSNetError: fewer than 2 cameras, or all source centres in one place (no scale).
    """
    if len(source) != len(target) or len(source) < 2:
        raise DMVSNetError(f"alignment needs the same 2 or more cameras in both frames, got {len(source)} "
                           f"and {len(target)}")
    rs = [np.asarray(e, np.float64)[:3, :3] for e in source]
    rt = [np.asarray(e, np.float64)[:3, :3] for e in target]
    rotation = _nearest_rotation(sum(b.T @ a for a, b in zip(rs, rt)))
    cs = np.stack([camera_center(e) for e in source]) @ rotation.T
    ct = np.stack([camera_center(e) for e in target])
    cs0, ct0 = cs - cs.mean(0), ct - ct.mean(0)
    spread = float((cs0 * cs0).sum())
    if spread <= 1e-18 * max(1.0, float((cs * cs).sum())):
        raise DMVSNetError("alignment: the source cameras share one centre, so the scale is undetermined")
    scale = float((ct0 * cs0).sum()) / spread
    out = np.eye(4)
    out[:3, :3] = scale * rotation
    out[:3, 3] = ct.mean(0) - scale * cs.mean(0)
    return out




def umeyama(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """``(4, 4)`` least-squares similarity with ``target ~ s R source + t`` for corresponding points
    ``(N, 3)``, N >= 3 not on a line (Umeyama 1991, eqs. 40-42; reflections excluded)."""
    src, dst = np.asarray(source, np.float64), np.asarray(target, np.float64)
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    u, d, vt = np.linalg.svd(b.T @ a / len(src))
    flip = np.diag([1.0, 1.0, np.sign(np.linalg.det(u) * np.linalg.det(vt))])
    rotation = u @ flip @ vt
    scale = float(np.trace(np.diag(d) @ flip) / ((a * a).sum() / len(src)))
    out = np.eye(4)
    out[:3, :3] = scale * rotation
    out[:3, 3] = mu_d - scale * rotation @ mu_s
    return out


def refine_similarity(points: np.ndarray, reference: np.ndarray, initial: np.ndarray, max_distance: float,
                      iterations: int = 20, samples: int = 100_000, seed: int = 0) -> np.ndarray:
    """``initial`` (4, 4) refined by trimmed point-to-point ICP with a similarity: ``points`` (N, 3) are
    mapped, matched to their nearest ``reference`` (M, 3) point, pairs farther than ``max_distance``
    dropped, and the similarity of the pairs (:func:`umeyama`) composed in, ``iterations`` times.
    Camera poses fix an SfM model only as well as its few centres are placed; this is the refinement
    Tanks and Temples' evaluation applies before it scores a cloud."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(seed)
    pts = np.asarray(points, np.float64)
    if len(pts) > samples:
        pts = pts[rng.choice(len(pts), samples, replace=False)]
    tree = cKDTree(np.asarray(reference, np.float64))
    current = np.asarray(initial, np.float64).copy()
    for _ in range(iterations):
        moved = pts @ current[:3, :3].T + current[:3, 3]
        dist, idx = tree.query(moved, k=1, distance_upper_bound=max_distance, workers=-1)
        near = np.isfinite(dist)
        if near.sum() < 3:
            break
        step = umeyama(moved[near], tree.data[idx[near]])
        current = step @ current
        if np.abs(step - np.eye(4)).max() < 1e-9:
            break
    return current


__all__ = ["camera_center", "similarity_from_cameras", "umeyama", "refine_similarity"]
