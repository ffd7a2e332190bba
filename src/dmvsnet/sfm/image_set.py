"""The photos of one scene: listing a folder, reading sizes, and the one image size a scene gets.

Photos are read as photo viewers show them, by :func:`read_photo`: their EXIF orientation applied, every
mode and bit depth converted (:mod:`dmvsnet.io.image_modes`), shrunk to the run's ``max_size`` and
under Pillow's pixel limit (:func:`dmvsnet.io.images.pixel_limit`: a 200 Mpx photo is read at half size).

The network wants a single image size per scene. Photos whose aspect ratios agree within a tolerance
(e.g. undistorted views a pixel or two apart) are resized to the most common size, their intrinsics
scaled with them; photos of different shapes (portrait mixed with landscape, crops) are refused rather
than stretched.
"""
from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from dmvsnet.errors import DMVSNetError, FormatError, PathLike
from dmvsnet.io.images import (HEIF_SUFFIXES, IMAGE_SUFFIXES, JPEG_FORMATS, Size, image_size, open_image,
                               orientation, pixel_limit, read_image_uint8, read_size, scaled_size)

log = logging.getLogger(__name__)

_RAW_SUFFIXES = (".dng", ".cr2", ".cr3", ".crw", ".nef", ".nrw", ".arw", ".srf", ".sr2", ".raf", ".orf",
                 ".rw2", ".pef", ".srw", ".x3f", ".3fr", ".iiq", ".raw")
_VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv", ".m4v", ".webm", ".mts")
_SHOWN = 10  # skipped files named in the warning


@dataclass(frozen=True)
class PhotoListing:
    """The files of a photo folder: ``names``, the photos (sorted); ``skipped``, ``(name, why)`` for the
    other files (hidden files and sub-folders aside)."""

    names: List[str]
    skipped: List[Tuple[str, str]]


def _why_skipped(suffix: str) -> str:
    if suffix in HEIF_SUFFIXES:
        return "HEIC/HEIF photo: pip install pillow-heif to read it"
    if suffix in _RAW_SUFFIXES:
        return "camera raw file: convert it to JPEG or TIFF"
    if suffix in _VIDEO_SUFFIXES:
        return "video: extract its frames as photos first (e.g. ffmpeg -i IN -r 2 frame_%04d.png)"
    return f"not an image format read here ({suffix or 'no suffix'})"


def describe_skipped(skipped: Sequence[Tuple[str, str]], limit: int = _SHOWN) -> str:
    """``name (why); ...`` for the first ``limit`` skipped files, ``...`` for the rest."""
    shown = "; ".join(f"{name} ({why})" for name, why in skipped[:limit])
    return shown + ("; ..." if len(skipped) > limit else "")


def scan_images(folder: PathLike) -> PhotoListing:
    """The photos directly inside ``folder`` (suffixes :data:`dmvsnet.io.images.IMAGE_SUFFIXES`, any
    case) and the files skipped, with a warning naming them and why.

    Raises:
        DMVSNetError: when the folder does not exist or holds no photos.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DMVSNetError(f"{folder}: no such folder (give the folder that holds the photos)")
    names, skipped = [], []
    for p in sorted(folder.iterdir(), key=lambda p: p.name):
        if p.name.startswith(".") or not p.is_file():
            continue
        suffix = p.suffix.lower()
        if suffix in IMAGE_SUFFIXES:
            names.append(p.name)
        else:
            skipped.append((p.name, _why_skipped(suffix)))
    if not names:
        left = f"; skipped: {describe_skipped(skipped)}" if skipped else ""
        raise DMVSNetError(f"{folder}: no images found (expected photos such as .jpg, .png, .tif, .webp "
                           f"files directly in this folder){left}")
    if skipped:
        log.warning("%s: %d file(s) skipped, %d photos read: %s", folder, len(skipped), len(names),
                    describe_skipped(skipped))
    return PhotoListing(names, skipped)


def list_images(folder: PathLike) -> List[str]:
    """Sorted names of the photos directly inside ``folder`` (see :func:`scan_images`)."""
    return scan_images(folder).names


def photo_size(path: PathLike, max_side: Optional[int] = None) -> Size:
    """The ``(h, w)`` :func:`read_photo` reads ``path`` at, from its header."""
    return read_size(image_size(path, upright=True), max_side, pixel_limit())


def read_photo(path: PathLike, max_side: Optional[int] = None) -> np.ndarray:
    """A photo as uint8 ``(H, W, 3)`` RGB as it is shown (EXIF orientation applied), shrunk so its longer
    side is at most ``max_side`` and its pixels at most :func:`dmvsnet.io.images.pixel_limit`."""
    return read_image_uint8(path, max_side, pixel_limit(), upright=True)


def verify_images(folder: PathLike, names: Sequence[str], max_side: Optional[int] = None) -> List[Size]:
    """Decode every named photo fully (a truncated file fails here, not later): the ``(h, w)`` each is
    read at by :func:`read_photo`."""
    return [read_photo(Path(folder) / name, max_side).shape[:2] for name in names]


def exif_camera(path: PathLike) -> Tuple[Optional[str], Optional[str], Optional[float]]:
    """``(make, model, focal length in mm)`` from a photo's EXIF; None for what is missing."""
    try:
        with open_image(path) as img:
            exif = img.getexif()
            focal = exif.get_ifd(0x8769).get(37386)  # Exif IFD, FocalLength
            return exif.get(271), exif.get(272), float(focal) if focal is not None else None
    except (FormatError, OSError, ValueError, TypeError, ZeroDivisionError):
        return None, None, None


def plain_jpeg(path: PathLike, size: Size) -> bool:
    """Whether ``path`` is an RGB or grey JPEG of ``size`` that no reader would rotate.

    Such a file can be copied into a scene as is. One with an EXIF orientation other than 1 cannot:
    Pillow and COLMAP read its stored pixels, OpenCV would turn it. (An MPO file is a JPEG followed
    by more pictures, which every JPEG reader skips.) False for a file Pillow cannot open.
    """
    try:
        with open_image(path) as img:
            return (img.format in JPEG_FORMATS and (img.height, img.width) == tuple(size)
                    and img.mode in ("RGB", "L") and orientation(img) == 1)
    except FormatError:
        return False


def _describe(groups: Dict[Size, List[str]]) -> str:
    parts = []
    for (h, w), members in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        shown = ", ".join(members[:3]) + (", ..." if len(members) > 3 else "")
        parts.append(f"{w}x{h} ({len(members)}: {shown})")
    return "; ".join(parts)


def common_size(sizes: Sequence[Size], names: Sequence[str], aspect_tolerance: float = 0.01,
                max_size: Optional[int] = None) -> Size:
    """The single ``(height, width)`` a scene's images are written at.

    The most common size (ties: the larger), shrunk to ``max_size`` if given.

    Raises:
        DMVSNetError: when some image's aspect ratio differs from that size's by more than
            ``aspect_tolerance`` (relative), listing the sizes found and what to do.
    """
    if not sizes:
        raise DMVSNetError("no images")
    counts = Counter(sizes)
    target = max(counts, key=lambda s: (counts[s], s[0] * s[1]))
    aspect = target[1] / target[0]
    groups: Dict[Size, List[str]] = {}
    for size, name in zip(sizes, names):
        groups.setdefault(size, []).append(name)
    odd = [s for s in groups if abs((s[1] / s[0]) / aspect - 1.0) > aspect_tolerance]
    if odd:
        raise DMVSNetError(
            f"images have different shapes: {_describe(groups)}. A scene needs one image shape: rotate or "
            f"crop the photos to one shape, or leave out the ones of another shape")
    return scaled_size(target, max_size)


__all__ = ["Size", "PhotoListing", "scan_images", "list_images", "describe_skipped", "photo_size",
           "read_photo", "verify_images", "exif_camera", "plain_jpeg", "scaled_size", "common_size"]
