"""Point clouds as PLY: binary little-endian ``float x, y, z`` with optional ``uchar red, green, blue``
(and optional float normals). Reading accepts any PLY that has a vertex element (binary or ASCII).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
from plyfile import PlyData, PlyElement, PlyParseError

from dmvsnet.errors import FormatError, PathLike
from dmvsnet.io.atomic import atomic_path


@dataclass
class PointCloud:
    """``points`` (N, 3) float; ``colors`` (N, 3) uint8 or None; ``normals`` (N, 3) float or None."""

    points: np.ndarray
    colors: Optional[np.ndarray] = None
    normals: Optional[np.ndarray] = None

    def __len__(self) -> int:
        return int(self.points.shape[0])


def write_ply(path: PathLike, points: np.ndarray, colors: Optional[np.ndarray] = None,
              normals: Optional[np.ndarray] = None) -> None:
    """Write a binary little-endian PLY atomically. ``points`` (N, 3); ``colors`` (N, 3) uint8."""
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got {points.shape}")
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if normals is not None:
        fields += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
    if colors is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    vertex = np.empty(len(points), dtype=fields)
    vertex["x"], vertex["y"], vertex["z"] = points[:, 0], points[:, 1], points[:, 2]
    if normals is not None:
        normals = np.asarray(normals)
        vertex["nx"], vertex["ny"], vertex["nz"] = normals[:, 0], normals[:, 1], normals[:, 2]
    if colors is not None:
        colors = np.asarray(colors)
        if colors.shape != points.shape:
            raise ValueError(f"colors must be (N, 3) like points, got {colors.shape}")
        if colors.dtype != np.uint8:
            raise ValueError("colors must be uint8")
        vertex["red"], vertex["green"], vertex["blue"] = colors[:, 0], colors[:, 1], colors[:, 2]
    with atomic_path(path) as tmp:
        PlyData([PlyElement.describe(vertex, "vertex")], byte_order="<").write(str(tmp))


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
