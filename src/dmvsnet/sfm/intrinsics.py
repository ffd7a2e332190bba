"""The cameras' intrinsics refined once the model is built, each change kept only where it holds.

COLMAP keeps each camera's principal point at the image centre: over a wide, varied set of photos
refining it is ill-posed (it trades against the rotations and drifts far). But a principal point a
percent or two off the centre, which cropped or stabilised photos and rendered views have, bends
every depth map when it is held at the centre, and bundle adjustment then makes up for it with the
focal length and a radial distortion the lens does not have. So once the model is built:

1. one bundle adjustment refines the principal points with everything else; the result is kept where
   every principal point stays within ``max_offset`` of the centre (a fraction of the image size)
   and the reprojection error drops (a fit that runs further is the ill-posed one);
2. a second one holds the distortion at zero; the distortion-free cameras are kept where the
   distortion lowered the reprojection error by less than ``distortion_gain`` (relative): a
   parameter that buys nothing is one the focal length trades against (models without distortion
   parameters skip this).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import List, Tuple

import pycolmap

from dmvsnet.sfm.colmap_logging import colmap_logging

log = logging.getLogger(__name__)

MAX_OFFSET = 0.03  # of the image's width / height
DISTORTION_GAIN = 0.01  # the share of the reprojection error a distortion must remove to be kept


@dataclass(frozen=True)
class IntrinsicsFit:
    """What :func:`refine_intrinsics` kept: ``principal_point`` (refined), ``distortion`` (False: held
    at zero); ``offsets``: each camera's refined principal point from the image centre, as fractions
    of its width and height; mean reprojection errors (pixels): of the model as built, with the
    principal point refined, and with the distortion held at zero too."""

    principal_point: bool
    distortion: bool
    offsets: List[Tuple[float, float]]
    error_built: float
    error_refined: float
    error_no_distortion: float

    def describe(self) -> str:
        worst = max((max(abs(x), abs(y)) for x, y in self.offsets), default=0.0)
        pp = (f"principal point refined (up to {100 * worst:.1f} % of the image from its centre)"
              if self.principal_point else
              f"principal point kept at the image centre (a refined one ran {100 * worst:.1f} % from it)")
        dist = ("radial distortion estimated" if self.distortion else
                "no radial distortion (it lowered the reprojection error by under "
                f"{100 * DISTORTION_GAIN:g} %)")
        return (f"{pp}; {dist}; reprojection error {self.error_built:.3f} px as built, "
                f"{self.error_refined:.3f} refined, {self.error_no_distortion:.3f} without distortion")


def _adjusted(rec: pycolmap.Reconstruction, principal_point: bool, distortion: bool
              ) -> Tuple[pycolmap.Reconstruction, float]:
    """A copy of ``rec`` after one bundle adjustment, and its mean reprojection error."""
    out = pycolmap.Reconstruction(rec)
    if not distortion:
        for cam in out.cameras.values():
            params = cam.params.copy()
            params[list(cam.extra_params_idxs())] = 0.0
            cam.params = params
    options = pycolmap.BundleAdjustmentOptions()
    options.refine_principal_point = principal_point
    options.refine_extra_params = distortion
    options.print_summary = False
    with colmap_logging(log):
        pycolmap.bundle_adjustment(out, options)
    out.update_point_3d_errors()
    return out, out.compute_mean_reprojection_error()


def _offsets(rec: pycolmap.Reconstruction) -> List[Tuple[float, float]]:
    out = []
    for cam in rec.cameras.values():
        ix, iy = cam.principal_point_idxs()
        out.append((float(cam.params[ix]) / cam.width - 0.5, float(cam.params[iy]) / cam.height - 0.5))
    return out


def refine_intrinsics(rec: pycolmap.Reconstruction, max_offset: float = MAX_OFFSET,
                      distortion_gain: float = DISTORTION_GAIN
                      ) -> Tuple[pycolmap.Reconstruction, IntrinsicsFit]:
    """``(the model with what holds of the refinements, the fit)``; ``rec`` itself is not changed
    (module doc). ``max_offset`` 0 keeps the principal points at the centre, ``distortion_gain`` 0
    the distortion as estimated."""
    rec.update_point_3d_errors()  # (the stored errors are those of the last adjustment)
    built = rec.compute_mean_reprojection_error()
    refined, error = rec, built
    offsets = _offsets(rec)
    keep_pp = False
    if max_offset > 0:
        trial, trial_error = _adjusted(rec, principal_point=True, distortion=True)
        offsets = _offsets(trial)
        keep_pp = trial_error < built and all(abs(x) <= max_offset and abs(y) <= max_offset
                                              for x, y in offsets)
        if keep_pp:
            refined, error = trial, trial_error
    has_distortion = any(len(list(cam.extra_params_idxs())) for cam in rec.cameras.values())
    if distortion_gain <= 0:  # (0: the distortion is kept as estimated, unchecked)
        fit = IntrinsicsFit(keep_pp, has_distortion, offsets, built, error, error)
        log.info("%s", fit.describe())
        return refined, fit
    plain, plain_error = (_adjusted(refined, principal_point=keep_pp, distortion=False) if has_distortion
                          else (refined, error))
    keep_distortion = has_distortion and plain_error > error * (1 + distortion_gain)
    fit = IntrinsicsFit(keep_pp, keep_distortion, offsets, built, error, plain_error)
    log.info("%s", fit.describe())
    return (refined if keep_distortion or not has_distortion else plain), fit


def without_distortion(rec: pycolmap.Reconstruction, principal_point: bool) -> pycolmap.Reconstruction:
    """A copy of ``rec`` with every lens distortion held at zero, adjusted again (focal lengths free;
    principal points too where ``principal_point``)."""
    return _adjusted(rec, principal_point=principal_point, distortion=False)[0]


__all__ = ["IntrinsicsFit", "refine_intrinsics", "without_distortion", "MAX_OFFSET", "DISTORTION_GAIN"]
