"""Random crops of training samples: the same window of every view, with the principal points moved.

A network predicts best at the pixel scale it was trained at (objects as many pixels across, the same
disparities in pixels). Cropping renders made at the size users predict at keeps that scale while a
training step stays as cheap as the crop.
"""
from __future__ import annotations

from typing import List, Sequence, Tuple

import numpy as np


def check_crop_size(size: Sequence[int]) -> Tuple[int, int]:
    """``size`` as an ``(H, W)`` tuple of ints; ValueError unless it is two positive multiples of 32 (the
    network's input sizes)."""
    size = tuple(int(v) for v in size)
    if len(size) != 2 or min(size) <= 0 or size[0] % 32 or size[1] % 32:
        raise ValueError(f"crop must be two positive multiples of 32 (H W), got {size}")
    return size


def crop_window(image_shape: Tuple[int, int], size: Tuple[int, int], rng: np.random.Generator
                ) -> Tuple[int, int]:
    """A random top-left corner ``(y0, x0)`` of a ``size`` window inside ``image_shape`` (both
    ``(H, W)``), on multiples of 4 so the coarse stages' pixel grids stay aligned with the full image's.
    """
    (h, w), (ch, cw) = image_shape, size
    if ch > h or cw > w:
        raise ValueError(f"a {cw}x{ch} crop does not fit a {w}x{h} image")
    y0 = 4 * int(rng.integers(0, (h - ch) // 4 + 1))
    x0 = 4 * int(rng.integers(0, (w - cw) // 4 + 1))
    return y0, x0


def crop_views(images: Sequence[np.ndarray], intrinsics: Sequence[np.ndarray], depth: np.ndarray,
               window: Tuple[int, int], size: Tuple[int, int]
               ) -> Tuple[List[np.ndarray], List[np.ndarray], np.ndarray]:
    """Crop every view's ``(H, W, 3)`` image and the reference ``(H, W)`` depth to ``size`` at ``window``
    (``(y0, x0)``); each 3x3 intrinsic matrix gets its principal point moved by the corner. The
    extrinsics do not change: a crop is the same camera with a smaller sensor.
    """
    (y0, x0), (ch, cw) = window, size
    out_images = [np.ascontiguousarray(im[y0:y0 + ch, x0:x0 + cw]) for im in images]
    out_k = []
    for k in intrinsics:
        k = np.array(k, dtype=np.float64, copy=True)
        k[0, 2] -= x0
        k[1, 2] -= y0
        out_k.append(k)
    return out_images, out_k, np.ascontiguousarray(depth[y0:y0 + ch, x0:x0 + cw])


__all__ = ["check_crop_size", "crop_window", "crop_views"]
