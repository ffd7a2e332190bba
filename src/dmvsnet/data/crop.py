"""Random crops of training samples: the same window of every view, with the principal points moved.

A network predicts best at the pixel scale it was trained at (objects as many pixels across, the same
disparities in pixels). Cropping renders made at the size users predict at keeps that scale while a
training step stays as cheap as the crop.

The reference view's window is random; each source view's window is centred where the reference
window's centre lands in that view (:func:`follow_windows`). With one window for every view, a
quarter-size crop of views tens of pixels of disparity apart lost much of what the reference window
sees; a cropped source keeps it in sight.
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


def _aligned(corner: float, room: int) -> int:
    """``corner`` rounded to a multiple of 4 inside ``[0, room]`` (``room`` the image less the crop)."""
    return int(min(max(4 * round(corner / 4), 0), 4 * (room // 4)))


def follow_windows(window: Tuple[int, int], size: Tuple[int, int], depth: float,
                   intrinsics: Sequence[np.ndarray], extrinsics: Sequence[np.ndarray],
                   image_shape: Tuple[int, int]) -> List[Tuple[int, int]]:
    """One window per view: the reference's ``window`` (``(y0, x0)``) first, then for each source view
    the window whose centre is where the reference window's centre pixel, at ``depth``, projects
    (corners on multiples of 4, inside ``image_shape``; the reference's window where the point is behind
    that camera). ``intrinsics`` 3x3 and ``extrinsics`` 4x4 world-to-camera, reference first.
    """
    (y0, x0), (ch, cw) = window, size
    h, w = image_shape
    centre = np.array([x0 + (cw - 1) / 2, y0 + (ch - 1) / 2, 1.0])
    k0, e0 = np.asarray(intrinsics[0], np.float64), np.asarray(extrinsics[0], np.float64)
    in_camera = depth * np.linalg.solve(k0, centre)
    world = e0[:3, :3].T @ (in_camera - e0[:3, 3])
    windows = [(int(y0), int(x0))]
    for k, e in zip(intrinsics[1:], extrinsics[1:]):
        k, e = np.asarray(k, np.float64), np.asarray(e, np.float64)
        seen = k @ (e[:3, :3] @ world + e[:3, 3])
        if not seen[2] > 0:
            windows.append(windows[0])
            continue
        u, v = seen[0] / seen[2], seen[1] / seen[2]
        windows.append((_aligned(v - (ch - 1) / 2, h - ch), _aligned(u - (cw - 1) / 2, w - cw)))
    return windows


def crop_views(images: Sequence[np.ndarray], intrinsics: Sequence[np.ndarray], depth: np.ndarray,
               window, size: Tuple[int, int]) -> Tuple[List[np.ndarray], List[np.ndarray], np.ndarray]:
    """Crop every view's ``(H, W, 3)`` image to ``size`` at its window and the reference ``(H, W)`` depth
    at the reference's: ``window`` is one ``(y0, x0)`` for all views or a list of one per view (as
    :func:`follow_windows` gives). Each 3x3 intrinsic matrix gets its principal point moved by its
    view's corner. The extrinsics do not change: a crop is the same camera with a smaller sensor.
    """
    ch, cw = size
    windows = [tuple(window)] * len(images) if np.ndim(window[0]) == 0 else [tuple(c) for c in window]
    if len(windows) != len(images):
        raise ValueError(f"{len(windows)} windows for {len(images)} views")
    out_images, out_k = [], []
    for im, k, (y0, x0) in zip(images, intrinsics, windows):
        out_images.append(np.ascontiguousarray(im[y0:y0 + ch, x0:x0 + cw]))
        k = np.array(k, dtype=np.float64, copy=True)
        k[0, 2] -= x0
        k[1, 2] -= y0
        out_k.append(k)
    y0, x0 = windows[0]
    return out_images, out_k, np.ascontiguousarray(depth[y0:y0 + ch, x0:x0 + cw])


__all__ = ["check_crop_size", "crop_window", "follow_windows", "crop_views"]
