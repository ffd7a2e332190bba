"""Where fused points go, one reference view's points at a time: kept in memory
(:class:`PointsInMemory`) or streamed to the PLY file (:class:`PlyStream`), so a scene of thousands of
views needs no memory for its cloud.

Both give the bytes :func:`dmvsnet.io.write_ply` writes for the whole cloud: binary little-endian
vertices of float ``x y z``, float ``nx ny nz``, uchar ``red green blue``, in the order the views were
added.
"""
from __future__ import annotations

import contextlib
import functools
import os
import shutil
import tempfile
from pathlib import Path
from typing import List, Optional, Protocol, Union

import numpy as np

from dmvsnet.errors import PathLike
from dmvsnet.io import PointCloud
from dmvsnet.io.atomic import atomic_open, temp_affixes

# one vertex as write_ply lays it out (points, then normals, then colours)
VERTEX = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"),
                   ("red", "u1"), ("green", "u1"), ("blue", "u1")])
_PLY_TYPES = {"<f4": "float", "|u1": "uchar"}
_COPY_BLOCK = 1 << 24  # bytes copied at a time from the spill file into the PLY


def ply_header(count: int) -> bytes:
    """The PLY header of ``count`` vertices of :data:`VERTEX`."""
    lines = ["ply", "format binary_little_endian 1.0", f"element vertex {count}"]
    lines += [f"property {_PLY_TYPES[VERTEX[name].str]} {name}" for name in VERTEX.names]
    return ("\n".join(lines + ["end_header"]) + "\n").encode("ascii")


def vertices(points: np.ndarray, colors: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``(M,)`` :data:`VERTEX` records of points, colours (uint8) and normals, each ``(M, 3)``."""
    out = np.empty(len(points), VERTEX)
    for i, axis in enumerate("xyz"):
        out[axis] = points[:, i]
        out["n" + axis] = normals[:, i]
    for i, channel in enumerate(("red", "green", "blue")):
        out[channel] = colors[:, i]
    return out


class PointSink(Protocol):
    """What fusion hands each reference view's points to."""

    def add(self, points: np.ndarray, colors: np.ndarray, normals: np.ndarray) -> None:
        """One view's ``(M, 3)`` float32 points, uint8 colours and float32 normals."""

    def finish(self) -> Union[PointCloud, "WrittenCloud"]:
        """The whole cloud, after the last view."""


class PointsInMemory:
    """Collects the points of each view; :meth:`finish` -> one :class:`PointCloud` (float32 points
    and normals, uint8 colours)."""

    def __init__(self):
        self._parts: List = []

    def add(self, points: np.ndarray, colors: np.ndarray, normals: np.ndarray) -> None:
        """Append one view's ``(M, 3)`` points, colours and normals."""
        self._parts.append((points, colors, normals))

    def finish(self) -> PointCloud:
        parts = self._parts
        self._parts = []
        if not parts:
            empty = np.zeros((0, 3), np.float32)
            return PointCloud(empty, empty.astype(np.uint8), empty.copy())
        return PointCloud(*(np.concatenate([p[i] for p in parts]) for i in range(3)))


class WrittenCloud:
    """The cloud of a PLY that :class:`PlyStream` wrote: its length without reading it, and its
    ``points``, ``colors`` and ``normals`` (as :class:`PointCloud` has them) read on first use."""

    def __init__(self, path: Path, count: int):
        self.path = Path(path)
        self.count = count

    def __len__(self) -> int:
        return self.count

    @functools.cached_property
    def _records(self) -> np.ndarray:
        if not self.count:
            return np.zeros(0, VERTEX)
        return np.fromfile(self.path, VERTEX, count=self.count, offset=len(ply_header(self.count)))

    def _columns(self, names) -> np.ndarray:
        return np.stack([self._records[n] for n in names], axis=1)

    @functools.cached_property
    def points(self) -> np.ndarray:
        return self._columns("xyz")

    @functools.cached_property
    def colors(self) -> np.ndarray:
        return self._columns(("red", "green", "blue"))

    @functools.cached_property
    def normals(self) -> np.ndarray:
        return self._columns(("nx", "ny", "nz"))


class PlyStream:
    """Writes each view's points as they come to a hidden spill file beside ``path``; :meth:`finish`
    writes ``path`` atomically (header, then the spilled vertices) and returns its
    :class:`WrittenCloud`. An empty cloud is not written (the caller reports it). Use as a context
    manager: the spill file is removed on leaving, whatever happened.

    The spill file is named like an unfinished atomic write of ``path`` (``.NAME.XXXXXXXX.tmp.ply``),
    so what an interrupted run leaves is what ``dmvsnet fuse`` already clears.
    """

    def __init__(self, path: PathLike):
        self.path = Path(path)
        self.count = 0
        self._spill: Optional[Path] = None
        self._file = None

    def __enter__(self) -> "PlyStream":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        prefix, suffix = temp_affixes(self.path.parent, self.path.stem, f".tmp{self.path.suffix}")
        fd, name = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=self.path.parent)
        self._spill = Path(name)
        self._file = os.fdopen(fd, "w+b")
        return self

    def __exit__(self, *exc) -> None:
        if self._file is not None:
            self._file.close()
        if self._spill is not None:
            with contextlib.suppress(FileNotFoundError):
                self._spill.unlink()

    def add(self, points: np.ndarray, colors: np.ndarray, normals: np.ndarray) -> None:
        """Append one view's ``(M, 3)`` points, colours and normals to the spill file."""
        if self._file is None:
            raise RuntimeError("PlyStream is used as a context manager")
        vertices(points, colors, normals).tofile(self._file)
        self.count += len(points)

    def finish(self) -> WrittenCloud:
        self._file.flush()
        if self.count:
            self._file.seek(0)
            with atomic_open(self.path) as f:
                f.write(ply_header(self.count))
                shutil.copyfileobj(self._file, f, _COPY_BLOCK)
        return WrittenCloud(self.path, self.count)


__all__ = ["PointSink", "PointsInMemory", "PlyStream", "WrittenCloud", "ply_header", "vertices", "VERTEX"]
