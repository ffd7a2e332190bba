"""Real photographs to texture the photographic scenes with.

Sources, each optional: the sample photographs scikit-image and matplotlib ship, and the photo
collections of desktop-background packages installed on the machine (JPEG files under
``/usr/share/backgrounds`` and ``/usr/share/wallpapers``, e.g. Debian's ``mate-backgrounds`` or
``plasma-workspace-wallpapers``). Stereo benchmark images (scikit-image's Middlebury motorcycle pair)
are evaluation data and are never used; OpenCV's sample data is not read at all.
"""
from __future__ import annotations

import functools
import logging
import os
from pathlib import Path
from typing import List, Sequence, Tuple

import cv2
import numpy as np

logger = logging.getLogger(__name__)

# scikit-image samples that are photographs of real scenes (and ship with the package: no download)
SKIMAGE_PHOTOS = ("astronaut", "coffee", "chelsea", "rocket", "immunohistochemistry", "brick", "grass",
                  "gravel", "camera", "moon", "coins", "cat", "hubble_deep_field", "retina")
# never textures: evaluation data
EXCLUDED = ("stereo_motorcycle",)
PHOTO_DIRS = ("/usr/share/backgrounds", "/usr/share/wallpapers")
# the Debian packages whose photographs the shipped weights were trained with
PHOTO_PACKAGES = ("mate-backgrounds", "plasma-workspace-wallpapers", "ukui-wallpapers")
INSTALLED_PREFIX = "file:"  # bank names of photographs read from PHOTO_DIRS
MAX_SIDE = 1024  # photos are kept at most this large (memory; textures are resampled anyway)
MIN_SIDE = 256


def _fit(image: np.ndarray) -> np.ndarray:
    """float32 RGB in [0, 1], shrunk so the longer side is at most :data:`MAX_SIDE`."""
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    image = image[..., :3]
    if image.dtype != np.uint8:
        image = np.clip(image * (255.0 if image.max() <= 1.0 else 1.0), 0, 255).astype(np.uint8)
    h, w = image.shape[:2]
    scale = MAX_SIDE / max(h, w)
    if scale < 1:
        image = cv2.resize(image, (max(1, round(w * scale)), max(1, round(h * scale))),
                           interpolation=cv2.INTER_AREA)
    out = image.astype(np.float32) / 255.0
    out.setflags(write=False)
    return out


def _skimage_photos() -> List[Tuple[str, np.ndarray]]:
    try:
        import skimage.data
    except ImportError:
        return []
    out = []
    for name in SKIMAGE_PHOTOS:
        if name in EXCLUDED:
            continue
        try:
            out.append((f"skimage:{name}", _fit(np.asarray(getattr(skimage.data, name)()))))
        except Exception as e:  # a sample that needs a download, or an older scikit-image
            logger.debug("scikit-image sample %s unavailable: %s", name, e)
    return out


def _matplotlib_photos() -> List[Tuple[str, np.ndarray]]:
    try:
        import matplotlib
    except ImportError:
        return []
    path = Path(matplotlib.get_data_path()) / "sample_data" / "grace_hopper.jpg"
    image = cv2.imread(str(path), cv2.IMREAD_COLOR) if path.is_file() else None
    return [] if image is None else [("matplotlib:grace_hopper", _fit(image[..., ::-1]))]


def installed_photo_files(dirs: Sequence[str] = PHOTO_DIRS) -> List[Path]:
    """JPEG photographs of the installed background packages (previews left out), sorted."""
    files = []
    for d in dirs:
        if os.path.isdir(d):
            files += [p for p in Path(d).rglob("*") if p.suffix.lower() in (".jpg", ".jpeg")
                      and "screenshot" not in p.name.lower() and p.is_file()]
    return sorted(files)


def _file_photos(files: Sequence[Path]) -> List[Tuple[str, np.ndarray]]:
    out, seen = [], set()
    for p in files:
        # one size of each wallpaper (their folders hold several renditions of one picture)
        key = p.parent.parent.name if p.parent.name.startswith("images") else p.stem
        if key in seen:
            continue
        image = cv2.imread(str(p), cv2.IMREAD_REDUCED_COLOR_2)
        if image is None or min(image.shape[:2]) < MIN_SIDE:
            continue
        seen.add(key)
        out.append((f"{INSTALLED_PREFIX}{p}", _fit(image[..., ::-1])))
    return out


@functools.lru_cache(maxsize=None)
def photo_bank(include_installed: bool = True) -> Tuple[Tuple[str, ...], Tuple[np.ndarray, ...]]:
    """(names, images) of every photograph available here; at least the packaged samples.

    Raises:
        RuntimeError: no photograph at all could be loaded.
    """
    photos = _skimage_photos() + _matplotlib_photos()
    if include_installed:
        photos += _file_photos(installed_photo_files())
    if not photos:
        raise RuntimeError("no photographs found to texture scenes with (scikit-image is missing?)")
    logger.info("photo bank: %d photographs", len(photos))
    names, images = zip(*photos)
    return tuple(names), tuple(images)


def random_crop(image: np.ndarray, rng: np.random.Generator, min_fraction: float = 0.3) -> np.ndarray:
    """A random axis-aligned crop covering ``min_fraction`` .. 1 of each side, randomly flipped."""
    h, w = image.shape[:2]
    ch = int(h * rng.uniform(min_fraction, 1.0))
    cw = int(w * rng.uniform(min_fraction, 1.0))
    y, x = int(rng.integers(0, h - ch + 1)), int(rng.integers(0, w - cw + 1))
    crop = image[y:y + ch, x:x + cw]
    if rng.uniform() < 0.5:
        crop = crop[:, ::-1]
    return np.ascontiguousarray(crop)


__all__ = ["SKIMAGE_PHOTOS", "EXCLUDED", "PHOTO_DIRS", "photo_bank", "installed_photo_files", "random_crop"]
