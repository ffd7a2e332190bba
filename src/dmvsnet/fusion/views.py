"""Depth views for fusion: in memory (:class:`FusionView`) or loaded lazily from a prediction folder
with a small cache, so memory is bounded by a few views whatever the scene size."""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional

import numpy as np
from PIL import Image

from dmvsnet.errors import FormatError
from dmvsnet.io import read_cam, read_pfm


@dataclass
class FusionView:
    """depth ``(H, W)`` (0 = invalid); confidence ``(H, W)`` or dict with keys 'final', 'stage1',
    'stage2'; image ``(H, W, 3)`` uint8 (or float in [0, 1]); intrinsic (3, 3) at (H, W);
    extrinsic (4, 4) world-to-camera."""

    depth: np.ndarray
    confidence: object
    image: Optional[np.ndarray]
    intrinsic: np.ndarray
    extrinsic: np.ndarray

    def confidences(self) -> Dict[str, np.ndarray]:
        if isinstance(self.confidence, dict):
            final = self.confidence["final"]
            return {"final": final, "stage1": self.confidence.get("stage1", final),
                    "stage2": self.confidence.get("stage2", final)}
        return {"final": self.confidence, "stage1": self.confidence, "stage2": self.confidence}

    def colors_uint8(self) -> np.ndarray:
        if self.image is None:
            return np.full(self.depth.shape + (3,), 255, np.uint8)
        if self.image.dtype == np.uint8:
            return self.image
        return np.clip(self.image * 255, 0, 255).astype(np.uint8)


def check_depth(depth: np.ndarray, path) -> np.ndarray:
    if depth.ndim != 2:
        raise FormatError(path, f"depth map must have one channel, got shape {depth.shape}")
    if (depth < 0).any():
        r, c = np.argwhere(depth < 0)[0]
        raise FormatError(path, f"negative depth {depth[r, c]} at row {r}, column {c}")
    return depth


def load_view(scene_out: Path, view: int) -> FusionView:
    """A view of ``dmvsnet predict``'s output layout (depth, confidence, cam, image)."""
    dpath = scene_out / "depth_est" / f"{view:08d}.pfm"
    depth = check_depth(read_pfm(dpath), dpath)
    cdir = scene_out / "confidence"
    conf = {"final": read_pfm(cdir / f"{view:08d}.pfm")}
    for stage in ("stage1", "stage2"):
        p = cdir / f"{view:08d}_{stage}.pfm"
        if p.exists():
            conf[stage] = read_pfm(p)
    for name, c in conf.items():
        if c.shape != depth.shape:
            raise FormatError(cdir / f"{view:08d}.pfm", f"{name} confidence is {c.shape}, depth is {depth.shape}")
    cam = read_cam(scene_out / "cams" / f"{view:08d}_cam.txt")
    ipath = scene_out / "images" / f"{view:08d}.jpg"
    image = None
    if ipath.exists():
        try:
            with Image.open(ipath) as im:
                image = np.asarray(im.convert("RGB"))
        except OSError as e:
            raise FormatError(ipath, f"not a readable image: {e}") from None
        if image.shape[:2] != depth.shape:
            raise FormatError(ipath, f"image is {image.shape[1]}x{image.shape[0]} but the depth map is "
                                     f"{depth.shape[1]}x{depth.shape[0]}")
    return FusionView(depth, conf, image, cam.intrinsic, cam.extrinsic)


class ViewStore:
    """Mapping view id -> FusionView over a prediction folder, keeping at most ``capacity`` views."""

    def __init__(self, scene_out: Path, capacity: int = 16):
        self.dir = Path(scene_out)
        self.capacity = capacity
        self._cache: "OrderedDict[int, FusionView]" = OrderedDict()

    def __getitem__(self, view: int) -> FusionView:
        if view in self._cache:
            self._cache.move_to_end(view)
            return self._cache[view]
        v = load_view(self.dir, view)
        self._cache[view] = v
        while len(self._cache) > self.capacity:
            self._cache.popitem(last=False)
        return v

    def __contains__(self, view: int) -> bool:
        return (self.dir / "depth_est" / f"{view:08d}.pfm").exists()


__all__ = ["FusionView", "ViewStore", "load_view", "check_depth"]
