"""Image reading and writing.

Every image is read here, by one reader: Pillow decodes it (the decoder the reference pipeline uses, so
pixel values match) and :mod:`dmvsnet.io.image_modes` turns each mode and bit depth into 8-bit RGB (16-bit
colour PNGs/TIFFs, which Pillow truncates, and TIFFs Pillow cannot open, such as float RGB, are decoded
by OpenCV instead). Reading can shrink an image as it decodes (JPEG's DCT scaling, ``Image.draft``), so a
photo larger than what a run needs never has to be decoded whole; Pillow's decompression-bomb limit is
applied to the pixels actually decoded (see :func:`decode_limit`). A photo's EXIF orientation is applied
on request only: the cameras of an MVS scene describe its images' stored pixels (COLMAP reads those).

Writing goes through OpenCV (JPEG quality 95, as the field's tools write them).
"""
from __future__ import annotations

import contextlib
import logging
import threading
from pathlib import Path
from typing import Iterator, Optional, Tuple

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from dmvsnet.errors import FormatError, PathLike
from dmvsnet.io.atomic import atomic_path
from dmvsnet.io.image_modes import array_to_rgb8, decodes_16_bit_to_8, pillow_to_rgb8

log = logging.getLogger(__name__)

try:  # HEIC/HEIF (phones' default format) when the optional plugin is installed
    from pillow_heif import register_heif_opener
except ImportError:  # pragma: no cover - depends on the environment
    HEIF = False
else:  # pragma: no cover - depends on the environment
    register_heif_opener()
    HEIF = True

Size = Tuple[int, int]  # (height, width)
JPEG_FORMATS = ("JPEG", "MPO")  # MPO: a JPEG followed by more pictures (many phones and 3-D cameras)
ORIENTATION_TAG = 274  # EXIF Orientation
# EXIF orientation -> the transpose that shows the photo upright (the table PIL.ImageOps.exif_transpose
# uses; 6: the camera was turned clockwise, the stored picture must be turned 90 degrees clockwise)
_TRANSPOSE = {2: Image.Transpose.FLIP_LEFT_RIGHT, 3: Image.Transpose.ROTATE_180,
              4: Image.Transpose.FLIP_TOP_BOTTOM, 5: Image.Transpose.TRANSPOSE, 6: Image.Transpose.ROTATE_270,
              7: Image.Transpose.TRANSVERSE, 8: Image.Transpose.ROTATE_90}
ORIENTATIONS = {2: "mirrored left-right", 3: "turned 180 degrees", 4: "mirrored top-bottom",
                5: "mirrored and turned 90 degrees counter-clockwise", 6: "turned 90 degrees clockwise",
                7: "mirrored and turned 90 degrees clockwise", 8: "turned 90 degrees counter-clockwise"}
# Photo formats read (those this Pillow build opens are kept): raster formats cameras, phones and image
# editors write. Vector and document formats (EPS, WMF), icons and video are left out.
_PHOTO_SUFFIXES = (".jpg", ".jpeg", ".jpe", ".jfif", ".png", ".apng", ".bmp", ".dib", ".tif", ".tiff",
                   ".webp", ".gif", ".avif", ".jp2", ".j2k", ".jpx", ".jpf", ".ppm", ".pgm", ".pbm", ".pnm",
                   ".tga", ".qoi", ".pcx", ".sgi", ".psd")
HEIF_SUFFIXES = (".heic", ".heif", ".hif")
_OPENABLE = {ext for ext, fmt in Image.registered_extensions().items() if fmt in Image.OPEN}
IMAGE_SUFFIXES = tuple(s for s in _PHOTO_SUFFIXES if s in _OPENABLE) + (HEIF_SUFFIXES if HEIF else ())
# Pillow's bomb limit is a module global: it is lifted while a file's header is read (below), so the
# lock keeps readers in other threads from taking the lifted value for the limit.
_LIMIT_LOCK = threading.Lock()


def decode_limit() -> Optional[int]:
    """The most pixels decoded at once: twice ``PIL.Image.MAX_IMAGE_PIXELS`` (where Pillow itself
    refuses a file as a decompression bomb; None: no limit)."""
    with _LIMIT_LOCK:
        limit = Image.MAX_IMAGE_PIXELS
    return None if limit is None else 2 * int(limit)


def pixel_limit() -> Optional[int]:
    """``PIL.Image.MAX_IMAGE_PIXELS`` (Pillow warns above it): the most pixels a scene's images get."""
    with _LIMIT_LOCK:
        return Image.MAX_IMAGE_PIXELS


def _open_header(path: PathLike) -> Image.Image:
    # Pillow checks the bomb limit when it opens a file, on the full size, before draft() can ask for
    # a reduced decode; the limit is checked by _check_decode on the size actually decoded instead.
    with _LIMIT_LOCK:
        limit = Image.MAX_IMAGE_PIXELS
        Image.MAX_IMAGE_PIXELS = None
        try:
            return Image.open(path)
        finally:
            Image.MAX_IMAGE_PIXELS = limit


_NOT_AN_IMAGE = (UnidentifiedImageError, OSError, SyntaxError, ValueError)


def _open_error(path: PathLike, error: Exception) -> FormatError:
    if isinstance(error, FileNotFoundError):
        return FormatError(path, "image not found")
    return FormatError(path, f"not a readable image: {error}")


@contextlib.contextmanager
def open_image(path: PathLike) -> Iterator[Image.Image]:
    """The Pillow image of ``path``, header read, pixels not decoded; a missing file or one that is no
    image becomes a :class:`FormatError` naming it."""
    try:
        img = _open_header(path)
    except _NOT_AN_IMAGE as e:
        raise _open_error(path, e) from None
    with img:
        yield img


def orientation(img: Image.Image) -> int:
    """The EXIF orientation of an opened image (1: upright or none; unknown values count as 1)."""
    try:
        value = img.getexif().get(ORIENTATION_TAG, 1)
    except Exception:  # a malformed EXIF block: the pixels are still good (Pillow raises many kinds)
        return 1
    return value if value in _TRANSPOSE else 1


def image_orientation(path: PathLike) -> int:
    """The EXIF orientation of the image at ``path`` (1: upright), from its header."""
    with open_image(path) as img:
        return orientation(img)


def transposed_size(size: Size, orient: int) -> Size:
    """``(h, w)`` of a stored image as shown with EXIF orientation ``orient`` (5-8 swap the sides)."""
    return (size[1], size[0]) if orient in (5, 6, 7, 8) else size


def scaled_size(size: Size, max_side: Optional[int]) -> Size:
    """``size`` shrunk (aspect kept) so its longer side is at most ``max_side``; never enlarged."""
    h, w = size
    if max_side is None or max(h, w) <= max_side:
        return h, w
    s = max_side / max(h, w)
    return max(1, int(round(h * s))), max(1, int(round(w * s)))


def read_size(size: Size, max_side: Optional[int] = None, max_pixels: Optional[int] = None) -> Size:
    """The ``(h, w)`` an image of ``size`` is read at: shrunk so its longer side is at most ``max_side``,
    then halved (1/2, 1/4, ..., the scales JPEG decodes at) until it has at most ``max_pixels``."""
    h, w = scaled_size(size, max_side)
    scale = 1
    while max_pixels is not None and (h // scale) * (w // scale) > max_pixels and min(h, w) // scale > 1:
        scale *= 2
    # floor, not ceil: draft() then picks this scale (it needs size // target >= scale)
    return (max(1, h // scale), max(1, w // scale)) if scale > 1 else (h, w)


def image_size(path: PathLike, upright: bool = False) -> Size:
    """``(height, width)`` of an image without decoding its pixels (those Pillow does not know, which
    :func:`read_image_uint8` reads with OpenCV, are decoded); ``upright``: as shown, after its EXIF
    orientation."""
    try:
        img = _open_header(path)
    except UnidentifiedImageError as e:
        return _read_unidentified(path, _open_error(path, e)).shape[:2]
    except _NOT_AN_IMAGE as e:
        raise _open_error(path, e) from None
    with img:
        w, h = img.size
        return transposed_size((h, w), orientation(img)) if upright else (h, w)


def _too_large(path: PathLike, size: Size, limit: int, reducible: bool) -> FormatError:
    h, w = size
    how = ("shrink it, or give sfm/reconstruct a --max-size: they read JPEGs at a reduced size" if reducible
           else "shrink it or save it as JPEG (which sfm/reconstruct read at a reduced size)")
    return FormatError(path, f"{w}x{h} pixels ({h * w:,}) is more than the {limit:,} decoded at once (twice "
                             f"PIL.Image.MAX_IMAGE_PIXELS, Pillow's decompression-bomb limit); {how}")


def _load(img: Image.Image, path: PathLike) -> None:
    try:
        img.load()
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):  # GIF frames, TIFF tiles
        raise _too_large(path, (img.height, img.width), decode_limit() or 0, False) from None
    except (OSError, SyntaxError, ValueError, EOFError) as e:
        raise FormatError(path, f"not a readable image: {e}") from None


def _read_opencv(path: PathLike) -> Optional[np.ndarray]:
    """The stored samples (any depth, OpenCV's BGR order), or None where OpenCV cannot read the file."""
    try:
        data = np.fromfile(str(path), dtype=np.uint8)  # not imread: it takes no non-ASCII paths on Windows
        return cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    except (OSError, cv2.error):
        return None


def _decode(img: Image.Image, path: PathLike, target: Size) -> np.ndarray:
    """``img``'s pixels as uint8 RGB, decoded at the smallest JPEG scale at least ``target`` (stored
    orientation); not resized to it."""
    jpeg = img.format in JPEG_FORMATS
    if jpeg and target != (img.height, img.width):
        img.draft(None, (target[1], target[0]))  # changes img.size to the scale it will decode at
    limit = decode_limit()
    if limit is not None and img.width * img.height > limit:
        raise _too_large(path, (img.height, img.width), limit, jpeg)
    if decodes_16_bit_to_8(img):
        pixels = _read_opencv(path)
        if pixels is not None and pixels.shape[:2] == (img.height, img.width):
            return array_to_rgb8(pixels, path, bgr=pixels.ndim == 3)
        raise FormatError(path, f"a {img.format} image with 16-bit colour that OpenCV cannot decode; save it "
                                f"with 8 bits per channel")
    _load(img, path)
    return pillow_to_rgb8(img, path)


def _read_unidentified(path: PathLike, error: FormatError) -> np.ndarray:
    """A file Pillow does not know (e.g. a float RGB TIFF) as OpenCV reads it, else ``error``."""
    pixels = _read_opencv(path)
    if pixels is None:
        raise error
    limit = decode_limit()
    if limit is not None and pixels.shape[0] * pixels.shape[1] > limit:
        raise _too_large(path, pixels.shape[:2], limit, False)
    return array_to_rgb8(pixels, path, bgr=pixels.ndim == 3)


def resize_rgb8(image: np.ndarray, size: Size) -> np.ndarray:
    """Resize ``(H, W, 3)`` uint8 to ``size`` with pixel centres mapped as (x + 0.5) * s - 0.5.

    Area averaging when shrinking (no aliasing), bilinear when enlarging.
    """
    h, w = size
    if image.shape[:2] == (h, w):
        return image
    shrink = h * w < image.shape[0] * image.shape[1]
    return cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def read_image_uint8(path: PathLike, max_side: Optional[int] = None, max_pixels: Optional[int] = None,
                     upright: bool = False) -> np.ndarray:
    """Read an image as uint8 ``(H, W, 3)`` RGB, every mode and bit depth converted by the rules of
    :mod:`dmvsnet.io.image_modes`.

    Args:
        max_side, max_pixels: read it shrunk to :func:`read_size` (JPEGs decoded at a reduced scale,
            then area-averaged); by default at its size.
        upright: apply its EXIF orientation (as photo viewers show it); by default the stored pixels.

    Raises:
        FormatError: missing, not an image, truncated, a mode or value range without a rule, or more
            pixels to decode than :func:`decode_limit` (naming the file).
    """
    try:
        img = _open_header(path)
    except UnidentifiedImageError as e:
        image, orient = _read_unidentified(path, _open_error(path, e)), 1
        target = read_size(image.shape[:2], max_side, max_pixels)
    except _NOT_AN_IMAGE as e:
        raise _open_error(path, e) from None
    else:
        with img:
            orient = orientation(img) if upright else 1
            target = read_size((img.height, img.width), max_side, max_pixels)
            image = _decode(img, path, target)
    image = resize_rgb8(image, target)
    if orient != 1:
        image = np.ascontiguousarray(np.asarray(Image.fromarray(image).transpose(_TRANSPOSE[orient])))
    return image


def read_image(path: PathLike) -> np.ndarray:
    """Read an image as float32 ``(H, W, 3)`` RGB in [0, 1] (every mode converted, see
    :func:`read_image_uint8`)."""
    return read_image_uint8(path).astype(np.float32) / 255.0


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
           "check_image_complete", "open_image", "orientation", "image_orientation", "transposed_size",
           "scaled_size", "read_size", "resize_rgb8", "decode_limit", "pixel_limit", "ORIENTATIONS", "Size",
           "HEIF", "HEIF_SUFFIXES", "JPEG_FORMATS"]
