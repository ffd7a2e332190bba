"""The principal point refined after mapping, and kept only where it holds.

COLMAP keeps each camera's principal point at the image centre: over a wide, varied set of photos
refining it is ill-posed (it trades against the rotations and drifts far). But a principal point a
percent or two off the centre, which cropped or stabilised photos and rendered views have, bends
every depth map when it is held at the centre. So once the model is built, one more bundle
adjustment refines it, and the result is kept only where every camera's principal point stays within
``max_offset`` of the centre (a fraction of the image size) and the reprojection error drops; a fit
that runs further is the ill-posed one, and the model is left as it was.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import List, Tuple

import pycolmap

from dmvsnet.sfm.colmap_logging import colmap_logging

log = logging.getLogger(__name__)

MAX_OFFSET = 0.03  # of the image's width / height


@dataclass(frozen=True)
class PrincipalPointFit:
    """``kept``: whether the model now holds the refined principal points; ``offsets``: each camera's
    refined principal point from the image centre, as fractions of its width and height; the mean
    reprojection errors (pixels) before and after."""

    kept: bool
    offsets: List[Tuple[float, float]]
    error_before: float
    error_after: float

    def describe(self) -> str:
        worst = max((max(abs(x), abs(y)) for x, y in self.offsets), default=0.0)
        if self.kept:
            return (f"principal point refined: up to {100 * worst:.1f} % of the image from its centre, "
                    f"reprojection error {self.error_before:.3f} -> {self.error_after:.3f} px")
        return (f"principal point kept at the image centre (a refined one ran {100 * worst:.1f} % from it, "
                f"reprojection error {self.error_before:.3f} -> {self.error_after:.3f} px)")


def _principal_point_indices(camera) -> List[int]:
    return list(camera.principal_point_idxs())


def refine_principal_point(rec: pycolmap.Reconstruction, max_offset: float = MAX_OFFSET
                           ) -> Tuple[pycolmap.Reconstruction, PrincipalPointFit]:
    """Refine every camera's principal point (with focal length, distortion, poses and points) in one
    bundle adjustment of a copy of ``rec``: ``(the copy where it holds, else rec; the fit)``."""
    rec.update_point_3d_errors()  # (the stored errors are those of the last adjustment)
    before = rec.compute_mean_reprojection_error()
    trial = pycolmap.Reconstruction(rec)
    options = pycolmap.BundleAdjustmentOptions()
    options.refine_principal_point = True
    options.print_summary = False
    with colmap_logging(log):
        pycolmap.bundle_adjustment(trial, options)
    trial.update_point_3d_errors()
    after = trial.compute_mean_reprojection_error()
    offsets = []
    for cam in trial.cameras.values():
        ix, iy = _principal_point_indices(cam)
        offsets.append((float(cam.params[ix]) / cam.width - 0.5, float(cam.params[iy]) / cam.height - 0.5))
    kept = after < before and all(abs(x) <= max_offset and abs(y) <= max_offset for x, y in offsets)
    fit = PrincipalPointFit(kept, offsets, before, after)
    log.info("%s", fit.describe())
    return (trial if kept else rec), fit


__all__ = ["PrincipalPointFit", "refine_principal_point", "MAX_OFFSET"]
