"""Section 3.2 / Table 1: the same depth error in three geometries, fused and evaluated alike.

From ground-truth depth ``D_g`` and an error magnitude ``|e|`` per pixel (from estimated depth maps or
a synthetic error model) three depth maps with identical absolute error are built:

* **as given**: ``D_g + sign(e) |e|`` (the estimate itself; random signs for a synthetic model);
* **one-sided**: ``D_g + |e|`` (every pixel beyond the truth);
* **saddle**: ``D_g + s(x, y) |e|`` with ``s = saddle_phase`` where ``x % 2 == y % 2`` and the opposite
  sign elsewhere. The default phase -1 puts the even-parity pixels below the truth, the pattern the
  checkerboard selection of eq. (6) produces (minimum depth where ``x % 2 == y % 2``).

Each is fused with the same fusion settings and confidences and evaluated with the DTU protocol.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Dict, List, Optional, Tuple

import cv2
import numpy as np

from dmvsnet.errors import DMVSNetError, FormatError, PathLike
from dmvsnet.evaluation.depth_eval import DepthEvalOptions, find_ground_truth, load_ground_truth
from dmvsnet.evaluation.depth_metrics import DEFAULT_THRESHOLDS, DepthStats, depth_stats
from dmvsnet.evaluation.dtu import DTUEvalOptions, DTUScanResult, evaluate_dtu_points
from dmvsnet.evaluation.dtu_assets import DTUAssets
from dmvsnet.geometry.camera import resized_intrinsics
from dmvsnet.io import ViewPair, read_cam, read_image, read_pair, read_pfm, write_ply
from dmvsnet.options import Options

if TYPE_CHECKING:  # fusion pulls in torch; imported when the experiment runs
    from dmvsnet.fusion import FusionOptions

logger = logging.getLogger(__name__)

VARIANTS = ("as given", "one-sided", "saddle")


def checkerboard_signs(shape: Tuple[int, int], phase: int = -1) -> np.ndarray:
    """(H, W) float32: ``phase`` where ``x % 2 == y % 2``, ``-phase`` elsewhere."""
    if phase not in (1, -1):
        raise ValueError("phase must be +1 or -1")
    y, x = np.mgrid[0:shape[0], 0:shape[1]]
    return np.where(x % 2 == y % 2, phase, -phase).astype(np.float32)


def geometry_variants(truth: np.ndarray, abs_error: np.ndarray, signs: np.ndarray, valid: np.ndarray,
                      saddle_phase: int = -1) -> Dict[str, np.ndarray]:
    """The three depth maps (H, W) float32 of :data:`VARIANTS`; 0 (no depth) where not ``valid``.

    Args:
        truth: (H, W) ground-truth depth; abs_error: (H, W) ``|e| >= 0``; signs: (H, W) +-1 of the
            "as given" errors; valid: (H, W) bool.
    """
    abs_error = np.abs(abs_error.astype(np.float64))
    truth = truth.astype(np.float64)
    maps = {"as given": truth + np.where(signs < 0, -1.0, 1.0) * abs_error,
            "one-sided": truth + abs_error,
            "saddle": truth + checkerboard_signs(truth.shape, saddle_phase) * abs_error}
    return {name: np.where(valid, d, 0.0).astype(np.float32) for name, d in maps.items()}


ERROR_MODELS = ("gaussian", "constant")


@dataclass
class ErrorModel:
    """Synthetic estimation error: magnitude ``|N(0, sigma)|`` (``kind='gaussian'``) or ``sigma``
    (``'constant'``), signs uniformly random; seeded per view."""

    kind: str = "gaussian"
    sigma: float = 2.0
    seed: int = 0

    def sample(self, shape: Tuple[int, int], view: int) -> Tuple[np.ndarray, np.ndarray]:
        """``(abs_error, signs)``, both (H, W)."""
        rng = np.random.default_rng([self.seed, view])
        if self.kind == "gaussian":
            magnitude = np.abs(rng.normal(0.0, self.sigma, shape))
        elif self.kind == "constant":
            magnitude = np.full(shape, float(self.sigma))
        else:
            raise DMVSNetError(f"unknown error model {self.kind!r}; choose from {', '.join(ERROR_MODELS)}")
        return magnitude, np.where(rng.random(shape) < 0.5, -1.0, 1.0)


@dataclass
class GeometryView:
    """Ground truth of one view at the size of the maps to fuse."""

    truth: np.ndarray
    valid: np.ndarray
    intrinsic: np.ndarray
    extrinsic: np.ndarray
    image: Optional[np.ndarray]
    estimate: Optional[np.ndarray] = None
    confidence: Optional[np.ndarray] = None


@dataclass
class GeometryScene:
    name: str
    views: Dict[int, GeometryView]
    pairs: List[ViewPair]


def _fit_view(cam_path: Path, image_path: Path, size: Tuple[int, int]):
    """Intrinsics scaled (rows, as the inference preprocessing does) and the image resized to ``size``."""
    cam = read_cam(cam_path)
    k = np.array(cam.intrinsic, dtype=np.float64)
    image = read_image(image_path) if image_path.is_file() else None
    if image is not None and image.shape[:2] != size:
        k = resized_intrinsics(k, image.shape[:2], size)
        image = cv2.resize(image, (size[1], size[0]), interpolation=cv2.INTER_AREA)
    return k, np.asarray(cam.extrinsic, dtype=np.float64), image


def load_geometry_scene(scene_dir: PathLike, depth_root: Optional[PathLike] = None,
                        pred_dir: Optional[PathLike] = None) -> GeometryScene:
    """Cameras, pairs and ground truth of a scene in the test layout (``scene_dir/{cams,images,pair.txt}``).

    Ground truth is looked up under ``depth_root`` (default: the scene's parent) in either layout of
    :func:`~dmvsnet.evaluation.depth_eval.find_ground_truth`. With ``pred_dir`` (a scene folder of
    ``dmvsnet predict``) the estimates and confidences are loaded too and define the map size.
    """
    scene_dir = Path(scene_dir)
    depth_root = Path(depth_root) if depth_root is not None else scene_dir.parent
    pairs = [p for p in read_pair(scene_dir / "pair.txt") if p.srcs]
    if not pairs:
        raise FormatError(scene_dir / "pair.txt", "no reference view has a source view")
    ids = sorted({v for p in pairs for v in [p.ref] + p.srcs})
    files = {v: find_ground_truth(depth_root, scene_dir.name, v) for v in ids}  # all present before reading
    views = {}
    for v in ids:
        estimate = confidence = None
        if pred_dir is not None:
            estimate = read_pfm(Path(pred_dir) / "depth_est" / f"{v:08d}.pfm")
            conf_path = Path(pred_dir) / "confidence" / f"{v:08d}.pfm"
            confidence = read_pfm(conf_path) if conf_path.is_file() else None
            if confidence is not None and confidence.shape != estimate.shape:
                raise FormatError(conf_path, f"confidence is {confidence.shape}, "
                                             f"depth map is {estimate.shape}")
        size = estimate.shape if estimate is not None else read_pfm(files[v].depth).shape
        truth, valid = load_ground_truth(files[v], size, DepthEvalOptions())
        k, e, image = _fit_view(scene_dir / "cams" / f"{v:08d}_cam.txt",
                                scene_dir / "images" / f"{v:08d}.jpg", size)
        views[v] = GeometryView(truth, valid, k, e, image, estimate, confidence)
    return GeometryScene(scene_dir.name, views, pairs)


@dataclass(frozen=True)
class DepthGeometryOptions(Options):
    """Fusion settings (identical for all variants), DTU protocol and the saddle phase (the sign of the
    error where x%2 == y%2: -1 below the truth, as the checkerboard selection of eq. 6 gives)."""

    PREFIX = "depth-geometry"

    fusion: Optional["FusionOptions"] = None  # None = FusionOptions.dtu()
    protocol: DTUEvalOptions = field(default_factory=DTUEvalOptions.dtu)
    saddle_phase: int = -1
    thresholds: Tuple[float, ...] = DEFAULT_THRESHOLDS

    def check(self) -> "DepthGeometryOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting and what it allows; return self."""
        if self.saddle_phase not in (-1, 1):
            self.fail(f"saddle_phase must be -1 or 1, got {self.saddle_phase}")
        if not self.thresholds or any(t <= 0 for t in self.thresholds):
            self.fail(f"thresholds must be positive, got {list(self.thresholds)}")
        return self

    @classmethod
    def dtu(cls) -> "DepthGeometryOptions":
        return cls()


@dataclass
class VariantResult:
    name: str
    depth: DepthStats
    dtu: DTUScanResult
    num_fused: int

    def row(self) -> dict:
        return {"variant": self.name, "depth_error": self.depth.mean_abs_error, "accuracy": self.dtu.accuracy,
                "completeness": self.dtu.completeness, "overall": self.dtu.overall,
                "saddle_ratio": self.depth.saddle_ratio, "one_sided_ratio": self.depth.one_sided_ratio,
                "fused_points": self.num_fused}


def _errors(scene: GeometryScene, model: Optional[ErrorModel]) -> Dict[int, Tuple[np.ndarray, np.ndarray]]:
    out = {}
    for v, view in scene.views.items():
        if model is not None:
            out[v] = model.sample(view.truth.shape, v)
        elif view.estimate is not None:
            e = view.estimate.astype(np.float64) - view.truth
            out[v] = (np.abs(e), np.sign(e))
        else:
            raise DMVSNetError("give estimated depth maps or a synthetic error model")
    return out


def run_depth_geometry(scene: GeometryScene, assets: DTUAssets,
                       options: Optional[DepthGeometryOptions] = None, model: Optional[ErrorModel] = None,
                       cloud_dir: Optional[PathLike] = None) -> List[VariantResult]:
    """Build, fuse and evaluate the three variants; optionally write each fused cloud as PLY."""
    from dmvsnet.fusion import FusionOptions, FusionView, fuse_views
    options = options or DepthGeometryOptions.dtu()
    fusion = options.fusion or FusionOptions.dtu()
    errors = _errors(scene, model)
    maps = {v: geometry_variants(view.truth, *errors[v], view.valid, options.saddle_phase)
            for v, view in scene.views.items()}
    results = []
    for name in VARIANTS:
        stats = None
        views = {}
        for v, view in scene.views.items():
            s = depth_stats(maps[v][name], view.truth, view.valid, options.thresholds)
            stats = s if stats is None else stats.merge(s)
            conf = view.confidence if view.confidence is not None else np.ones_like(view.truth, np.float32)
            views[v] = FusionView(maps[v][name], conf.astype(np.float32), view.image, view.intrinsic,
                                  view.extrinsic)
        cloud = fuse_views(views, scene.pairs, fusion, desc=name).cloud
        if len(cloud) == 0:
            raise DMVSNetError(f"{scene.name}: fusion of the {name} maps kept no point")
        if cloud_dir is not None:
            write_ply(Path(cloud_dir) / f"{scene.name}_{name.replace(' ', '_')}.ply",
                      cloud.points.astype(np.float32), cloud.colors)
        result = evaluate_dtu_points(cloud.points, assets, options.protocol,
                                     source=f"{scene.name} ({name} fused)")
        logger.info("%s: depth error %.4f, overall %.4f", name, stats.mean_abs_error, result.overall)
        results.append(VariantResult(name, stats, result, len(cloud)))
    return results


def plot_depth_geometry(path: PathLike, results: List[VariantResult], title: str = "") -> None:
    """Grouped bars of accuracy, completeness and overall per variant."""
    from dmvsnet.report.plots import plot_bars
    plot_bars(path, ["accuracy", "completeness", "overall"],
              {r.name: [r.dtu.accuracy, r.dtu.completeness, r.dtu.overall] for r in results}, "mm",
              title or f"same depth error ({results[0].depth.mean_abs_error:.3f}), three geometries")


__all__ = ["ERROR_MODELS",
           "VARIANTS", "checkerboard_signs", "geometry_variants", "ErrorModel", "GeometryView",
           "GeometryScene",
           "load_geometry_scene", "DepthGeometryOptions", "VariantResult", "run_depth_geometry",
           "plot_depth_geometry"]
