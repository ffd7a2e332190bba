"""Point clouds as PLY: binary little-endian ``float x, y, z`` with optional ``uchar red, green, blue``
(and optional float normals). Reading accepts any PLY that has a vertex element (binary or ASCII).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
from plyfile import PlyData, PlyParseError

from dmvsnet.errors import FormatError, PathLike
from dmvsnet.io.atomic import atomic_open


@dataclass
class PointCloud:
    """``points`` (N, 3) float; ``colors`` (N, 3) uint8 or None; ``normals`` (N, 3) float or None."""

    points: np.ndarray
    colors: Optional[np.ndarray] = None
    normals: Optional[np.ndarray] = None

    def __len__(self) -> int:
        return int(self.points.shape[0])


_CHUNK = 1 << 20  # vertices converted and written at a time: bounded extra memory for big clouds


def write_ply(path: PathLike, points: np.ndarray, colors: Optional[np.ndarray] = None,
              normals: Optional[np.ndarray] = None) -> None:
    """Write a binary little-endian PLY atomically. ``points`` (N, 3); ``colors`` (N, 3) uint8."""
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got {points.shape}")
    columns = [("x", "<f4", points[:, 0]), ("y", "<f4", points[:, 1]), ("z", "<f4", points[:, 2])]
    if normals is not None:
        normals = np.asarray(normals)
        if normals.shape != points.shape:
            raise ValueError(f"normals must be (N, 3) like points, got {normals.shape}")
        columns += [(f"n{a}", "<f4", normals[:, i]) for i, a in enumerate("xyz")]
    if colors is not None:
        colors = np.asarray(colors)
        if colors.shape != points.shape:
            raise ValueError(f"colors must be (N, 3) like points, got {colors.shape}")
        if colors.dtype != np.uint8:
            raise ValueError("colors must be uint8")
        columns += [(c, "u1", colors[:, i]) for i, c in enumerate(("red", "green", "blue"))]
    kinds = {"<f4": "float", "u1": "uchar"}
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(points)}"]
    header += [f"property {kinds[t]} {name}" for name, t, _ in columns] + ["end_header", ""]
    buffer = np.empty(min(len(points), _CHUNK), dtype=[(name, t) for name, t, _ in columns])
    with atomic_open(path) as f:
        f.write("\n".join(header).encode("ascii"))
        for start in range(0, len(points), _CHUNK):
            part = buffer[:min(_CHUNK, len(points) - start)]
            for name, _, column in columns:
                part[name] = column[start:start + len(part)]
            part.tofile(f)


def read_ply(path: PathLike) -> PointCloud:
    """Read the vertex element of a PLY file (float64 points, uint8 colours if present)."""
    try:
        ply = PlyData.read(str(path))
    except FileNotFoundError:
        raise FormatError(path, "file not found") from None
    except (PlyParseError, ValueError, EOFError, OSError) as e:
        raise FormatError(path, f"not a readable PLY file: {e}") from None
    try:
        v = ply["vertex"].data
    except KeyError:
        raise FormatError(path, "PLY has no 'vertex' element") from None
    names = v.dtype.names or ()
    for c in "xyz":
        if c not in names:
            raise FormatError(path, f"PLY vertex element has no '{c}' property")
    points = np.stack([np.asarray(v[c], dtype=np.float64) for c in "xyz"], axis=1)
    if not np.isfinite(points).all():
        bad = int(np.argwhere(~np.isfinite(points).all(axis=1))[0, 0])
        raise FormatError(path, f"vertex {bad} has a non-finite coordinate")
    colors = None
    if all(c in names for c in ("red", "green", "blue")):
        colors = np.stack([np.asarray(v[c]) for c in ("red", "green", "blue")], axis=1).astype(np.uint8)
    normals = None
    if all(c in names for c in ("nx", "ny", "nz")):
        normals = np.stack([np.asarray(v[c], dtype=np.float64) for c in ("nx", "ny", "nz")], axis=1)
    return PointCloud(points, colors, normals)


__all__ = ["PointCloud", "read_ply", "write_ply"]
