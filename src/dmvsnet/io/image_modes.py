"""Pixels of every image mode as 8-bit RGB, by stated rules; a mode without a rule is refused by name.

Pillow's ``convert("RGB")`` is right for the 8-bit modes but clips wider ones: a 16-bit grey PNG
(mode ``I;16``) comes out white, and Pillow decodes 16-bit colour PNGs and TIFFs by dropping the low
byte. The rules here:

========================  =================================================================
mode                      8-bit RGB
========================  =================================================================
1, L                      grey replicated (1-bit: 0 or 255)
P, PA                     the palette's colours (transparency dropped)
RGB, RGBX                 as stored
LA, RGBA                  alpha dropped (not composited over a background)
CMYK                      naive: R = (255 - C)(255 - K) / 255 (no colour profile)
YCbCr                     JPEG's (JFIF) conversion
I;16, I;16L/B/N           v * 255 / 65535, rounded (16-bit colour likewise, per channel)
I (32-bit integer)        values 0..65535 as 16-bit; other values are refused
F (32-bit float)          values 0..1 as v * 255, rounded; other values (or NaN) are refused
others (LAB, HSV, ...)    refused: save the image as 8- or 16-bit RGB or grey
========================  =================================================================
"""
from __future__ import annotations

import numpy as np
from PIL import Image

from dmvsnet.errors import FormatError, PathLike

SIXTEEN_BIT_MODES = ("I;16", "I;16L", "I;16B", "I;16N")
# modes whose conversion Pillow does exactly as the table above says
_PILLOW_CONVERTS = ("1", "L", "P", "RGB", "RGBX", "CMYK", "YCbCr")
_NUMERIC_MODES = SIXTEEN_BIT_MODES + ("I", "F")
_DROP_ALPHA = ("LA", "PA", "RGBA")


def uint16_to_uint8(values: np.ndarray) -> np.ndarray:
    """16-bit values to 8 bits as ``round(v * 255 / 65535)`` = ``round(v / 257)``.

    In integers: ``(v + 128) // 257``; v / 257 is never exactly halfway (257 is odd), so this is the
    rounding, without float error.
    """
    return ((values.astype(np.uint32) + 128) // 257).astype(np.uint8)


def _refuse_range(path: PathLike, what: str, values: np.ndarray, allowed: str) -> FormatError:
    lo, hi = (float(np.nanmin(values)), float(np.nanmax(values))) if values.size else (0.0, 0.0)
    nan = ", and NaN" if values.dtype.kind == "f" and np.isnan(values).any() else ""
    return FormatError(path, f"{what} with values {lo:g}..{hi:g}{nan}: only {allowed} can be read as "
                             f"intensities; save it as an 8- or 16-bit image")


def channel_to_uint8(values: np.ndarray, path: PathLike) -> np.ndarray:
    """Samples of any depth as uint8 (see the module's table): uint8 as is, 16-bit scaled, 32-bit
    integers 0..65535 as 16-bit, floats 0..1 scaled by 255; anything else is a FormatError."""
    kind, size = values.dtype.kind, values.dtype.itemsize
    if kind == "u" and size == 1:
        return values
    if kind == "u" and size == 2:
        return uint16_to_uint8(values)
    if kind in "iu":
        if values.size and (values.min() < 0 or values.max() > 65535):
            raise _refuse_range(path, f"{8 * size}-bit integer image", values, "values 0..65535 (16-bit)")
        return uint16_to_uint8(values.astype(np.uint16))
    if kind == "f":
        with np.errstate(invalid="ignore"):
            inside = bool(np.all((values >= 0) & (values <= 1)))  # False for NaN
        if not inside:
            raise _refuse_range(path, f"{8 * size}-bit float image", values, "values 0..1")
        return np.rint(values.astype(np.float64) * 255.0).astype(np.uint8)
    raise FormatError(path, f"image samples of type {values.dtype} cannot be read; save it as an 8- or "
                            f"16-bit image")


def array_to_rgb8(pixels: np.ndarray, path: PathLike, bgr: bool = False) -> np.ndarray:
    """``(H, W)`` grey, ``(H, W, 2)`` grey + alpha, ``(H, W, 3)`` colour or ``(H, W, 4)`` colour + alpha
    samples of any depth as uint8 ``(H, W, 3)`` RGB; ``bgr``: the colour is in OpenCV's order."""
    if pixels.ndim == 3 and pixels.shape[2] == 1:
        pixels = pixels[..., 0]
    if pixels.ndim == 3 and pixels.shape[2] == 2:
        pixels = pixels[..., 0]  # grey + alpha: alpha dropped
    if pixels.ndim == 2:
        grey = channel_to_uint8(pixels, path)
        return np.repeat(grey[..., None], 3, axis=2)
    if pixels.ndim != 3 or pixels.shape[2] not in (3, 4):
        raise FormatError(path, f"an image of shape {pixels.shape} is neither grey nor colour")
    colour = pixels[..., 2::-1] if bgr else pixels[..., :3]  # alpha dropped
    return np.ascontiguousarray(channel_to_uint8(colour, path))


def pillow_to_rgb8(img: Image.Image, path: PathLike) -> np.ndarray:
    """A decoded Pillow image as uint8 ``(H, W, 3)`` RGB by the module's rules.

    Raises:
        FormatError: a mode without a rule, or values outside what its rule reads.
    """
    mode = img.mode
    if mode in _PILLOW_CONVERTS:
        return np.asarray(img.convert("RGB") if mode != "RGB" else img, dtype=np.uint8)
    if mode in _NUMERIC_MODES:
        return array_to_rgb8(np.asarray(img), path)
    if mode in _DROP_ALPHA:
        if mode == "PA":  # the palette first: its indices are no intensities
            return np.asarray(img.convert("RGBA"), dtype=np.uint8)[..., :3].copy()
        return array_to_rgb8(np.asarray(img), path)
    raise FormatError(path, f"image mode {mode} ({_describe(mode)}) is not read: save the image as 8- or "
                            f"16-bit RGB or grey")


def _describe(mode: str) -> str:
    names = {"LAB": "CIELab colour, which needs colour management", "HSV": "hue, saturation, value",
             "La": "grey with premultiplied alpha", "RGBa": "colour with premultiplied alpha"}
    return names.get(mode, "no rule to turn it into 8-bit RGB")


def decodes_16_bit_to_8(img: Image.Image) -> bool:
    """Whether Pillow decodes ``img``'s file from 16-bit samples into an 8-bit mode (16-bit colour PNGs
    and TIFFs: Pillow keeps the high byte only, so such files are read with OpenCV instead)."""
    if img.mode in SIXTEEN_BIT_MODES:
        return False
    for tile in getattr(img, "tile", None) or ():
        args = tile[3] if len(tile) > 3 else None
        rawmode = args[0] if isinstance(args, tuple) and args else args
        if isinstance(rawmode, str) and ";16" in rawmode:
            return True
    return False


__all__ = ["SIXTEEN_BIT_MODES", "uint16_to_uint8", "channel_to_uint8", "array_to_rgb8", "pillow_to_rgb8",
           "decodes_16_bit_to_8"]
