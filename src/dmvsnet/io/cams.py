"""MVSNet camera files (``0000000N_cam.txt``).

Layout::

    extrinsic
    r11 r12 r13 t1        (4x4 world-to-camera)
    ...
    0 0 0 1

    intrinsic
    fx 0 cx               (3x3, at the resolution of the image the file goes with)
    0 fy cy
    0 0 1

    depth_min depth_interval [num_depth [depth_max]]
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Optional, Tuple

import numpy as np

from dmvsnet.errors import FormatError, PathLike
from dmvsnet.io.atomic import atomic_open


@dataclass
class CamFile:
    """The contents of one MVSNet cam file.

    ``extrinsic`` is world-to-camera (4, 4), ``intrinsic`` (3, 3); both float32 as the field reads them.
    ``depth_min``/``depth_interval`` are 0 when the file carries no depth range.
    """

    extrinsic: np.ndarray
    intrinsic: np.ndarray
    depth_min: float = 0.0
    depth_interval: float = 0.0
    num_depth: Optional[float] = None
    depth_max: Optional[float] = None
    path: Optional[str] = field(default=None, compare=False)

    @property
    def has_depth_range(self) -> bool:
        return self.depth_min > 0 and self.depth_interval > 0


def _numbers(tokens: List[Tuple[str, int]], count: int, what: str, path: PathLike) -> Tuple[np.ndarray, int]:
    if len(tokens) < count:
        last = tokens[-1][1] if tokens else None
        raise FormatError(path, f"{what}: expected {count} numbers, found {len(tokens)} (file truncated?)",
                          last)
    values = []
    for text, line in tokens[:count]:
        try:
            v = float(text)
        except ValueError:
            raise FormatError(path, f"{what}: {text!r} is not a number", line) from None
        if not math.isfinite(v):
            raise FormatError(path, f"{what}: non-finite value {text!r}", line)
        values.append(v)
    return np.asarray(values, dtype=np.float64), tokens[count - 1][1]


def read_cam(path: PathLike, require_depth_range: bool = False) -> CamFile:
    """Read and validate an MVSNet cam file.

    Raises:
        FormatError: naming the file and line when a section is missing, a count is wrong, a value is
            not a finite number, the extrinsic's last row is not ``0 0 0 1``, its rotation is not
            orthonormal or is a reflection, the intrinsic is not upper-triangular with positive focal
            lengths, ``num_depth`` is not an integer >= 2, ``depth_max`` is not above ``depth_min``, the
            range is negative or overflows float32 planes, or (with ``require_depth_range``) the depth
            range is missing or not positive.
    """
    try:
        with open(path, "r") as f:
            lines = f.read().splitlines()
    except OSError as e:
        raise FormatError(path, f"cannot open: {e.strerror}") from None
    except UnicodeDecodeError:
        raise FormatError(path, "not a text file") from None

    sections = {}
    current = None
    for no, line in enumerate(lines, start=1):
        for tok in line.split():
            low = tok.lower()
            if low in ("extrinsic", "intrinsic"):
                if low in sections:
                    raise FormatError(path, f"section '{low}' appears twice", no)
                current = low
                sections[low] = []
            elif current is None:
                raise FormatError(path, f"expected 'extrinsic' header, found {tok!r}", no)
            else:
                sections[current].append((tok, no))
    for name in ("extrinsic", "intrinsic"):
        if name not in sections:
            raise FormatError(path, f"missing '{name}' section")
    ext, ext_end = _numbers(sections["extrinsic"], 16, "extrinsic", path)
    extra_ext = sections["extrinsic"][16:]
    if extra_ext:
        raise FormatError(path, f"extrinsic: expected 16 numbers, found {len(sections['extrinsic'])}",
                          extra_ext[0][1])
    intr_tokens = sections["intrinsic"]
    intr, intr_end = _numbers(intr_tokens, 9, "intrinsic", path)
    rest = intr_tokens[9:]
    if len(rest) > 4 or len(rest) == 1:
        raise FormatError(path, f"depth line: expected 'depth_min depth_interval [num_depth [depth_max]]', "
                                f"found {len(rest)} numbers", rest[0][1] if rest else intr_end)
    depth, _ = _numbers(rest, len(rest), "depth range", path) if rest else (np.zeros(0), intr_end)

    E = ext.reshape(4, 4)
    K = intr.reshape(3, 3)
    if not np.allclose(E[3], [0, 0, 0, 1], atol=1e-6):
        raise FormatError(path, f"extrinsic last row must be '0 0 0 1', got {E[3].tolist()}", ext_end)
    R = E[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-3):
        raise FormatError(path, "extrinsic rotation is not orthonormal (is this a world-to-camera matrix?)",
                          sections["extrinsic"][0][1])
    if np.linalg.det(R) < 0:
        raise FormatError(path, "extrinsic rotation is a reflection (determinant -1): flip an axis of the "
                                "camera frame", sections["extrinsic"][0][1])
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise FormatError(path, f"intrinsic focal lengths must be positive, got fx={K[0, 0]}, fy={K[1, 1]}",
                          intr_tokens[0][1])
    if not np.allclose(K[2], [0, 0, 1], atol=1e-6):
        raise FormatError(path, f"intrinsic last row must be '0 0 1', got {K[2].tolist()}", intr_end)
    if K[1, 0] != 0:
        raise FormatError(path, f"intrinsic must be upper-triangular ('fx s cx / 0 fy cy / 0 0 1'), got "
                                f"{K[1, 0]} below fx", intr_tokens[3][1])
    cam = CamFile(extrinsic=E.astype(np.float32), intrinsic=K.astype(np.float32), path=str(path))
    if len(depth) >= 2:
        cam.depth_min, cam.depth_interval = float(depth[0]), float(depth[1])
    if len(depth) >= 3:
        cam.num_depth = float(depth[2])
    if len(depth) >= 4:
        cam.depth_max = float(depth[3])
    line = rest[0][1] if rest else intr_end
    if cam.has_depth_range and cam.num_depth is not None and not (cam.num_depth >= 2
                                                                  and float(cam.num_depth).is_integer()):
        raise FormatError(path, f"num_depth (the third depth field) must be an integer of at least 2, got "
                                f"{rest[2][0]}", line)
    if cam.has_depth_range and cam.depth_max is not None and not cam.depth_max > cam.depth_min:
        raise FormatError(path, f"depth_max {cam.depth_max} must exceed depth_min {cam.depth_min}", line)
    if len(depth) >= 2 and (cam.depth_min < 0 or cam.depth_interval < 0):
        raise FormatError(path, f"depth range must not be negative, got {cam.depth_min} {cam.depth_interval}",
                          line)
    if len(depth) >= 2 and not abs(cam.depth_min + 1024 * cam.depth_interval) < np.finfo(np.float32).max:
        raise FormatError(path, f"depth range {cam.depth_min} {cam.depth_interval} overflows float32 depth "
                                "planes", line)
    if require_depth_range and not cam.has_depth_range:
        raise FormatError(path, f"depth range must be positive ('depth_min depth_interval'), got "
                                f"{cam.depth_min} {cam.depth_interval}", rest[0][1] if rest else intr_end)
    return cam


def format_cam(cam: CamFile) -> str:
    """Cam file text: the shortest text that reads back to the same value (float32 or float64)."""
    def row(values) -> str:
        values = np.asarray(values)
        if values.dtype == np.float32:
            return " ".join(str(v) for v in values)
        return " ".join(repr(float(v)) for v in values)

    lines = ["extrinsic"] + [row(r) for r in np.asarray(cam.extrinsic).reshape(4, 4)]
    lines += ["", "intrinsic"] + [row(r) for r in np.asarray(cam.intrinsic).reshape(3, 3)]
    depth = [cam.depth_min, cam.depth_interval]
    if cam.num_depth is not None:
        depth.append(cam.num_depth)
        if cam.depth_max is not None:
            depth.append(cam.depth_max)
    lines += ["", row(depth)]
    return "\n".join(lines) + "\n"


def write_cam(path: PathLike, cam: CamFile) -> None:
    """Write an MVSNet cam file atomically."""
    with atomic_open(path, "w") as f:
        f.write(format_cam(cam))


__all__ = ["CamFile", "read_cam", "write_cam", "format_cam"]
