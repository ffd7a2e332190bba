"""Depth views for fusion: in memory (:class:`FusionView`) or loaded lazily from a prediction folder
through an LRU cache of a bounded number of views (:class:`ViewStore`), so memory is bounded by a
few views whatever the scene size."""
from __future__ import annotations

import functools
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from dmvsnet.errors import FormatError
from dmvsnet.fusion.options import VIEW_CACHE
from dmvsnet.io import read_cam, read_pfm
from dmvsnet.io.pfm import check_depth
from dmvsnet.io.images import read_image_uint8


@dataclass
class FusionView:
    """depth ``(H, W)`` (0 = invalid); confidence ``(H, W)`` or dict with keys 'final', 'stage1',
    'stage2'; image ``(H, W, 3)`` uint8 (or float in [0, 1]); intrinsic (3, 3) at (H, W);
    extrinsic (4, 4) world-to-camera. ``confidence`` and ``image`` may also be zero-argument
    callables that load them on first use (a source view needs only its depth and camera)."""

    depth: np.ndarray
    confidence: object
    image: object
    intrinsic: np.ndarray
    extrinsic: np.ndarray

    def _resolve(self, name: str):
        value = getattr(self, name)
        if callable(value):
            value = value()
            setattr(self, name, value)
        return value

    def confidences(self) -> Dict[str, np.ndarray]:
        confidence = self._resolve("confidence")
        if isinstance(confidence, dict):
            final = confidence["final"]
            return {"final": final, "stage1": confidence.get("stage1", final),
                    "stage2": confidence.get("stage2", final)}
        return {"final": confidence, "stage1": confidence, "stage2": confidence}

    def colors_uint8(self) -> np.ndarray:
        image = self._resolve("image")
        if image is None:
            return np.full(self.depth.shape + (3,), 255, np.uint8)
        if image.dtype == np.uint8:
            return image
        return np.clip(image * 255, 0, 255).astype(np.uint8)


def _load_confidence(cdir: Path, view: int, shape) -> Dict[str, np.ndarray]:
    conf = {"final": read_pfm(cdir / f"{view:08d}.pfm")}
    for stage in ("stage1", "stage2"):
        p = cdir / f"{view:08d}_{stage}.pfm"
        if p.exists():
            conf[stage] = read_pfm(p)
    for name, c in conf.items():
        if c.shape != shape:
            raise FormatError(cdir / f"{view:08d}.pfm", f"{name} confidence is {c.shape}, depth is {shape}")
    return conf


def _load_image(ipath: Path, shape) -> Optional[np.ndarray]:
    if not ipath.exists():
        return None
    image = read_image_uint8(ipath)
    if image.shape[:2] != shape:
        raise FormatError(ipath, f"image is {image.shape[1]}x{image.shape[0]} but the depth map is "
                                 f"{shape[1]}x{shape[0]}")
    return image


def check_view_files(scene_out: Path, view: int) -> None:
    """Read every file of ``view`` once and check it (depth, confidence in [0, 1] and of the depth's
    size, camera, image size), so a bad view stops ``fuse`` before any cloud is written."""
    view_data = load_view(scene_out, view)
    for name, c in view_data.confidences().items():
        if c.size and (c.min() < 0 or c.max() > 1 + 1e-6):
            raise FormatError(scene_out / "confidence" / f"{view:08d}.pfm",
                              f"{name} confidence must lie in [0, 1], found {c.min():g} .. {c.max():g}")
    view_data.colors_uint8()


def load_view(scene_out: Path, view: int) -> FusionView:
    """A view of ``dmvsnet predict``'s output layout: depth and camera now; confidence and image
    (checked against the depth's size) when first used."""
    dpath = scene_out / "depth_est" / f"{view:08d}.pfm"
    depth = check_depth(read_pfm(dpath), dpath)
    cam = read_cam(scene_out / "cams" / f"{view:08d}_cam.txt")
    return FusionView(depth, functools.partial(_load_confidence, scene_out / "confidence", view, depth.shape),
                      functools.partial(_load_image, scene_out / "images" / f"{view:08d}.jpg", depth.shape),
                      cam.intrinsic, cam.extrinsic)


class ViewStore:
    """Mapping view id -> FusionView over a prediction folder: an LRU cache of at most ``capacity``
    views, so fusion holds a bounded number of depth maps whatever the scene size.

    A reference view's window (itself and its sources, :meth:`window`) is fetched together; with a
    capacity of at least the window's size none of its views is evicted while the others load, so
    each is read at most once per window. ``loads`` counts the views read from disk.
    """

    def __init__(self, scene_out: Path, capacity: int = VIEW_CACHE,
                 loader: Optional[Callable[[Path, int], FusionView]] = None):
        if not (isinstance(capacity, int) and capacity >= 1):
            raise ValueError(f"capacity must be a positive integer, got {capacity!r}")
        self.dir = Path(scene_out)
        self.capacity = capacity
        self.loads = 0
        self._load = loader or load_view
        self._cache: "OrderedDict[int, FusionView]" = OrderedDict()

    def __getitem__(self, view: int) -> FusionView:
        if view in self._cache:
            self._cache.move_to_end(view)
            return self._cache[view]
        v = self._load(self.dir, view)
        self.loads += 1
        self._cache[view] = v
        while len(self._cache) > self.capacity:
            self._cache.popitem(last=False)  # the least recently used
        return v

    def window(self, views: Sequence[int]) -> List[FusionView]:
        """The views ``views`` (a reference and its sources), all resident together.

        Raises:
            ValueError: when they are more than the capacity (one would be evicted by another).
        """
        if len(set(views)) > self.capacity:
            raise ValueError(f"a window of {len(set(views))} views does not fit a cache of {self.capacity}")
        return [self[v] for v in views]

    def resident(self) -> List[int]:
        """The cached view ids, least recently used first."""
        return list(self._cache)

    def __len__(self) -> int:
        return len(self._cache)

    def __contains__(self, view: int) -> bool:
        return (self.dir / "depth_est" / f"{view:08d}.pfm").exists()


__all__ = ["FusionView", "ViewStore", "load_view", "check_view_files"]
