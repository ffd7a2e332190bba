"""``dmvsnet predict``: run the network over the views of scenes in the MVSNet test layout and write
the released output layout ``OUT/SCENE/{depth_est,confidence}/0000000N.pfm``, ``cams/0000000N_cam.txt``
(the camera at the inference resolution) and ``images/0000000N.jpg`` (the resized reference image)."""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import numpy as np
from tqdm import tqdm

from dmvsnet.data.mvs_folder import MVSFolderScene, ViewSample
from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.inference.estimator import DepthEstimator, check_adaptable
from dmvsnet.inference.manifest import (check_current, pfm_complete, remove_leftovers, scene_lock,
                                        settings_of, write_manifest)
from dmvsnet.inference.options import PredictOptions
from dmvsnet.io import CamFile, ViewPair, write_cam, write_image, write_pfm

logger = logging.getLogger(__name__)


@dataclass
class SceneResult:
    scene: str
    predicted: int
    skipped: int
    seconds: float
    size: tuple

    @property
    def seconds_per_view(self) -> float:
        return self.seconds / max(self.predicted, 1)


def output_paths(out_scene: Path, view: int) -> dict:
    return {
        "depth": out_scene / "depth_est" / f"{view:08d}.pfm",
        "confidence": out_scene / "confidence" / f"{view:08d}.pfm",
        "cam": out_scene / "cams" / f"{view:08d}_cam.txt",
        "image": out_scene / "images" / f"{view:08d}.jpg",
    }


def drop_depths_behind_camera(depth: np.ndarray, conf: np.ndarray):
    """``(depth, conf, count)`` with pixels whose depth is not positive set to depth 0 and confidence 0.

    The cascade dual-depth pass extrapolates its hypotheses beyond the dual depths (``lo - 2g``), so an
    untrained or unsure network can place a pixel at or behind the camera. Depth 0 is the layout's "no
    depth" (fusion skips it), where a negative value would read as a corrupt file.
    """
    bad = ~(depth > 0)
    count = int(bad.sum())
    if count:
        depth, conf = np.where(bad, 0, depth).astype(np.float32), np.where(bad, 0, conf).astype(np.float32)
    return depth, conf, count


def write_view(out_scene: Path, sample: ViewSample, depth: np.ndarray, conf: np.ndarray) -> None:
    paths = output_paths(out_scene, sample.ref)
    cam = CamFile(sample.extrinsics[0], sample.intrinsics[0], sample.cam.depth_min, sample.cam.depth_interval,
                  sample.cam.num_depth, sample.cam.depth_max)
    write_pfm(paths["depth"], depth)
    write_pfm(paths["confidence"], conf)
    write_cam(paths["cam"], cam)
    write_image(paths["image"], sample.images[0].transpose(1, 2, 0))


def open_scene(scene_dir: PathLike, options: PredictOptions) -> MVSFolderScene:
    """The scene as ``options`` will predict it; validates its pair file, cams and image sizes."""
    opts = options.for_scene(Path(scene_dir).name)
    mo = opts.model
    return MVSFolderScene(scene_dir, opts.num_views, opts.max_h, opts.max_w, mo.num_depth, mo.interval_scale,
                          mo.inverse_depth, either_orientation=opts.either_orientation)


def view_done(out_scene: Path, view: int) -> bool:
    """All four outputs of ``view`` are there and its depth and confidence maps are complete."""
    paths = output_paths(out_scene, view)
    return (all(p.is_file() and p.stat().st_size > 0 for p in paths.values())
            and pfm_complete(paths["depth"]) and pfm_complete(paths["confidence"]))


def plan_scene(scene: MVSFolderScene, out_scene: Path, options: PredictOptions) -> Tuple[List[ViewPair], int]:
    """``(pairs to predict, views kept)`` of ``scene`` into ``out_scene``; call it holding the scene's
    lock, before any view is written.

    Views already written with the same settings and complete are kept unless ``options.overwrite``
    (``options``: the scene's own, :meth:`PredictOptions.for_scene`). Temporary files an interrupted run
    left are removed and the manifest is (re)written, so it names the settings of what follows.

    Raises:
        DMVSNetError: ``out_scene`` holds outputs of other settings and ``options.overwrite`` is off.
    """
    settings = settings_of(options, scene.size)
    keep = check_current(out_scene, settings, options.overwrite) and not options.overwrite
    removed = remove_leftovers(out_scene)
    if removed:
        logger.info("%s: removed %d temporary files of an interrupted run", out_scene, removed)
    todo = [p for p in scene.pairs if not (keep and view_done(out_scene, p.ref))]
    skipped = len(scene.pairs) - len(todo)
    write_manifest(out_scene, settings)
    logger.info("%s: %d views at %dx%d (%d already done)", scene.name, len(todo), scene.size[1],
                scene.size[0], skipped)
    return todo, skipped


def predict_views(estimator: DepthEstimator, scene: MVSFolderScene, pairs: Sequence[ViewPair],
                  out_scene: Path, progress: bool = True) -> None:
    """Predict and write the reference views of ``pairs`` (each atomically: a view's files are whole
    or absent). ``estimator`` predicts this scene, adapted to it already if it is to be.

    Raises:
        DMVSNetError: the network produced non-finite depth or confidence.
    """
    for pair in tqdm(pairs, desc=scene.name, unit="view", disable=not progress):
        sample = scene.load(pair)
        depth, conf = estimator.estimate(sample)
        if not (np.isfinite(depth).all() and np.isfinite(conf).all()):
            raise DMVSNetError(f"{scene.name} view {pair.ref}: the network produced non-finite depth "
                               "(check the cam file's depth range and the checkpoint)")
        depth, conf, behind = drop_depths_behind_camera(depth, conf)
        if behind:
            logger.info("%s view %d: %d pixel(s) with depth <= 0 written as no depth", scene.name,
                        pair.ref, behind)
        write_view(out_scene, sample, depth, conf)


def predict_scene(estimator: DepthEstimator, scene_dir: PathLike, out_root: PathLike, options: PredictOptions,
                  progress: bool = True) -> SceneResult:
    """Predict every reference view of one scene with ``estimator``
    (:func:`~dmvsnet.inference.model.build_estimator`, or an exported model).

    Views already written with the same settings (see :mod:`~dmvsnet.inference.manifest`) and complete
    are skipped unless ``options.overwrite``; outputs of other settings are refused, never mixed. With
    ``options.adapt`` enabled, a copy of the estimator adapted to the scene predicts it
    (:meth:`~dmvsnet.inference.estimator.DepthEstimator.adapted_to`; not when every view is done).
    """
    if options.adapt.enabled:
        check_adaptable(estimator)
    scene_dir = Path(scene_dir)
    opts = options.for_scene(scene_dir.name)
    scene = open_scene(scene_dir, options)
    out_scene = Path(out_root) / scene.name
    with scene_lock(out_scene):
        todo, skipped = plan_scene(scene, out_scene, opts)
        start = time.perf_counter()
        if opts.adapt.enabled and todo:
            estimator = estimator.adapted_to(scene, opts, progress)
        predict_views(estimator, scene, todo, out_scene, progress)
    return SceneResult(scene.name, len(todo), skipped, time.perf_counter() - start, scene.size)


def list_scenes(data_root: PathLike, scenes: Optional[List[str]] = None) -> List[Path]:
    """The scene folders to process: the named ones, or every folder of ``data_root`` holding a pair file."""
    root = Path(data_root)
    if not root.is_dir():
        raise DMVSNetError(f"{root}: data folder not found")
    if scenes:
        dirs = [root / s for s in scenes]
        for d in dirs:
            if not d.is_dir():
                raise DMVSNetError(f"{d}: scene folder not found")
        return dirs
    if (root / "pair.txt").exists() and (root / "cams").is_dir():
        return [root]  # the data root is itself a scene
    dirs = sorted(d for d in root.iterdir() if d.is_dir() and (d / "cams").is_dir())
    if not dirs:
        raise DMVSNetError(f"{root}: no scene folders (folders with cams/, images/ and pair.txt)")
    return dirs


__all__ = ["SceneResult", "output_paths", "drop_depths_behind_camera", "write_view",
           "open_scene", "view_done", "plan_scene", "predict_views", "check_adaptable",
           "predict_scene", "list_scenes"]
