"""The cameras refined on dense correspondences, for photos a small step apart.

With photos a few percent of the distance to the subject apart, the bundle adjustment of a few
thousand SIFT observations is nearly flat along a direction that bends every depth map: on rendered
hand-held sweeps the true cameras reproject COLMAP's tracks as well as COLMAP's own cameras do
(median 0.48 px against 0.49), while depth triangulated with COLMAP's cameras is off by several
percent (docs/photos.md). More observations pin that direction down. So, once the model is built:

1. each photo is paired with the photos it shares the most sparse points with;
2. each pair gets thousands of correspondences from corners tracked by optical flow
   (:mod:`dmvsnet.sfm.flow_matches`), those more than ``max_error`` pixels off their epipolar lines
   under the starting cameras left out;
3. the rotations and centres (all but the first photo's; one coordinate of the second centre holds the
   scale) and, for distortion-free cameras, the focal lengths are fitted by least squares of the Sampson
   distance (:func:`sampson_distance`), the first-order distance of a correspondence to its epipolar
   geometry, which needs no 3-D points;
4. the sparse points are fitted again to the new cameras, and the refined cameras are kept only where
   the correspondences' median Sampson distance fell and no focal length moved more than
   ``max_focal_change``.
"""
from __future__ import annotations

import copy
import dataclasses
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np
import pycolmap
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix
from scipy.spatial.transform import Rotation

from dmvsnet.sfm.colmap_logging import colmap_logging
from dmvsnet.sfm.flow_matches import FlowSettings, covisible_pairs, pair_correspondences, shrink_for_flow

log = logging.getLogger(__name__)

Pair = Tuple[int, int]

# A refined focal length is refused beyond this change: a bound on what is plausible, not a prior. On
# rendered sweeps without EXIF COLMAP's focal length was off by up to 20 % where the dense tracks put it
# within 3 % of the truth (docs/photos.md), so a tighter bound threw the better cameras away.
MAX_FOCAL_CHANGE = 0.25


@dataclass(frozen=True)
class FlowRefinement:
    """What :func:`refine_with_flow` did: ``kept`` (the refined cameras replaced the model's) and why
    (``reason``); pairs and correspondences used; the correspondences' median Sampson distance (pixels)
    under the cameras before and after; each camera's focal length before and after."""

    kept: bool
    reason: str
    pairs: int = 0
    matches: int = 0
    error_before: float = float("nan")
    error_after: float = float("nan")
    focal_before: Tuple[float, ...] = ()
    focal_after: Tuple[float, ...] = ()
    distortion_dropped: bool = False

    def describe(self) -> str:
        if not self.matches:
            return f"cameras not refined on dense correspondences ({self.reason})"
        change = ", ".join(f"{a:.1f} -> {b:.1f} px" for a, b in zip(self.focal_before, self.focal_after))
        verdict = "refined" if self.kept else f"kept as built ({self.reason})"
        dropped = ("; the lens distortion dropped: the dense tracks fit a camera without it as well"
                   if self.distortion_dropped else "")
        return (f"cameras {verdict} on {self.matches} correspondences tracked by optical flow in "
                f"{self.pairs} pairs: median epipolar (Sampson) distance {self.error_before:.3f} -> "
                f"{self.error_after:.3f} px, focal length {change}{dropped}")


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


def _model_cameras(rec: pycolmap.Reconstruction, image_ids: Sequence[int]):
    camera_ids = sorted({rec.images[i].camera_id for i in image_ids})
    index = {c: k for k, c in enumerate(camera_ids)}
    rotations, centres = [], []
    for i in image_ids:
        pose = rec.images[i].cam_from_world().matrix()
        rotations.append(pose[:, :3])
        centres.append(-pose[:, :3].T @ pose[:, 3])
    calibrations = [rec.cameras[c].calibration_matrix() for c in camera_ids]
    # (a focal length is fitted only where no distortion is applied: the correspondences are in pixels)
    distortion_free = [not np.any(np.asarray(rec.cameras[c].params)[rec.cameras[c].extra_params_idxs()])
                       for c in camera_ids]
    camera_of = [index[rec.images[i].camera_id] for i in image_ids]
    return camera_ids, CameraSet(rotations, centres, calibrations, camera_of, distortion_free)


def _shared_observations(rec: pycolmap.Reconstruction, image_ids: Sequence[int], pairs: Sequence[Pair]):
    by_point = [{p.point3D_id: p.xy for p in rec.images[i].points2D if p.has_point3D()} for i in image_ids]
    shared = {}
    for a, b in pairs:
        common = sorted(by_point[a].keys() & by_point[b].keys())
        shared[(a, b)] = (np.array([by_point[a][p] for p in common]).reshape(-1, 2),
                          np.array([by_point[b][p] for p in common]).reshape(-1, 2))
    return [set(p) for p in by_point], shared


def _write_back(rec, camera_ids, image_ids, cameras: CameraSet, x: np.ndarray) -> None:
    rotations, centres, calibrations = cameras.moved(x)
    for k, i in enumerate(image_ids):
        pose = pycolmap.Rigid3d(pycolmap.Rotation3d(rotations[k]), -rotations[k] @ centres[k])
        rec.frames[rec.images[i].frame_id].rig_from_world = pose
    for k, c in enumerate(camera_ids):
        if k in cameras.focal_index:
            camera = rec.cameras[c]
            params = np.array(camera.params)
            params[camera.focal_length_idxs()] = calibrations[k, 0, 0]
            camera.params = params
    # the sparse points follow the cameras (they set each view's depth range)
    options = pycolmap.BundleAdjustmentOptions()
    config = pycolmap.BundleAdjustmentConfig()
    for i in image_ids:
        config.add_image(i)
        config.set_constant_rig_from_world_pose(rec.images[i].frame_id)
    for c in camera_ids:
        config.set_constant_cam_intrinsics(c)
    with colmap_logging(log):
        pycolmap.create_default_bundle_adjuster(options, config, rec).solve()


@dataclass
class Tracks:
    """Dense correspondences of a model's photo pairs: ``image_ids`` (the placed photos, in the order
    the pair indices refer to) and, per pair of indices, ``(points_a, points_b)`` ``(N, 2)`` pixels."""

    image_ids: List[int]
    matches: Dict[Pair, Tuple[np.ndarray, np.ndarray]]


def track_model(rec: pycolmap.Reconstruction, photos_dir, settings: FlowSettings = FlowSettings(),
                per_photo: int = 4, max_matches: int = 200_000) -> Tracks:
    """Corners tracked by optical flow between each placed photo and the ``per_photo`` photos it shares
    most sparse points with; ``None`` matches where fewer than 3 photos are placed or none share points.
    The corners tracked per photo are cut to about what ``max_matches`` fitted correspondences take
    (about half survive the checks): some 3 x max_matches tracks in all, whatever the photo count."""
    photos_dir = Path(photos_dir)
    image_ids = sorted(i for i, im in rec.images.items() if im.has_pose)
    if len(image_ids) < 3:
        return Tracks(image_ids, {})
    observed, _ = _shared_observations(rec, image_ids, [])
    pairs = covisible_pairs(observed, per_photo)
    if not pairs:
        return Tracks(image_ids, {})
    _, shared = _shared_observations(rec, image_ids, pairs)
    grays, factor = [], 1.0
    for i in image_ids:
        gray = cv2.imread(str(photos_dir / rec.images[i].name), cv2.IMREAD_GRAYSCALE)
        small, factor = shrink_for_flow(gray, settings.max_size)
        grays.append(small)
    began = time.perf_counter()
    corners = min(settings.corners, max(1000, 3 * max_matches // len(pairs)))
    tracking = dataclasses.replace(settings, corners=corners)
    matches = pair_correspondences(grays, factor, pairs, shared, tracking)
    log.info("flow refinement: %d pairs tracked in %.1f s", len(matches), time.perf_counter() - began)
    return Tracks(image_ids, matches)


def _undistorted(rec: pycolmap.Reconstruction, tracks: Tracks) -> Dict[Pair, Tuple[np.ndarray, np.ndarray]]:
    """The tracks where an ideal pinhole camera of each photo's calibration would see them: a camera with
    lens distortion has it taken out (its distortion held as estimated), others are as tracked."""
    def ideal(image_id: int, points: np.ndarray) -> np.ndarray:
        camera = rec.cameras[rec.images[image_id].camera_id]
        if not np.any(np.asarray(camera.params)[list(camera.extra_params_idxs())]):
            return points
        normalised = camera.cam_from_img(np.asarray(points, np.float64))
        k = camera.calibration_matrix()
        return normalised * np.diag(k)[:2] + k[:2, 2]

    ids = tracks.image_ids
    return {(a, b): (ideal(ids[a], pa), ideal(ids[b], pb)) for (a, b), (pa, pb) in tracks.matches.items()}


def refine_on_tracks(rec: pycolmap.Reconstruction, tracks: Tracks, max_error: float = 2.0,
                     max_focal_change: float = MAX_FOCAL_CHANGE, max_matches: int = 200_000
                     ) -> Tuple[pycolmap.Reconstruction, FlowRefinement]:
    """``(model, what was done)``: ``rec`` with its cameras fitted to ``tracks`` where that holds (a copy;
    ``rec`` itself is not changed), else ``rec``. At most ``max_matches`` correspondences in all are
    fitted (each pair's share drawn at random). Cameras with lens distortion keep it and their focal
    length; their tracks are fitted with the distortion taken out."""
    if len(tracks.image_ids) < 3:
        return rec, FlowRefinement(False, "fewer than 3 photos placed")
    if not tracks.matches:
        return rec, FlowRefinement(False, "no photos share enough points")
    matches = _undistorted(rec, tracks)
    camera_ids, cameras = _model_cameras(rec, tracks.image_ids)
    before = pair_residuals(cameras, np.zeros(cameras.size), matches)
    start, kept_matches = 0, {}
    share = max(500, max_matches // len(matches))
    draw = np.random.default_rng(0)
    for pair, (points_a, points_b) in matches.items():  # outliers under the starting cameras
        inlier = np.flatnonzero(np.abs(before[start:start + len(points_a)]) < max_error)
        start += len(points_a)
        if len(inlier) > share:
            inlier = np.sort(draw.choice(inlier, share, replace=False))
        if len(inlier) >= 8:
            kept_matches[pair] = (points_a[inlier], points_b[inlier])
    count = sum(len(m[0]) for m in kept_matches.values())
    focal_before = tuple(float(k[0, 0]) for k in cameras.calibrations)
    if count < 100:
        return rec, FlowRefinement(False, f"only {count} correspondences", len(kept_matches), count)
    error_before = float(np.median(np.abs(pair_residuals(cameras, np.zeros(cameras.size), kept_matches))))
    began = time.perf_counter()
    x = fit_cameras(cameras, kept_matches)
    log.info("flow refinement: %d correspondences fitted in %.1f s", count, time.perf_counter() - began)
    error_after = float(np.median(np.abs(pair_residuals(cameras, x, kept_matches))))
    focal_after = tuple(float(k[0, 0]) for k in cameras.moved(x)[2])
    change = max(abs(a / b - 1) for a, b in zip(focal_after, focal_before))
    summary = dict(pairs=len(kept_matches), matches=count, error_before=error_before, error_after=error_after,
                   focal_before=focal_before, focal_after=focal_after)
    if not error_after < error_before:
        return rec, FlowRefinement(False, "the epipolar distance did not fall", **summary)
    if change > max_focal_change:
        return rec, FlowRefinement(False, f"the focal length moved {100 * change:.1f} %", **summary)
    refined = copy.deepcopy(rec)
    _write_back(refined, camera_ids, tracks.image_ids, cameras, x)
    return refined, FlowRefinement(True, "", **summary)


def refine_with_flow(rec: pycolmap.Reconstruction, photos_dir, settings: FlowSettings = FlowSettings(),
                     per_photo: int = 4, max_error: float = 2.0,
                     max_focal_change: float = MAX_FOCAL_CHANGE, max_matches: int = 200_000,
                     pinhole: Optional[pycolmap.Reconstruction] = None, distortion_gain: float = 0.01
                     ) -> Tuple[pycolmap.Reconstruction, FlowRefinement]:
    """``(model, what was done)``: :func:`track_model` then :func:`refine_on_tracks` (module doc).

    ``pinhole``: the same model without lens distortion, where ``rec`` has some. Both are fitted to
    the same tracks, and the pinhole one is taken unless the distortion lowers the fitted epipolar
    distance by at least ``distortion_gain`` (a share): a few thousand SIFT points can let a
    distortion trade against the focal length, which the dense tracks across the whole frame pin down.
    """
    tracks = track_model(rec, photos_dir, settings, per_photo, max_matches)
    return refine_either(rec, pinhole, tracks, max_error, max_focal_change, max_matches, distortion_gain)


def refine_either(rec: pycolmap.Reconstruction, pinhole: Optional[pycolmap.Reconstruction], tracks: Tracks,
                  max_error: float = 2.0, max_focal_change: float = MAX_FOCAL_CHANGE,
                  max_matches: int = 200_000, distortion_gain: float = 0.01
                  ) -> Tuple[pycolmap.Reconstruction, FlowRefinement]:
    """:func:`refine_on_tracks` of ``rec``, and of ``pinhole`` where given, the latter taken unless the
    distortion lowers the epipolar distance by ``distortion_gain`` (:func:`refine_with_flow`)."""
    refined, flow = refine_on_tracks(rec, tracks, max_error, max_focal_change, max_matches)
    if pinhole is None or not flow.matches:
        return refined, flow
    plain, plain_flow = refine_on_tracks(pinhole, tracks, max_error, max_focal_change, max_matches)
    if not plain_flow.matches:
        return refined, flow
    with_distortion = flow.error_after if flow.kept else flow.error_before
    without = plain_flow.error_after if plain_flow.kept else plain_flow.error_before
    log.info("flow refinement: epipolar distance %.3f px with the lens distortion, %.3f px without",
             with_distortion, without)
    if without <= with_distortion * (1 + distortion_gain):
        return plain, dataclasses.replace(plain_flow, distortion_dropped=True)
    return refined, flow


__all__ = ["FlowRefinement", "sampson_distance", "CameraSet", "pair_residuals", "fit_cameras", "Tracks",
           "track_model", "refine_either", "MAX_FOCAL_CHANGE", "refine_on_tracks", "refine_with_flow"]
