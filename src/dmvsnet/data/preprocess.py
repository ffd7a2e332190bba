"""Test-time preprocessing of the released pipeline: fit the image inside the maximum size, floor
both sides to a multiple of 32, scale the intrinsics to match."""
from __future__ import annotations

from typing import Tuple

import cv2
import numpy as np

from dmvsnet.geometry.camera import resized_intrinsics

SIZE_BASE = 32


def inference_size(height: int, width: int, max_h: int, max_w: int, base: int = SIZE_BASE) -> Tuple[int, int]:
    """``(new_h, new_w)``: shrink to fit ``max_h x max_w`` keeping the aspect ratio (never enlarge),
    then floor each side to a multiple of ``base``."""
    if height > max_h or width > max_w:
        scale = 1.0 * max_h / height
        if scale * width > max_w:
            scale = 1.0 * max_w / width
        new_w, new_h = scale * width // base * base, scale * height // base * base
    else:
        new_w, new_h = 1.0 * width // base * base, 1.0 * height // base * base
    return int(new_h), int(new_w)


def resize_view(image: np.ndarray, intrinsic: np.ndarray, new_h: int, new_w: int
                ) -> Tuple[np.ndarray, np.ndarray]:
    """Resize ``image`` (H, W, 3) float32 bilinearly and scale ``intrinsic`` (3, 3) float32 to match."""
    h, w = image.shape[:2]
    k = resized_intrinsics(intrinsic, (h, w), (new_h, new_w))
    if (h, w) != (new_h, new_w):
        image = cv2.resize(image, (new_w, new_h))
    return image, k


__all__ = ["SIZE_BASE", "inference_size", "resize_view"]
