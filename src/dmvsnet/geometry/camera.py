"""Intrinsics of a resized image: the package's one rule for rescaling a pinhole camera matrix.

Convention (MVSNet's, and so the released pipeline's): pixel ``(x, y)`` of an image is the point
``(x, y)`` of the camera's image plane, the ray ``K^-1 (x, y, 1)``, and an image resized by
``(sx, sy)`` (new width / width, new height / height) has pixel ``(x, y)`` at ``(sx x, sy y)``. So
the rescaled K is K with its first row times ``sx`` and its second row times ``sy`` (focal lengths,
skew and principal point alike).

This is not the pixel-centre mapping ``(x + 0.5) s - 0.5`` that ``cv2.resize`` uses for the pixels
themselves (:func:`~dmvsnet.io.images.resize_rgb8`); the two differ by ``0.5 (s - 1)`` px. The
networks were trained on cameras rescaled by rows, so predicting, training, evaluating and exporting
keep that rule; importing COLMAP's cameras, whose origin is a pixel's corner, converts to it there
(:mod:`dmvsnet.sfm.colmap_import`).
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Optional, Tuple, TypeVar

import numpy as np

if TYPE_CHECKING:  # torch only for the type: the numpy callers need not import it
    import torch

    Intrinsics = TypeVar("Intrinsics", np.ndarray, torch.Tensor)
else:
    Intrinsics = TypeVar("Intrinsics")


def scaled_intrinsics(intrinsic: Intrinsics, sx: float, sy: Optional[float] = None) -> Intrinsics:
    """``intrinsic`` ``(..., 3, 3)`` (numpy array or torch tensor) of an image resized by ``(sx, sy)``
    (``sy`` defaults to ``sx``): a copy of the same type and dtype with rows 0 and 1 times ``sx`` and
    ``sy``, row 2 unchanged (see the module doc for the pixel convention).

    The product is taken in the input's dtype, so a float32 K gives exactly what ``k[:2] *= s`` on a
    float32 array gives; round or widen the input first to choose the precision.
    """
    sy = sx if sy is None else sy
    # a tensor has clone(), an array has not: no torch import for the numpy paths
    k = intrinsic.clone() if hasattr(intrinsic, "clone") else np.array(intrinsic, copy=True)
    k[..., 0, :] *= sx
    k[..., 1, :] *= sy
    return k


def resized_intrinsics(intrinsic: Intrinsics, size: Tuple[int, int], new_size: Tuple[int, int]
                       ) -> Intrinsics:
    """``intrinsic`` ``(..., 3, 3)`` of an image of ``size`` ``(h, w)`` resized to ``new_size``
    ``(new_h, new_w)``: :func:`scaled_intrinsics` by ``(new_w / w, new_h / h)``."""
    (h, w), (new_h, new_w) = size, new_size
    return scaled_intrinsics(intrinsic, 1.0 * new_w / w, 1.0 * new_h / h)


__all__ = ["scaled_intrinsics", "resized_intrinsics"]
