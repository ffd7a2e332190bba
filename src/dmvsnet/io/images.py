"""Image reading and writing.

Images are read with Pillow (the decoder the reference pipeline uses, so pixel values match) and
returned as float32 RGB in [0, 1]; writing goes through OpenCV (JPEG quality 95, as the field's
tools write them).
"""
from __future__ import annotations

from pathlib import Path
from typing import Tuple

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from dmvsnet.errors import FormatError, PathLike
from dmvsnet.io.atomic import atomic_path

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff")


def read_image_uint8(path: PathLike) -> np.ndarray:
    """Read an image as uint8 ``(H, W, 3)`` RGB (grey/alpha images are converted)."""
    try:
        with Image.open(path) as img:
            img.load()
            if img.mode != "RGB":
                img = img.convert("RGB")
            return np.array(img, dtype=np.uint8)
    except FileNotFoundError:
        raise FormatError(path, "image not found") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as e:
        raise FormatError(path, f"not a readable image: {e}") from None


def read_image(path: PathLike) -> np.ndarray:
    """Read an image as float32 ``(H, W, 3)`` RGB in [0, 1] (grey/alpha images are converted)."""
    return read_image_uint8(path).astype(np.float32) / 255.0


def image_size(path: PathLike) -> Tuple[int, int]:
    """``(height, width)`` of an image without decoding its pixels."""
    try:
        with Image.open(path) as img:
            w, h = img.size
    except FileNotFoundError:
        raise FormatError(path, "image not found") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as e:
        raise FormatError(path, f"not a readable image: {e}") from None
    return h, w


def check_image_complete(path: PathLike) -> None:
    """Raise a :class:`FormatError` if a JPEG or PNG file is cut short: a JPEG must hold its end-of-image
    marker near its end, a PNG its IEND chunk. Reads only the file's last bytes, so every image of a
    scene can be checked before any work starts."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            head = f.read(8)
            size = f.seek(0, 2)
            f.seek(max(0, size - 4096))
            tail = f.read()
    except OSError as e:
        raise FormatError(path, f"cannot read: {e.strerror}") from None
    if head[:3] == b"\xff\xd8\xff" and b"\xff\xd9" not in tail:
        raise FormatError(path, f"JPEG is truncated ({size} bytes, no end-of-image marker)")
    if head == b"\x89PNG\r\n\x1a\n" and b"IEND" not in tail[-64:]:
        raise FormatError(path, f"PNG is truncated ({size} bytes, no IEND chunk)")


def to_uint8(image: np.ndarray) -> np.ndarray:
    """float [0, 1] -> uint8 by truncation (as the reference writes its images); uint8 passes through."""
    image = np.asarray(image)
    if image.dtype == np.uint8:
        return image
    return np.clip(image * 255, 0, 255).astype(np.uint8)


def write_image(path: PathLike, image: np.ndarray, jpeg_quality: int = 95) -> None:
    """Write an RGB (H, W, 3) or grey (H, W) image, float in [0, 1] or uint8, atomically."""
    img = to_uint8(image)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    suffix = Path(path).suffix.lower()
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if suffix in (".jpg", ".jpeg") else []
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), img, params):
            raise FormatError(path, f"cannot write an image with suffix {suffix!r}")


__all__ = ["read_image", "read_image_uint8", "write_image", "image_size", "to_uint8", "IMAGE_SUFFIXES",
           "check_image_complete"]
