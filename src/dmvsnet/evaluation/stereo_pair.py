"""A real calibrated stereo pair as a 2-view MVS scene, judged against its true depth and beside a
classical matcher (OpenCV's semi-global matching) on the same grid.

The pair is Middlebury 2014's *motorcycle* at quarter resolution, as scikit-image ships it
(``skimage.data.stereo_motorcycle()``, 741x500, with the true left disparity). Its calibration, from
the data set: f = 994.978 px, principal point (311.193, 254.877) in the left view, the right view's
principal point ``doffs`` = 31.086 px further right, baseline 193.001 mm; depth Z = f B / (d + doffs).
Evaluation data only: never a training texture.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Tuple

import cv2
import numpy as np

from dmvsnet.evaluation.depth_metrics import depth_stats
from dmvsnet.evaluation.rectified_sgbm import sgbm_disparity
from dmvsnet.geometry.camera import scaled_intrinsics
from dmvsnet.io import write_cam, write_pair
from dmvsnet.io.cams import CamFile
from dmvsnet.io.pair import ViewPair


@dataclass(frozen=True)
class StereoCalibration:
    """A rectified pair: focal length, left principal point, ``doffs`` = cx_right - cx_left (pixels),
    baseline (scene units)."""

    focal: float
    cx: float
    cy: float
    doffs: float
    baseline: float

    def depth(self, disparity: np.ndarray) -> np.ndarray:
        """Depth (H, W) float32 of a left disparity map; 0 where it is invalid."""
        d = np.asarray(disparity, np.float64)
        ok = np.isfinite(d) & (d + self.doffs > 0) & (d > 0)
        z = np.zeros(d.shape, np.float32)
        z[ok] = self.focal * self.baseline / (d[ok] + self.doffs)
        return z

    @property
    def left_intrinsic(self) -> np.ndarray:
        """K (3, 3) float64 of the left view."""
        return np.array([[self.focal, 0, self.cx], [0, self.focal, self.cy], [0, 0, 1.0]])

    def cams(self, depth_min: float, depth_max: float, num_depth: int = 192) -> Tuple[CamFile, CamFile]:
        """Cam files of the left (world frame) and right view with the given depth range."""
        k0 = self.left_intrinsic
        k1 = k0.copy()
        k1[0, 2] += self.doffs
        e1 = np.eye(4)
        e1[0, 3] = -self.baseline  # the right camera sits at +baseline along the left camera's x
        interval = (depth_max - depth_min) / (num_depth - 1)
        return CamFile(np.eye(4), k0, depth_min, interval), CamFile(e1, k1, depth_min, interval)


MOTORCYCLE = StereoCalibration(focal=994.978, cx=311.193, cy=254.877, doffs=31.086, baseline=193.001)


def motorcycle() -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(left, right) uint8 RGB (500, 741, 3) and the true left depth (500, 741) in mm (0: unknown)."""
    import skimage.data

    left, right, disparity = skimage.data.stereo_motorcycle()
    return left, right, MOTORCYCLE.depth(disparity)


def write_pair_scene(folder: Path, left: np.ndarray, right: np.ndarray, calib: StereoCalibration,
                     depth_range: Tuple[float, float]) -> Path:
    """An MVSNet scene folder (images/, cams/, pair.txt) of the pair, each view the other's source."""
    (folder / "images").mkdir(parents=True, exist_ok=True)
    (folder / "cams").mkdir(parents=True, exist_ok=True)
    for v, (image, cam) in enumerate(zip((left, right), calib.cams(*depth_range))):
        cv2.imwrite(str(folder / "images" / f"{v:08d}.png"), np.ascontiguousarray(image[..., ::-1]))
        write_cam(folder / "cams" / f"{v:08d}_cam.txt", cam)
    write_pair(folder / "pair.txt", [ViewPair(0, [1], [1.0]), ViewPair(1, [0], [1.0])])
    return folder


def sgbm_depth(left: np.ndarray, right: np.ndarray, calib: StereoCalibration, block: int = 5,
               max_disparity: int = 96) -> np.ndarray:
    """Depth (H, W) float32 of the left view by OpenCV's StereoSGBM (HH mode); 0 where it finds none."""
    return calib.depth(sgbm_disparity(left, right, 0, max_disparity, block))


def scaled(calib: StereoCalibration, sx: float, sy: float) -> StereoCalibration:
    """The calibration of the pair resized by (sx, sy) with the intrinsics scaled as the predictor does
    (:func:`~dmvsnet.geometry.camera.scaled_intrinsics`; the one focal length is fx, so it scales by sx)."""
    k = scaled_intrinsics(calib.left_intrinsic, sx, sy)
    # doffs is a difference of x coordinates, so it scales by sx as they do; taken as (cx + doffs) sx - cx sx
    # it would round differently
    return StereoCalibration(float(k[0, 0]), float(k[0, 2]), float(k[1, 2]), calib.doffs * sx, calib.baseline)


def pair_metrics(estimate: np.ndarray, truth: np.ndarray, tolerance: float = 0.02) -> Dict[str, float]:
    """Share of true pixels within ``tolerance`` relative error (a missing estimate is a miss),
    median relative error over all true pixels (a miss counts as error 1), coverage, and the
    saddle-cell and one-sided ratios over the cells where both maps are valid
    (:func:`~dmvsnet.evaluation.depth_metrics.depth_stats`).

    Args:
        estimate, truth: ``(H, W)`` depth; an estimate that is not finite or not positive is none, a
            true depth of 0 is unknown.
    """
    valid = truth > 0
    estimated = np.isfinite(estimate) & (estimate > 0)
    stats = depth_stats(estimate, truth, valid, (tolerance,), relative=True, estimated=estimated)
    with np.errstate(invalid="ignore"):  # (a missing estimate's error is replaced by 1)
        rel = np.where(estimated[valid], np.abs(estimate[valid] - truth[valid]) / truth[valid], 1.0)
    return {"within": stats.share_under(tolerance), "median_rel": float(np.median(rel)),
            "coverage": (stats.pixels - stats.missing) / stats.pixels, "saddle_ratio": stats.saddle_ratio,
            "one_sided_ratio": stats.one_sided_ratio}


__all__ = ["StereoCalibration", "MOTORCYCLE", "motorcycle", "write_pair_scene", "sgbm_depth", "scaled",
           "pair_metrics"]
