"""The epipolar fit of many cameras to dense correspondences: the Sampson distance, the cameras moved
by a parameter vector, and the robust least squares that fits them (used by
:mod:`dmvsnet.sfm.flow_refinement` and :mod:`dmvsnet.sfm.focal_profile`)."""
from __future__ import annotations

import logging
from typing import Dict, List, Sequence, Tuple

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix
from scipy.spatial.transform import Rotation

log = logging.getLogger(__name__)

Pair = Tuple[int, int]


def sampson_distance(k_a: np.ndarray, k_b: np.ndarray, b_from_a: np.ndarray, translation: np.ndarray,
                     points_a: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """First-order distance (pixels) of each correspondence to the pair's epipolar geometry.

    Args:
        k_a, k_b: ``(3, 3)`` calibrations (COLMAP pixel convention); b_from_a ``(3, 3)`` rotation and
            ``translation`` ``(3,)`` taking camera a's coordinates to camera b's (only its direction
            counts); points_a, points_b: ``(N, 2)`` pixel positions.
    Returns:
        ``(N,)`` signed distances: ``x_b^T F x_a / sqrt((F x_a)_1^2 + (F x_a)_2^2 + (F^T x_b)_1^2 +
        (F^T x_b)_2^2)``, F the fundamental matrix.
    """
    t = translation / max(np.linalg.norm(translation), 1e-300)
    cross = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    fundamental = np.linalg.inv(k_b).T @ cross @ b_from_a @ np.linalg.inv(k_a)
    xa = np.column_stack([points_a, np.ones(len(points_a))])
    xb = np.column_stack([points_b, np.ones(len(points_b))])
    fxa, ftxb = xa @ fundamental.T, xb @ fundamental
    denominator = np.sqrt(fxa[:, 0] ** 2 + fxa[:, 1] ** 2 + ftxb[:, 0] ** 2 + ftxb[:, 1] ** 2)
    return (xb * fxa).sum(1) / np.maximum(denominator, 1e-300)


class CameraSet:
    """Rotations ``(N, 3, 3)`` (camera from world), centres ``(N, 3)`` and calibrations ``(C, 3, 3)`` with
    each photo's camera index, moved by a parameter vector: per photo a rotation vector (left-multiplied)
    and a centre step in units of the typical baseline, per refined camera a log focal change."""

    def __init__(self, rotations, centres, calibrations, camera_of, refine_focal: Sequence[bool]):
        self.rotations, self.centres = np.asarray(rotations, float), np.asarray(centres, float)
        self.calibrations = np.asarray(calibrations, float)
        self.camera_of = list(camera_of)
        self.focal_index = {c: i for i, c in enumerate(c for c, r in enumerate(refine_focal) if r)}
        spread = np.linalg.norm(self.centres - self.centres.mean(0), axis=1)
        self.unit = float(np.median(spread)) or 1.0
        self.size = 6 * len(self.rotations) + len(self.focal_index)

    def moved(self, x: np.ndarray):
        n = len(self.rotations)
        steps = x[:6 * n].reshape(n, 6)
        rotations = Rotation.from_rotvec(steps[:, :3]).as_matrix() @ self.rotations
        centres = self.centres + steps[:, 3:] * self.unit
        calibrations = self.calibrations.copy()
        for camera, i in self.focal_index.items():
            calibrations[camera, 0, 0] *= np.exp(x[6 * n + i])
            calibrations[camera, 1, 1] *= np.exp(x[6 * n + i])
        return rotations, centres, calibrations

    def at(self, x: np.ndarray) -> "CameraSet":
        """The cameras moved by ``x`` as a new set (the same focal lengths refined): a new start."""
        return CameraSet(*self.moved(x), self.camera_of,
                         [c in self.focal_index for c in range(len(self.calibrations))])

    def columns(self, photo: int) -> List[int]:
        """The parameters a photo's residuals depend on."""
        own = list(range(6 * photo, 6 * photo + 6))
        camera = self.camera_of[photo]
        if camera in self.focal_index:
            own.append(6 * len(self.rotations) + self.focal_index[camera])
        return own


def pair_residuals(cameras: CameraSet, x: np.ndarray, matches: Dict[Pair, Tuple[np.ndarray, np.ndarray]]
                   ) -> np.ndarray:
    """Sampson distances of every pair's correspondences under the cameras moved by ``x``, concatenated
    in the order of ``matches``."""
    rotations, centres, calibrations = cameras.moved(x)
    out = []
    for (a, b), (points_a, points_b) in matches.items():
        b_from_a = rotations[b] @ rotations[a].T
        translation = rotations[b] @ (centres[a] - centres[b])
        out.append(sampson_distance(calibrations[cameras.camera_of[a]], calibrations[cameras.camera_of[b]],
                                    b_from_a, translation, points_a, points_b))
    return np.concatenate(out) if out else np.zeros(0)


# Robust least squares: soft L1 (quadratic up to SCALE pixels, linear beyond). Tracks that slid along an
# edge or across an occlusion survive the 2-pixel outlier cut; a squared loss lets them pull the cameras
# (on three rendered sweeps the camera-limited depth within 2 % rose 0.19 -> 0.33 with it, 0.19 -> 0.55
# with this one, docs/photos.md).
LOSS, SCALE = "soft_l1", 0.15


def fit_cameras(cameras: CameraSet, matches: Dict[Pair, Tuple[np.ndarray, np.ndarray]],
                max_evaluations: int = 50) -> np.ndarray:
    """The parameter vector minimising the robust (:data:`LOSS`) Sampson distances, with photo 0's pose
    and one centre coordinate of photo 1 (its largest offset from photo 0) held: the gauge of a model
    known up to a similarity."""
    free = np.ones(cameras.size, bool)
    free[:6] = False
    offset = cameras.centres[1] - cameras.centres[0]
    free[6 + 3 + int(np.argmax(np.abs(offset)))] = False
    rows = sum(len(m[0]) for m in matches.values())
    sparsity = lil_matrix((rows, cameras.size), dtype=np.int8)
    start = 0
    for (a, b), (points_a, _) in matches.items():
        stop = start + len(points_a)
        for column in cameras.columns(a) + cameras.columns(b):
            sparsity[start:stop, column] = 1
        start = stop
    full = np.zeros(cameras.size)

    def residuals(z: np.ndarray) -> np.ndarray:
        x = full.copy()
        x[free] = z
        return pair_residuals(cameras, x, matches)

    solution = least_squares(residuals, np.zeros(int(free.sum())), jac_sparsity=sparsity.tocsc()[:, free],
                             method="trf", x_scale="jac", max_nfev=max_evaluations, loss=LOSS,
                             f_scale=SCALE)
    log.info("fit: %s (%d evaluations)", solution.message, solution.nfev)
    full[free] = solution.x
    return full


__all__ = ["sampson_distance", "CameraSet", "pair_residuals", "LOSS", "SCALE", "fit_cameras"]
