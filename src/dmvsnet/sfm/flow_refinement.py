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
4. with ``rounds`` over 1, steps 2-3 are done again from the fitted cameras, the correspondences left
   out chosen anew under them: the first choice, made under COLMAP's cameras, leaves out true
   correspondences those cameras put over ``max_error`` off (one fit by default: ``FIT_ROUNDS``);
5. the sparse points are fitted again to the new cameras, and the refined cameras are kept only where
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

import numpy as np
import pycolmap

from dmvsnet.sfm.colmap_logging import colmap_logging
from dmvsnet.sfm.epipolar_fit import CameraSet, fit_cameras, pair_residuals
from dmvsnet.sfm.flow_matches import (FlowSettings, covisible_pairs, pair_correspondences, photos_for_flow,
                                      shared_observations, sparse_observations)
from dmvsnet.sfm.focal_profile import FocalProfile, focal_profile

log = logging.getLogger(__name__)

Pair = Tuple[int, int]

# A refined focal length is refused beyond this change: a bound on what is plausible, not a prior. On
# rendered sweeps without EXIF COLMAP's focal length was off by up to 20 % where the dense tracks put it
# within 3 % of the truth (docs/photos.md), so a tighter bound threw the better cameras away.
MAX_FOCAL_CHANGE = 0.25
# Fits in all, each after the correspondences were chosen again under the cameras of the last (step 4 of
# the module doc). From a start that put 40 % of exact tracks over max_error, two fits recover the
# cameras where one does not (tests); on rendered sweeps a second fit moved what the cameras allow by
# +0.11, -0.00 and -0.13 (docs/runs/photo-path-cameras.md): there the tracks' own errors, not the
# choice, limit the fit.
FIT_ROUNDS = 1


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
    focal: Optional[FocalProfile] = None

    def describe(self) -> str:
        if not self.matches:
            return f"cameras not refined on dense correspondences ({self.reason})"
        change = ", ".join(f"{a:.1f} -> {b:.1f} px" for a, b in zip(self.focal_before, self.focal_after))
        verdict = "refined" if self.kept else f"kept as built ({self.reason})"
        dropped = ("; the lens distortion dropped: the dense tracks fit a camera without it as well"
                   if self.distortion_dropped else "")
        return (f"cameras {verdict} on {self.matches} correspondences tracked by optical flow in "
                f"{self.pairs} pairs: median epipolar (Sampson) distance {self.error_before:.3f} -> "
                f"{self.error_after:.3f} px, focal length {change}{dropped}"
                + (f"; {self.focal.describe()}" if self.focal is not None else ""))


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
    observed = sparse_observations(rec, image_ids)
    pairs = covisible_pairs([set(o) for o in observed], per_photo)
    if not pairs:
        return Tracks(image_ids, {})
    shared = {(a, b): shared_observations(observed, a, b) for a, b in pairs}
    grays, factor = photos_for_flow([photos_dir / rec.images[i].name for i in image_ids], settings.max_size)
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


def _inliers(cameras: CameraSet, x: np.ndarray, matches, max_error: float, share: int) -> Dict:
    """The correspondences within ``max_error`` of their epipolar geometry under ``cameras`` moved by
    ``x``, at most ``share`` a pair (drawn at random, the same draw each time), pairs with 8 or more."""
    residuals = pair_residuals(cameras, x, matches)
    start, kept, draw = 0, {}, np.random.default_rng(0)
    for pair, (points_a, points_b) in matches.items():
        inlier = np.flatnonzero(np.abs(residuals[start:start + len(points_a)]) < max_error)
        start += len(points_a)
        if len(inlier) > share:
            inlier = np.sort(draw.choice(inlier, share, replace=False))
        if len(inlier) >= 8:
            kept[pair] = (points_a[inlier], points_b[inlier])
    return kept


def refine_on_tracks(rec: pycolmap.Reconstruction, tracks: Tracks, max_error: float = 2.0,
                     max_focal_change: float = MAX_FOCAL_CHANGE, max_matches: int = 200_000,
                     rounds: int = FIT_ROUNDS) -> Tuple[pycolmap.Reconstruction, FlowRefinement]:
    """``(model, what was done)``: ``rec`` with its cameras fitted to ``tracks`` where that holds (a copy;
    ``rec`` itself is not changed), else ``rec``. At most ``max_matches`` correspondences in all are
    fitted (each pair's share drawn at random), in ``rounds`` fits (module doc, step 4). Cameras with
    lens distortion keep it and their focal length; their tracks are fitted with the distortion taken
    out. The distances before and after are medians over the first round's correspondences."""
    if len(tracks.image_ids) < 3:
        return rec, FlowRefinement(False, "fewer than 3 photos placed")
    if not tracks.matches:
        return rec, FlowRefinement(False, "no photos share enough points")
    matches = _undistorted(rec, tracks)
    camera_ids, cameras = _model_cameras(rec, tracks.image_ids)
    share = max(500, max_matches // len(matches))
    first = _inliers(cameras, np.zeros(cameras.size), matches, max_error, share)
    count = sum(len(m[0]) for m in first.values())
    focal_before = tuple(float(k[0, 0]) for k in cameras.calibrations)
    if count < 100:
        return rec, FlowRefinement(False, f"only {count} correspondences", len(first), count)
    error_before = float(np.median(np.abs(pair_residuals(cameras, np.zeros(cameras.size), first))))
    began = time.perf_counter()
    fitted, last = cameras, first
    for round_ in range(rounds):
        if round_:
            last = _inliers(fitted, np.zeros(fitted.size), matches, max_error, share)
        fitted = fitted.at(fit_cameras(fitted, last))
    log.info("flow refinement: %d correspondences fitted in %d rounds in %.1f s", count, rounds,
             time.perf_counter() - began)
    error_after = float(np.median(np.abs(pair_residuals(fitted, np.zeros(fitted.size), first))))
    focal_after = tuple(float(k[0, 0]) for k in fitted.calibrations)
    change = max(abs(a / b - 1) for a, b in zip(focal_after, focal_before))
    summary = dict(pairs=len(first), matches=count, error_before=error_before, error_after=error_after,
                   focal_before=focal_before, focal_after=focal_after)
    reason = ("the epipolar distance did not fall" if not error_after < error_before else
              f"the focal length moved {100 * change:.1f} %" if change > max_focal_change else "")
    kept = not reason
    # how well the photos pin the focal length of the cameras kept down (focal_profile)
    profile = focal_profile(fitted if kept else cameras, last if kept else first,
                            exif=all(rec.cameras[c].has_prior_focal_length for c in camera_ids))
    if profile is not None and not profile.determined:
        log.warning("%s", profile.describe())
    if not kept:
        return rec, FlowRefinement(False, reason, focal=profile, **summary)
    refined = copy.deepcopy(rec)
    _write_back(refined, camera_ids, tracks.image_ids, fitted, np.zeros(fitted.size))
    return refined, FlowRefinement(True, "", focal=profile, **summary)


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


__all__ = ["FlowRefinement", "Tracks", "track_model", "refine_on_tracks", "refine_either", "refine_with_flow",
           "MAX_FOCAL_CHANGE"]
