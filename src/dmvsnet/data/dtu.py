"""The DTU training set in the MVSNet training layout (also written by the synthetic generator)::

    Cameras/pair.txt                                 view selection shared by all scans
    Cameras/train/{vid:08d}_cam.txt                  intrinsics at 1/4 of the image resolution
    Rectified/{scan}_train/rect_{vid+1:03d}_{light}_r5000.png
    Depths_raw/{scan}/depth_map_{vid:04d}.pfm        at twice the image resolution plus a border
    Depths_raw/{scan}/depth_visual_{vid:04d}.png     visibility (> 10 is valid)

Every (scan, reference view, light) is one sample: the reference and its first ``nviews - 1`` source
views under that light. Ground truth is halved (nearest), centre-cropped to the image size
(512x640 for DTU) and then given per stage.
"""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from dmvsnet.data.augment import Augmentation
from dmvsnet.data.train_sample import (ListSpec, TrainDataset, common_image_size, make_sample,
                                       read_mask_image, read_scan_list, require_files)
from dmvsnet.errors import DMVSNetError, FormatError, PathLike
from dmvsnet.geometry.camera import scaled_intrinsics
from dmvsnet.io import read_cam, read_pair, read_pfm
from dmvsnet.model.hypotheses import plane_sweep_depths

logger = logging.getLogger(__name__)

LIGHTS = tuple(range(7))
TRAIN_CAM_SCALE = 4.0  # training cams hold intrinsics at 1/4 of the image resolution


def halve_and_crop(raw: np.ndarray, height: int, width: int, path: PathLike) -> np.ndarray:
    """Nearest-neighbour half-size ``raw`` (h, w), then its centre ``height x width`` crop."""
    h, w = raw.shape[:2]
    half = cv2.resize(raw, (w // 2, h // 2), interpolation=cv2.INTER_NEAREST)
    hh, ww = half.shape[:2]
    if hh < height or ww < width:
        raise FormatError(path, f"map is {w}x{h}: its half ({ww}x{hh}) is smaller than the "
                                f"{width}x{height} images")
    top, left = (hh - height) // 2, (ww - width) // 2
    return half[top:top + height, left:left + width]


class DTUTrainDataset(TrainDataset):
    """DTU (or synthetic dtu-train) training samples; all files are checked when it is built.

    Args:
        root: the folder holding ``Cameras``, ``Rectified``, ``Depths_raw``.
        scans: a scan list (see :func:`~dmvsnet.data.train_sample.read_scan_list`; ``all``: every
            ``Rectified/*_train`` folder).
        nviews: views per sample (reference included); num_depth / interval_scale: plane sweep.
        lights: light conditions, each a separate sample; augmentation: None (as released) or photometric.
    """

    def __init__(self, root: PathLike, scans: ListSpec, nviews: int = 5, num_depth: int = 192,
                 interval_scale: float = 1.06, lights: Sequence[int] = LIGHTS,
                 augmentation: Optional[Augmentation] = None, seed: int = 0):
        super().__init__(augmentation, seed)
        self.root = Path(root)
        if not self.root.is_dir():
            raise DMVSNetError(f"{self.root}: DTU training folder not found")
        if nviews < 2:
            raise DMVSNetError(f"need at least 2 views per sample, got {nviews}")
        if not lights:
            raise DMVSNetError("no light conditions given")
        self.nviews, self.num_depth, self.interval_scale = nviews, num_depth, interval_scale
        self.lights = tuple(int(x) for x in lights)
        rectified = self.root / "Rectified"
        found = sorted(p.name[:-len("_train")] for p in rectified.glob("*_train") if p.is_dir())
        self.scans = read_scan_list(scans, "dtu", available=found)
        self.pairs = self._read_pairs()
        self.cams = self._read_cams()
        self.metas: List[Tuple[str, int, int, List[int]]] = [
            (scan, light, ref, srcs)
            for scan in self.scans for ref, srcs in self.pairs for light in self.lights]
        self.image_shape = self._check_files()
        logger.info("DTU training set %s: %d scans, %d samples", self.root, len(self.scans), len(self.metas))

    # --- layout ---------------------------------------------------------------------------------
    def image_path(self, scan: str, vid: int, light: int) -> Path:
        return self.root / "Rectified" / f"{scan}_train" / f"rect_{vid + 1:03d}_{light}_r5000.png"

    def depth_path(self, scan: str, vid: int) -> Path:
        return self.root / "Depths_raw" / scan / f"depth_map_{vid:04d}.pfm"

    def mask_path(self, scan: str, vid: int) -> Path:
        return self.root / "Depths_raw" / scan / f"depth_visual_{vid:04d}.png"

    def cam_path(self, vid: int) -> Path:
        return self.root / "Cameras" / "train" / f"{vid:08d}_cam.txt"

    # --- checks ---------------------------------------------------------------------------------
    def _read_pairs(self) -> List[Tuple[int, List[int]]]:
        pair_path = self.root / "Cameras" / "pair.txt"
        require_files([pair_path], "DTU pair file")
        pairs, skipped = [], 0
        for p in read_pair(pair_path):
            if len(p.srcs) < self.nviews - 1:
                skipped += 1
                continue
            pairs.append((p.ref, p.srcs[: self.nviews - 1]))
        if skipped:
            logger.warning("%s: %d reference views have fewer than %d source views; skipped", pair_path,
                           skipped, self.nviews - 1)
        if not pairs:
            raise FormatError(pair_path, f"no reference view has {self.nviews - 1} source views")
        return pairs

    def _read_cams(self) -> Dict[int, Tuple[np.ndarray, np.ndarray, float, float]]:
        cams = {}
        views = sorted({v for ref, srcs in self.pairs for v in [ref] + srcs})
        for vid in views:
            path = self.cam_path(vid)
            require_files([path], "camera file")
            cam = read_cam(path, require_depth_range=any(ref == vid for ref, _ in self.pairs))
            k = scaled_intrinsics(cam.intrinsic.astype(np.float32), TRAIN_CAM_SCALE)
            cams[vid] = (k, cam.extrinsic.astype(np.float32), cam.depth_min,
                         cam.depth_interval * self.interval_scale)
        return cams

    def _check_files(self) -> Tuple[int, int]:
        for scan in self.scans:
            if not (self.root / "Rectified" / f"{scan}_train").is_dir():
                raise DMVSNetError(f"{self.root / 'Rectified' / (scan + '_train')}: scan {scan!r} of the "
                                   "list has no image folder")
            for ref, srcs in self.pairs:
                require_files([self.depth_path(scan, ref)], "depth map")
                require_files([self.mask_path(scan, ref)], "visibility mask")
                require_files((self.image_path(scan, v, light)
                               for v in [ref] + srcs for light in self.lights), "image")
        ref = self.pairs[0][0]
        return common_image_size(self.image_path(scan, ref, self.lights[0]) for scan in self.scans)

    # --- samples --------------------------------------------------------------------------------
    def __getitem__(self, index: int) -> Dict:
        scan, light, ref, srcs = self.metas[index]
        rng = self.rng(index)
        images, ks, es = [], [], []
        for vid in [ref] + srcs:
            images.append(self.load_image(self.image_path(scan, vid, light), rng))
            k, e, _, _ = self.cams[vid]
            ks.append(k)
            es.append(e)
        _, _, depth_min, interval = self.cams[ref]
        h, w = self.image_shape
        depth = halve_and_crop(read_pfm(self.depth_path(scan, ref)), h, w, self.depth_path(scan, ref))
        mask = halve_and_crop(read_mask_image(self.mask_path(scan, ref)), h, w, self.mask_path(scan, ref))
        planes = plane_sweep_depths(depth_min, interval, self.num_depth, inverse=False)
        return make_sample(images, ks, es, planes, depth, mask, f"{scan}/light{light}/view{ref:04d}")


__all__ = ["DTUTrainDataset", "LIGHTS", "halve_and_crop"]
