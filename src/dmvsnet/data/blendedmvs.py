"""BlendedMVS (low-res, 576x768) in its release layout (also written by the synthetic generator)::

    {scene}/cams/pair.txt
    {scene}/cams/{vid:08d}_cam.txt              intrinsics at image resolution
    {scene}/blended_images/{vid:08d}.jpg
    {scene}/rendered_depth_maps/{vid:08d}.pfm   valid where depth >= the cam's depth_min

Each reference view with at least ``nviews - 1`` source views is one sample; with ``min_views`` below
``nviews``, references with fewer sources are samples too, and each sample takes a random number of
views between ``min_views`` and what it has (at most ``nviews``): one network for 2-view pairs and
larger sets (batches of one sample, as views differ). With ``crop``, each sample is a random window of
that size of its reference view, each source view cut where that window's content lands in it
(:mod:`dmvsnet.data.crop`).
"""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np

from dmvsnet.data.augment import Augmentation
from dmvsnet.data.crop import check_crop_size, crop_views, crop_window, follow_windows
from dmvsnet.data.train_sample import (ListSpec, TrainDataset, common_image_size, make_sample, read_scan_list,
                                       require_files)
from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.io import read_cam, read_pair, read_pfm
from dmvsnet.model.hypotheses import plane_sweep_depths

logger = logging.getLogger(__name__)


class BlendedMVSDataset(TrainDataset):
    """BlendedMVS training samples; every file a sample needs is checked when it is built.

    Args:
        root: the folder holding one folder per scene; scenes: a scan list (``all``: every scene folder
            with ``cams/pair.txt``); nviews: views per sample; num_depth / interval_scale: plane sweep;
        augmentation: photometric augmentation (the release uses :meth:`Augmentation.blendedmvs` for
            training, none for validation); crop: ``(H, W)`` window cut at random from each sample
            (multiples of 32, at most the images' size), or None for whole images.
    """

    def __init__(self, root: PathLike, scenes: ListSpec, nviews: int = 7, num_depth: int = 128,
                 interval_scale: float = 1.06, augmentation: Optional[Augmentation] = None, seed: int = 0,
                 min_views: Optional[int] = None, median_depth: Optional[float] = None,
                 inverse_depth: bool = False, crop: Optional[Tuple[int, int]] = None):
        super().__init__(augmentation, seed)
        self.root = Path(root)
        if not self.root.is_dir():
            raise DMVSNetError(f"{self.root}: BlendedMVS folder not found")
        if nviews < 2:
            raise DMVSNetError(f"need at least 2 views per sample, got {nviews}")
        min_views = nviews if min_views is None else min_views
        if not 2 <= min_views <= nviews:
            raise DMVSNetError(f"min_views must be within 2..{nviews}, got {min_views}")
        self.nviews, self.num_depth, self.interval_scale = nviews, num_depth, interval_scale
        self.min_views = min_views
        # scenes of any size are rescaled so the reference view's median depth is this (the scale the
        # SfM import gives a user's photos), so losses measured in depth units weigh scenes alike
        self.median_depth = median_depth
        self.inverse_depth = inverse_depth  # planes as the predictor builds them for such a network
        found = sorted(p.name for p in self.root.iterdir() if (p / "cams" / "pair.txt").is_file())
        if isinstance(scenes, str) and not Path(scenes).is_file() and (self.root / scenes).is_file():
            scenes = str(self.root / scenes)  # a list file inside the data folder
        self.scenes = read_scan_list(scenes, "blendedmvs", available=found)
        self.metas: List[Tuple[str, int, List[int]]] = []
        for scene in self.scenes:
            self.metas += self._scene_metas(scene)
        if not self.metas:
            raise DMVSNetError(f"{self.root}: no reference view of {len(self.scenes)} scenes has "
                               f"{min_views - 1} source views")
        firsts = {}
        for scene, ref, _ in self.metas:
            firsts.setdefault(scene, self.image_path(scene, ref))
        self.image_shape = common_image_size(firsts.values(), "scenes")
        self.crop = None
        if crop is not None:
            try:
                self.crop = check_crop_size(crop)
            except ValueError as e:
                raise DMVSNetError(f"{self.root}: {e}") from None
            if self.crop[0] > self.image_shape[0] or self.crop[1] > self.image_shape[1]:
                raise DMVSNetError(f"{self.root}: crop {self.crop[1]}x{self.crop[0]} does not fit "
                                   f"the images' {self.image_shape[1]}x{self.image_shape[0]}")
        logger.info("BlendedMVS set %s: %d scenes, %d samples", self.root, len(self.scenes), len(self.metas))

    def image_path(self, scene: str, vid: int) -> Path:
        return self.root / scene / "blended_images" / f"{vid:08d}.jpg"

    def cam_path(self, scene: str, vid: int) -> Path:
        return self.root / scene / "cams" / f"{vid:08d}_cam.txt"

    def depth_path(self, scene: str, vid: int) -> Path:
        return self.root / scene / "rendered_depth_maps" / f"{vid:08d}.pfm"

    def _scene_metas(self, scene: str) -> List[Tuple[str, int, List[int]]]:
        folder = self.root / scene
        if not folder.is_dir():
            raise DMVSNetError(f"{folder}: scene {scene!r} of the list not found")
        pair_path = folder / "cams" / "pair.txt"
        require_files([pair_path], "pair file")
        metas = []
        for p in read_pair(pair_path):
            if len(p.srcs) < self.min_views - 1:  # as released: too few sources, not a sample
                continue
            metas.append((scene, p.ref, p.srcs[: self.nviews - 1]))
        require_files((self.depth_path(scene, ref) for _, ref, _ in metas), "depth map")
        views = sorted({v for _, ref, srcs in metas for v in [ref] + srcs})
        require_files((self.image_path(scene, v) for v in views), "image")
        require_files((self.cam_path(scene, v) for v in views), "camera file")
        return metas

    def __getitem__(self, index: int) -> Dict:
        scene, ref, srcs = self.metas[index]
        rng = self.rng(index)
        if self.min_views < self.nviews:
            srcs = srcs[:int(rng.integers(self.min_views, len(srcs) + 2)) - 1]
        images, ks, es = [], [], []
        depth_min = interval = None
        for i, vid in enumerate([ref] + srcs):
            images.append(self.load_image(self.image_path(scene, vid), rng))
            cam = read_cam(self.cam_path(scene, vid), require_depth_range=(i == 0))
            ks.append(cam.intrinsic)
            es.append(cam.extrinsic)
            if i == 0:
                depth_min, interval = cam.depth_min, cam.depth_interval * self.interval_scale
        depth = read_pfm(self.depth_path(scene, ref))
        if self.crop is not None:
            window = crop_window(depth.shape, self.crop, rng)
            (y0, x0), (ch, cw) = window, self.crop
            seen = depth[y0:y0 + ch, x0:x0 + cw]
            seen = seen[seen >= depth_min]
            if seen.size:  # sources follow the reference window's content (its median depth)
                window = follow_windows(window, self.crop, float(np.median(seen)), ks, es, depth.shape)
            images, ks, depth = crop_views(images, ks, depth, window, self.crop)
        mask = (depth >= depth_min).astype(np.float32)
        if self.median_depth is not None and mask.any():
            s = self.median_depth / float(np.median(depth[mask > 0]))
            depth, depth_min, interval = depth * s, depth_min * s, interval * s
            es = [e.copy() for e in es]
            for e in es:
                e[:3, 3] *= s
        planes = plane_sweep_depths(depth_min, interval, self.num_depth, inverse=self.inverse_depth)
        return make_sample(images, ks, es, planes, depth, mask, f"{scene}/view{ref:08d}")


__all__ = ["BlendedMVSDataset"]
