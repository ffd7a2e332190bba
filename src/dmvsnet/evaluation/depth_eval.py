"""Evaluate predicted depth maps of whole scenes against ground truth on disk.

Predictions (``dmvsnet predict``): ``OUT/SCENE/depth_est/{vid:08d}.pfm`` (+ ``confidence/``).
Ground truth, either layout:

(a) synthetic / dtu-test: ``ROOT/SCENE/depth_gt/{vid:08d}.pfm``, 0 = no ground truth;
(b) DTU training: ``ROOT/Depths_raw/SCENE/depth_map_{vid:04d}.pfm`` with the mask
    ``depth_visual_{vid:04d}.png`` (> 10 = valid).

A ground-truth map of another size than the prediction is resized to it by nearest neighbour
(source pixel ``floor(i * H_gt / H)``, as OpenCV's nearest resize) only when the aspect ratios match
exactly (``H_gt * W == H * W_gt``), e.g. 1200x1600 ground truth for 600x800 predictions. Anything else,
such as DTU's 512x640 training crops against 1200x1600, is an error: the crop offset is not known here.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from tqdm import tqdm

from dmvsnet.errors import DMVSNetError, FormatError, PathLike
from dmvsnet.report import visualize
from dmvsnet.evaluation.depth_metrics import DEFAULT_THRESHOLDS, DepthStats, depth_stats
from dmvsnet.io.pfm import check_depth, read_pfm
from dmvsnet.options import Options

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class DepthEvalOptions(Options):
    """Error thresholds (scene units), optional confidence filter and the DTU mask threshold."""

    PREFIX = "evaluate depth"

    thresholds: Tuple[float, ...] = DEFAULT_THRESHOLDS
    min_confidence: float = 0.0   # pixels with confidence below are left out (needs confidence maps)
    visual_threshold: int = 10    # DTU depth_visual mask: valid where > this

    @classmethod
    def dtu(cls) -> "DepthEvalOptions":
        return cls()

    def check(self) -> "DepthEvalOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting; return self."""
        if not self.thresholds or not all(np.isfinite(t) and t > 0 for t in self.thresholds):
            self.fail(f"thresholds must be positive, got {list(self.thresholds)}")
        if not 0.0 <= self.min_confidence <= 1.0:
            self.fail(f"min_confidence is a probability in [0, 1], got {self.min_confidence} (confidence "
                      f"maps are in [0, 1])")
        if not 0 <= self.visual_threshold <= 255:
            self.fail(f"visual_threshold must be in 0..255, got {self.visual_threshold}")
        return self


@dataclass
class GroundTruthFiles:
    depth: Path
    mask: Optional[Path] = None


def find_ground_truth(gt_root: PathLike, scene: str, view: int) -> GroundTruthFiles:
    """Locate the ground truth of one view in layout (a) or (b); raises FormatError if absent."""
    root = Path(gt_root)
    a = root / scene / "depth_gt" / f"{view:08d}.pfm"
    if a.is_file():
        return GroundTruthFiles(a)
    b = root / "Depths_raw" / scene / f"depth_map_{view:04d}.pfm"
    if b.is_file():
        mask = b.with_name(f"depth_visual_{view:04d}.png")
        if not mask.is_file():
            raise FormatError(mask, "DTU ground-truth mask missing beside its depth map")
        return GroundTruthFiles(b, mask)
    raise FormatError(a, f"no ground truth for scene {scene} view {view} (also looked for {b})")


def resize_nearest(image: np.ndarray, shape: Tuple[int, int], source: PathLike = "<image>") -> np.ndarray:
    """Nearest-neighbour resize of (H0, W0) ``image`` to ``shape`` (H, W) with equal aspect ratio."""
    h0, w0 = image.shape[:2]
    h, w = shape
    if (h0, w0) == (h, w):
        return image
    if h0 * w != h * w0:
        raise FormatError(source, f"ground truth is {h0}x{w0} but the prediction is {h}x{w}: different "
                                  "aspect ratios (a cropped prediction?) cannot be matched")
    rows = (np.arange(h) * h0) // h
    cols = (np.arange(w) * w0) // w
    return image[rows][:, cols]


def load_ground_truth(files: GroundTruthFiles, shape: Tuple[int, int],
                      options: DepthEvalOptions) -> Tuple[np.ndarray, np.ndarray]:
    """Ground-truth depth and validity, both (H, W), resized to ``shape``."""
    depth = read_pfm(files.depth)
    if depth.ndim != 2:
        raise FormatError(files.depth, f"expected a one-channel depth map, got shape {depth.shape}")
    valid = depth > 0
    if files.mask is not None:
        from dmvsnet.io.images import read_image
        visual = np.round(read_image(files.mask)[..., 0] * 255.0)
        if visual.shape != depth.shape:
            raise FormatError(files.mask, f"mask is {visual.shape[0]}x{visual.shape[1]}, depth map "
                                          f"{files.depth.name} is {depth.shape[0]}x{depth.shape[1]}")
        valid &= visual > options.visual_threshold
    return resize_nearest(depth, shape, files.depth), resize_nearest(valid, shape, files.depth)


@dataclass
class DepthEvalResult:
    """Per-view and per-scene statistics (scene = all valid pixels of its views pooled) and the total."""

    views: List[Tuple[str, int, DepthStats]] = field(default_factory=list)
    scenes: Dict[str, DepthStats] = field(default_factory=dict)
    total: Optional[DepthStats] = None

    def view_rows(self) -> List[dict]:
        return [{"scene": s, "view": v, **st.row()} for s, v, st in self.views]

    def scene_rows(self) -> List[dict]:
        rows = [{"scene": s, "views": sum(1 for v in self.views if v[0] == s), **st.row()}
                for s, st in self.scenes.items()]
        if self.total is not None:
            rows.append({"scene": "all", "views": len(self.views), **self.total.row()})
        return rows


def prediction_views(pred_root: PathLike, scenes: Optional[Sequence[str]] = None) -> Dict[str, List[int]]:
    """``{scene: [view ids]}`` of the depth maps under ``pred_root/SCENE/depth_est``."""
    root = Path(pred_root)
    names = list(scenes) if scenes else sorted(p.name for p in root.iterdir() if (p / "depth_est").is_dir()) \
        if root.is_dir() else []
    out = {}
    for name in names:
        files = sorted((root / name / "depth_est").glob("*.pfm"))
        views = [int(f.stem) for f in files if f.stem.isdigit()]
        if not views:
            raise FormatError(root / name / "depth_est", "no depth maps named {view:08d}.pfm")
        out[name] = views
    if not out:
        raise FormatError(root, "no SCENE/depth_est/*.pfm predictions found")
    return out


def _write_pictures(out_dir: Path, view: int, est: np.ndarray, gt: np.ndarray, valid: np.ndarray,
                    conf: Optional[np.ndarray]) -> None:
    visualize.save_png(out_dir / f"{view:08d}_depth.png", visualize.depth_to_rgb(est))
    visualize.save_png(out_dir / f"{view:08d}_error.png", visualize.error_to_rgb(est, gt, valid))
    visualize.save_png(out_dir / f"{view:08d}_geometry.png", visualize.geometry_to_rgb(est, gt, valid))
    if conf is not None:
        visualize.save_png(out_dir / f"{view:08d}_confidence.png", visualize.confidence_to_rgb(conf))


def evaluate_depth_maps(pred_root: PathLike, gt_root: PathLike, options: Optional[DepthEvalOptions] = None,
                        scenes: Optional[Sequence[str]] = None,
                        pictures_dir: Optional[PathLike] = None) -> DepthEvalResult:
    """Evaluate every predicted view of every scene; optionally write pictures per view."""
    options = options or DepthEvalOptions.dtu()
    views = prediction_views(pred_root, scenes)
    # Check all ground truth exists before reading anything.
    gt_files = {(s, v): find_ground_truth(gt_root, s, v) for s, vs in views.items() for v in vs}
    result = DepthEvalResult()
    for (scene, view), files in tqdm(gt_files.items(), desc="depth maps", unit="view", leave=False):
        est_path = Path(pred_root) / scene / "depth_est" / f"{view:08d}.pfm"
        est = check_depth(read_pfm(est_path), est_path)  # one channel, no negative depth (as fuse)
        gt, valid = load_ground_truth(files, est.shape, options)
        conf_path = Path(pred_root) / scene / "confidence" / f"{view:08d}.pfm"
        conf = read_pfm(conf_path) if conf_path.is_file() else None
        if conf is not None and conf.shape != est.shape:
            raise FormatError(conf_path, f"confidence is {conf.shape}, depth map is {est.shape}")
        if options.min_confidence > 0:
            if conf is None:
                raise FormatError(conf_path, "a confidence threshold was given but the confidence map "
                                             "is missing")
            valid &= conf >= options.min_confidence
        stats = depth_stats(est, gt, valid, options.thresholds)
        result.views.append((scene, view, stats))
        result.scenes[scene] = result.scenes[scene].merge(stats) if scene in result.scenes else stats
        if pictures_dir is not None:
            _write_pictures(Path(pictures_dir) / scene, view, est, gt, valid, conf)
    for stats in result.scenes.values():
        result.total = stats if result.total is None else result.total.merge(stats)
    if result.total is None or result.total.pixels == 0:
        raise DMVSNetError(f"{gt_root}: no valid ground-truth pixel in any evaluated view")
    return result


__all__ = ["DepthEvalOptions", "GroundTruthFiles", "find_ground_truth", "resize_nearest", "load_ground_truth",
           "DepthEvalResult", "prediction_views", "evaluate_depth_maps"]
