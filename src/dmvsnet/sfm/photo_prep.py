"""The photos as structure from motion reads them: upright, 8-bit RGB, at most the run's size.

COLMAP decodes a photo's stored pixels itself: it ignores the EXIF orientation (a portrait photo would
be matched, and written into the scene, sideways), reads no WebP or HEIC, and reads 16-bit samples its
own way. So SfM runs on a work folder holding each photo under its own name: a JPEG that every reader
decodes alike and that needs no shrinking (:func:`dmvsnet.sfm.image_set.plain_jpeg`) is linked as is;
any other is read once by :func:`dmvsnet.sfm.image_set.read_photo` (modes converted, orientation
applied, shrunk) and written as a lossless PNG that carries the photo's EXIF without its orientation
tag (COLMAP takes its focal-length prior and GPS position from it). COLMAP and Pillow recognise a file
by its content, not its suffix, so the PNG keeps the photo's name (``a.webp``, ``b.jpg``) and the
model's image names stay the user's.
"""
from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path
from typing import Optional, Sequence, Tuple

from PIL import Image

from dmvsnet.errors import FormatError, PathLike
from dmvsnet.io.images import (ORIENTATION_TAG, ORIENTATIONS, Size, image_size, open_image, orientation,
                               pixel_limit, scaled_size)
from dmvsnet.sfm.image_set import photo_size, plain_jpeg, read_photo

log = logging.getLogger(__name__)


def _link(src: Path, dst: Path) -> None:
    """``dst`` pointing at ``src`` (a copy where the file system has no symbolic links)."""
    try:
        os.symlink(src.resolve(), dst)
    except OSError:
        shutil.copyfile(src, dst)


def _header(src: Path) -> Tuple[int, Optional[bytes]]:
    """The photo's EXIF orientation, and its EXIF block without the orientation tag (the pixels written
    are upright); ``(1, None)`` for a file only OpenCV reads (e.g. a float RGB TIFF)."""
    try:
        with open_image(src) as img:
            orient = orientation(img)
            try:
                exif = img.getexif()
                exif.pop(ORIENTATION_TAG, None)
                return orient, exif.tobytes() if len(exif) else None
            except Exception as e:  # a malformed block: the photo without it (Pillow raises many kinds)
                log.debug("%s: EXIF left out (%s)", src, e)
                return orient, None
    except FormatError:
        return 1, None


def _say_why(name: str, orient: int, shown: Size, read_at: Size, max_side: Optional[int]) -> None:
    """Log what reading a photo changed: its orientation, a shrink under the pixel limit."""
    if orient != 1:
        log.info("%s: EXIF orientation %d (%s): turned upright for SfM and the scene", name, orient,
                 ORIENTATIONS[orient])
    if read_at != scaled_size(shown, max_side):  # the pixel limit shrank it further than max_side asks
        log.info("%s: %dx%d photo (%.0f Mpx) read at %dx%d, under PIL.Image.MAX_IMAGE_PIXELS (%.0f Mpx)",
                 name, shown[1], shown[0], shown[0] * shown[1] / 1e6, read_at[1], read_at[0],
                 (pixel_limit() or 0) / 1e6)


def prepare_photos(images_dir: PathLike, names: Sequence[str], folder: PathLike,
                   max_side: Optional[int] = None) -> Path:
    """Write ``names`` of ``images_dir`` into the new folder ``folder`` as SfM reads them (module doc);
    ``max_side``: the longer side photos are shrunk to (the scene's ``--max-size``). Returns ``folder``.

    Raises:
        FormatError: a photo that cannot be read (see :func:`dmvsnet.io.images.read_image_uint8`).
    """
    images_dir, folder = Path(images_dir), Path(folder)
    folder.mkdir(parents=True)
    written = 0
    for name in names:
        src, dst = images_dir / name, folder / name
        if plain_jpeg(src, photo_size(src, max_side)):
            _link(src, dst)
            continue
        pixels = read_photo(src, max_side)
        orient, exif = _header(src)
        _say_why(name, orient, image_size(src, upright=True), pixels.shape[:2], max_side)
        extra = {"exif": exif} if exif else {}
        # compress_level 1: the folder lives for one run; size matters less than time
        Image.fromarray(pixels).save(dst, format="PNG", compress_level=1, **extra)
        written += 1
    if written:
        log.info("%d of %d photos converted for SfM (upright, 8-bit RGB%s)", written, len(names),
                 f", at most {max_side} pixels" if max_side else "")
    return folder


__all__ = ["prepare_photos"]
