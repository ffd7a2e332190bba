"""Scenes in the MVSNet test layout: ``SCENE/images/0000000N.jpg``, ``SCENE/cams/0000000N_cam.txt``,
``SCENE/pair.txt`` (DTU test, Tanks and Temples, imported COLMAP models, synthetic scenes)."""
from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

import numpy as np

from dmvsnet.errors import DMVSNetError, FormatError, PathLike
from dmvsnet.io import CamFile, ViewPair, image_size, read_cam, read_image, read_pair
from dmvsnet.io.images import check_image_complete
from dmvsnet.data.preprocess import inference_size, resize_view
from dmvsnet.geometry.camera import scaled_intrinsics
from dmvsnet.model.hypotheses import plane_sweep_depths

logger = logging.getLogger(__name__)
_VIEW_RE = re.compile(r"^(\d{8})\.(jpg|jpeg|png)$", re.IGNORECASE)


@dataclass
class ViewSample:
    """One reference view with its source views, preprocessed for the network.

    images: ``(V, 3, H, W)`` float32; intrinsics ``(V, 3, 3)`` at (H, W); extrinsics ``(V, 4, 4)``;
    planes ``(N,)`` plane-sweep depths of the reference view over ``[cam.depth_min, depth_end)``;
    ``cam``: the reference cam file.
    """

    ref: int
    view_ids: List[int]
    images: np.ndarray
    intrinsics: np.ndarray
    extrinsics: np.ndarray
    planes: np.ndarray
    cam: CamFile
    depth_end: float = 0.0


class MVSFolderScene:
    """One scene folder; validates the pair file, cams and image sizes up front."""

    def __init__(self, scene_dir, num_views: int = 5, max_h: int = 864, max_w: int = 1152,
                 num_depth: int = 192, interval_scale: float = 1.06, inverse_depth: bool = True,
                 either_orientation: bool = False):
        """``either_orientation``: max_h x max_w bounds images of the same orientation, and max_w x max_h
        the others (a portrait photo gets as many pixels as a landscape one)."""
        self.dir = Path(scene_dir)
        self.either_orientation = either_orientation
        self.name = self.dir.name
        self.num_views, self.max_h, self.max_w = num_views, max_h, max_w
        self.num_depth, self.interval_scale, self.inverse_depth = num_depth, interval_scale, inverse_depth
        if not self.dir.is_dir():
            raise DMVSNetError(f"{self.dir}: scene folder not found")
        self.image_paths = self._find_images()
        pair_path = self.dir / "pair.txt"
        if not pair_path.exists():
            raise FormatError(pair_path, "scene has no pair file (pair.txt): create one, e.g. with "
                                         "`dmvsnet import-colmap`")
        pairs = read_pair(pair_path, existing_views=self.image_paths.keys())
        self.pairs: List[ViewPair] = [p for p in pairs if p.srcs]
        if not self.pairs:
            raise FormatError(pair_path, "no reference view has a source view")
        self._check_sizes()

    def _find_images(self) -> Dict[int, Path]:
        folder = self.dir / "images_post" if (self.dir / "images_post").is_dir() else self.dir / "images"
        if not folder.is_dir():
            raise DMVSNetError(f"{self.dir}: no images/ folder")
        found = {}
        for p in sorted(folder.iterdir()):
            m = _VIEW_RE.match(p.name)
            if m:
                found.setdefault(int(m.group(1)), p)
        if not found:
            raise DMVSNetError(f"{folder}: no images named like 00000000.jpg")
        return found

    def _check_sizes(self) -> None:
        used = sorted({v for p in self.pairs for v in [p.ref] + p.srcs})
        for v in used:  # a file cut short would fail mid-run, after other views were written
            check_image_complete(self.image_paths[v])
        sizes = {v: image_size(self.image_paths[v]) for v in used}
        first = sizes[used[0]]
        for v, s in sizes.items():
            if s != first:
                raise FormatError(self.image_paths[v], f"image is {s[1]}x{s[0]} but "
                                  f"{self.image_paths[used[0]].name} is {first[1]}x{first[0]}; all views "
                                  "of a scene must have the same size")
        for v in used:  # every cam file is read once up front so a bad one fails before any output
            read_cam(self.cam_path(v), require_depth_range=any(p.ref == v for p in self.pairs))
        self.original_size = first
        if self.either_orientation and (first[0] > first[1]) != (self.max_h > self.max_w):
            self.max_h, self.max_w = self.max_w, self.max_h
        self.size = inference_size(first[0], first[1], self.max_h, self.max_w)
        if self.size[0] < 32 or self.size[1] < 32:
            raise DMVSNetError(f"{self.dir}: images of {first[1]}x{first[0]} are too small for the network "
                               "(at least 32x32 after fitting into the maximum size)")
        self._report_adjustments()

    def _report_adjustments(self) -> None:
        """Say what the settings change silently otherwise: the inference size, repeated sources."""
        h, w = self.original_size
        if self.size != (h, w):
            logger.info("%s: images of %dx%d run at %dx%d (fitted into %dx%d, sides floored to multiples "
                        "of 32)", self.name, w, h, self.size[1], self.size[0], self.max_w, self.max_h)
        short = [p.ref for p in self.pairs if len(p.srcs) < self.num_views - 1]
        if short:
            logger.warning("%s: %d of %d views have fewer than %d source views in pair.txt; their best "
                           "source is repeated (as the released code does), e.g. view %d", self.name,
                           len(short), len(self.pairs), self.num_views - 1, short[0])

    def cam_path(self, view: int) -> Path:
        return self.dir / "cams" / f"{view:08d}_cam.txt"

    def view_ids(self, pair: ViewPair) -> List[int]:
        srcs = list(pair.srcs)
        if len(srcs) < self.num_views - 1:  # too few sources: repeat the best one, as released
            srcs += [srcs[0]] * (self.num_views - 1 - len(srcs))
        return [pair.ref] + srcs[: self.num_views - 1]

    def plane_interval(self, cam: CamFile) -> float:
        """The cam file's interval, re-spread over ``num_depth`` planes when it states its own count,
        times ``interval_scale``."""
        if cam.num_depth is not None:
            depth_end = cam.depth_min + int(cam.num_depth) * cam.depth_interval
            return range_interval(cam.depth_min, depth_end, self.num_depth, self.interval_scale)
        return cam.depth_interval * self.interval_scale

    def load(self, pair: ViewPair) -> ViewSample:
        ids = self.view_ids(pair)
        cams = [read_cam(self.cam_path(vid), require_depth_range=(i == 0)) for i, vid in enumerate(ids)]
        images = [read_image(self.image_paths[vid]) for vid in ids]
        return view_sample(pair.ref, ids, images, cams, self.size, self.plane_interval(cams[0]),
                           self.num_depth, self.inverse_depth, self.cam_path(pair.ref))


def range_interval(depth_min: float, depth_end: float, num_depth: int, interval_scale: float) -> float:
    """The interval that spreads ``num_depth`` planes over ``[depth_min, depth_end)``, times
    ``interval_scale`` (the released sampling reaches that much beyond the stated range)."""
    return (depth_end - depth_min) / num_depth * interval_scale


def view_sample(ref: int, ids: List[int], images: Sequence[np.ndarray], cams: Sequence[CamFile],
                size: Tuple[int, int], interval: float, num_depth: int, inverse_depth: bool,
                source: PathLike) -> ViewSample:
    """The network's inputs for views ``ids`` (the reference first), as ``dmvsnet predict`` makes
    them.

    Args:
        images: per view ``(H, W, 3)`` float32 RGB in [0, 1], all of one size.
        cams: per view its cam file (intrinsics at the image's size); the reference's ``depth_min``
            starts the planes.
        size: ``(new_h, new_w)`` the network's size (:func:`~dmvsnet.data.preprocess.inference_size`).
        interval: plane interval, e.g. :meth:`MVSFolderScene.plane_interval`; ``num_depth`` planes,
            spaced in inverse depth when ``inverse_depth``.
        source: what is named when the planes are not positive (the reference's cam file).
    Raises:
        FormatError: the depth range gives non-finite or non-positive planes.
    """
    new_h, new_w = size
    resized, ks = [], []
    for image, cam in zip(images, cams):
        # intrinsics are handled at 1/4 scale like the release, so float32 rounding matches it
        # (x / 4 and x * 0.25 are the same float: a power of two)
        k = scaled_intrinsics(np.array(cam.intrinsic, np.float32), 0.25)
        image, k = resize_view(image, k, new_h, new_w)
        k = scaled_intrinsics(k, 4.0)
        resized.append(image.transpose(2, 0, 1))
        ks.append(k)
    ref_cam = cams[0]
    planes = plane_sweep_depths(ref_cam.depth_min, interval, num_depth, inverse_depth)
    if not np.isfinite(planes).all() or (planes <= 0).any():
        raise FormatError(source, f"depth range {ref_cam.depth_min} + {num_depth} x {interval} gives "
                                  "non-positive planes")
    extrinsics = np.stack([np.asarray(cam.extrinsic, np.float32) for cam in cams])
    return ViewSample(ref, list(ids), np.stack(resized).astype(np.float32), np.stack(ks), extrinsics,
                      planes, ref_cam, float(ref_cam.depth_min + num_depth * interval))


__all__ = ["MVSFolderScene", "ViewSample", "range_interval", "view_sample"]
