"""Photometric training augmentation of the BlendedMVS fine-tuning: colour jitter (brightness, contrast,
in random order) then a small random motion blur. Pure numpy / OpenCV; every draw comes from the
generator passed in, so a seeded generator reproduces the augmentation exactly.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import cv2
import numpy as np

# ITU-R 601 luma, as an 8-bit greyscale conversion computes it
_LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)


def adjust_brightness(image: np.ndarray, factor: float) -> np.ndarray:
    """Blend with black: ``clip(factor * image)``. image ``(H, W, 3)`` in [0, 255]."""
    return np.clip(image * factor, 0, 255)


def adjust_contrast(image: np.ndarray, factor: float) -> np.ndarray:
    """Blend with the mean grey level m (rounded, as an 8-bit image's mean is):
    ``clip(m + factor (image - m))``."""
    mean = np.floor(float((image @ _LUMA).mean()) + 0.5)
    return np.clip(mean + factor * (image - mean), 0, 255)


def motion_blur_kernel(rng: np.random.Generator, max_kernel_size: int = 3) -> np.ndarray:
    """A normalised ``(k, k)`` line kernel (horizontal, vertical or either diagonal), Gaussian-weighted
    with variance k^2 / 16; k odd in [1, max_kernel_size]."""
    mode = rng.integers(4)
    k = int(rng.integers(0, (max_kernel_size + 1) // 2)) * 2 + 1
    c = (k - 1) // 2
    kernel = np.zeros((k, k))
    if mode == 0:
        kernel[c, :] = 1.0
    elif mode == 1:
        kernel[:, c] = 1.0
    elif mode == 2:
        kernel = np.eye(k)
    else:
        kernel = np.flip(np.eye(k), 0).copy()
    grid = np.repeat(np.arange(k)[:, None], k, axis=1)
    kernel *= np.exp(-((grid - c) ** 2 + (grid.T - c) ** 2) / (2.0 * k * k / 16.0))
    return kernel / kernel.sum()


@dataclass(frozen=True)
class Augmentation:
    """Photometric augmentation settings.

    brightness: factor drawn from ``[1 - b, 1 + b]``; contrast: factor range; motion_blur: the largest
    blur kernel (1 disables it).
    """

    brightness: float = 0.25
    contrast: Tuple[float, float] = (0.3, 1.5)
    motion_blur: int = 3

    @classmethod
    def blendedmvs(cls) -> "Augmentation":
        """The release's BlendedMVS fine-tuning augmentation."""
        return cls()

    def __call__(self, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Augment an ``(H, W, 3)`` float32 image in [0, 1]; returns the same layout."""
        img = image.astype(np.float32) * 255.0
        ops = [lambda x: adjust_brightness(x, rng.uniform(1 - self.brightness, 1 + self.brightness)),
               lambda x: adjust_contrast(x, rng.uniform(*self.contrast))]
        for i in rng.permutation(len(ops)):
            img = np.round(ops[i](img))  # jitter works on 8-bit images
        if self.motion_blur > 1:
            img = cv2.filter2D(img.astype(np.float32), -1, motion_blur_kernel(rng, self.motion_blur))
        return (img / 255.0).astype(np.float32)


__all__ = ["Augmentation", "adjust_brightness", "adjust_contrast", "motion_blur_kernel"]
