"""PFM (portable float map) images: 1 channel (``Pf``) or 3 channels (``PF``), either endianness.

Rows are stored bottom-to-top; arrays returned here are top-to-bottom (row 0 = image top).
"""
from __future__ import annotations

from typing import Tuple

import numpy as np

from dmvsnet.errors import FormatError, PathLike
from dmvsnet.io.atomic import atomic_open


def _read_token_line(f, path: PathLike, line_no: int) -> str:
    raw = f.readline()
    if not raw:
        raise FormatError(path, "truncated PFM header", line_no)
    try:
        return raw.decode("ascii").strip()
    except UnicodeDecodeError:
        raise FormatError(path, "PFM header is not ASCII text", line_no) from None


def read_pfm_with_scale(path: PathLike, require_finite: bool = True) -> Tuple[np.ndarray, float]:
    """Read a PFM file.

    Returns:
        ``(image, scale)``: image is float32 ``(H, W)`` or ``(H, W, 3)``, top row first;
        scale is the absolute value of the header scale.
    Raises:
        FormatError: bad header, wrong data size (truncated/overlong), or non-finite values
            when ``require_finite``.
    """
    try:
        f = open(path, "rb")
    except OSError as e:
        raise FormatError(path, f"cannot open: {e.strerror}") from None
    with f:
        magic = _read_token_line(f, path, 1)
        if magic not in ("PF", "Pf"):
            raise FormatError(path, f"not a PFM file (magic {magic[:8]!r}, expected 'PF' or 'Pf')", 1)
        channels = 3 if magic == "PF" else 1
        dims = _read_token_line(f, path, 2).split()
        if len(dims) != 2 or not all(d.isdigit() for d in dims):
            raise FormatError(path, f"malformed size line {' '.join(dims)!r}, expected 'WIDTH HEIGHT'", 2)
        width, height = int(dims[0]), int(dims[1])
        if width <= 0 or height <= 0:
            raise FormatError(path, f"image size must be positive, got {width}x{height}", 2)
        scale_txt = _read_token_line(f, path, 3)
        try:
            scale = float(scale_txt)
        except ValueError:
            raise FormatError(path, f"malformed scale {scale_txt!r}", 3) from None
        if scale == 0 or not np.isfinite(scale):
            raise FormatError(path, f"scale must be a non-zero finite number, got {scale_txt!r}", 3)
        endian = "<" if scale < 0 else ">"
        payload = f.read()
    expected = width * height * channels * 4
    if len(payload) != expected:
        kind = "truncated" if len(payload) < expected else "has trailing data"
        raise FormatError(path, f"pixel data {kind}: {len(payload)} bytes for {width}x{height}x{channels} "
                                f"float32 ({expected} bytes expected)")
    data = np.frombuffer(payload, dtype=endian + "f4").astype(np.float32)
    shape = (height, width, 3) if channels == 3 else (height, width)
    image = np.ascontiguousarray(np.flipud(data.reshape(shape)))
    if require_finite and not np.isfinite(image).all():
        bad = np.argwhere(~np.isfinite(image))[0]
        raise FormatError(path, f"non-finite value {image[tuple(bad)]} at row {bad[0]}, column {bad[1]}")
    return image, abs(scale)


def read_pfm(path: PathLike, require_finite: bool = True) -> np.ndarray:
    """Read a PFM file as a float32 ``(H, W)`` or ``(H, W, 3)`` array (see :func:`read_pfm_with_scale`)."""
    return read_pfm_with_scale(path, require_finite)[0]


def write_pfm(path: PathLike, image: np.ndarray, scale: float = 1.0, endian: str = "<") -> None:
    """Write ``image`` ((H, W), (H, W, 1) or (H, W, 3)) as PFM, atomically.

    ``endian`` is ``'<'`` (little, negative scale, the common case) or ``'>'`` (big).
    """
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[..., 0]
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)):
        raise ValueError(f"PFM image must be HxW, HxWx1 or HxWx3, got shape {image.shape}")
    if endian not in ("<", ">"):
        raise ValueError("endian must be '<' or '>'")
    if scale <= 0:
        raise ValueError("scale must be positive; endianness is given by `endian`")
    magic = b"PF\n" if image.ndim == 3 else b"Pf\n"
    header = magic + f"{image.shape[1]} {image.shape[0]}\n".encode() + \
        (f"{-scale:f}\n" if endian == "<" else f"{scale:f}\n").encode()
    body = np.ascontiguousarray(np.flipud(image), dtype=endian + "f4").tobytes()
    with atomic_open(path, "wb") as f:
        f.write(header)
        f.write(body)


def check_depth(depth: np.ndarray, path) -> np.ndarray:
    """``depth`` if it is a one-channel map without negative values, else a FormatError naming ``path``."""
    if depth.ndim != 2:
        raise FormatError(path, f"depth map must have one channel, got shape {depth.shape}")
    if (depth < 0).any():
        r, c = np.argwhere(depth < 0)[0]
        raise FormatError(path, f"negative depth {depth[r, c]} at row {r}, column {c}")
    return depth


__all__ = ["read_pfm", "read_pfm_with_scale", "write_pfm", "check_depth"]
