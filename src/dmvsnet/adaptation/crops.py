"""Random crops of a view and its sources for the adaptation steps (``AdaptOptions.crop_h/crop_w``).

A step on a crop of the size the weights were trained at costs the same whatever size the scene is
predicted at, and the network sees its own scale of detail. The windows are those of training's
crops (:mod:`dmvsnet.data.crop`): the reference's at random, each source's around where the
reference window's centre lands; without a true depth here, at the middle of the scene's depth range
(in inverse depth, as the planes are spread). Pixels whose match still falls outside a source crop
are not seen by that source (and left out of the photometric loss, as at a view's border).
"""
from __future__ import annotations

import dataclasses
from typing import Tuple

import numpy as np

from dmvsnet.data.crop import crop_window, follow_windows
from dmvsnet.data.mvs_folder import ViewSample


def middle_depth(planes: np.ndarray) -> float:
    """The middle of the plane-sweep range in inverse depth: ``2 / (1 / first + 1 / last)``."""
    first, last = float(planes[0]), float(planes[-1])
    return 2.0 / (1.0 / first + 1.0 / last)


def random_crop(sample: ViewSample, size: Tuple[int, int], rng: np.random.Generator
                ) -> Tuple[ViewSample, Tuple[int, int]]:
    """``sample`` cropped to ``size`` = (height, width) (each side at most the view's), with each
    view's principal point moved by its window's corner (the extrinsics stay: a crop is the same
    camera with a smaller sensor).

    Args:
        sample: images ``(V, 3, H, W)``, intrinsics ``(V, 3, 3)`` at (H, W); rng: draws the reference
            window.
    Returns:
        the cropped sample (images ``(V, 3, h, w)``) and the reference window's corner ``(y0, x0)``.
    """
    shape = tuple(sample.images.shape[-2:])
    size = (min(size[0], shape[0]), min(size[1], shape[1]))
    if size == shape:
        return sample, (0, 0)
    windows = follow_windows(crop_window(shape, size, rng), size, middle_depth(sample.planes),
                             sample.intrinsics, sample.extrinsics, shape)
    (h, w) = size
    images = np.stack([sample.images[v, :, y0:y0 + h, x0:x0 + w] for v, (y0, x0) in enumerate(windows)])
    intrinsics = sample.intrinsics.copy()
    for v, (y0, x0) in enumerate(windows):
        intrinsics[v, 0, 2] -= x0
        intrinsics[v, 1, 2] -= y0
    return dataclasses.replace(sample, images=np.ascontiguousarray(images), intrinsics=intrinsics), windows[0]


__all__ = ["middle_depth", "random_crop"]
