"""The search structures of a reference cloud for bounded nearest-neighbour queries, and their cache.

:func:`~dmvsnet.evaluation.bounded_nn.bounded_nearest` builds three structures of its reference points
for each call: the coarse :class:`~dmvsnet.evaluation.bounded_nn.NearCells` that rejects far queries,
the fine :class:`~dmvsnet.evaluation.hash_grid.HashGrid` it searches, and the coarser one of
:mod:`~dmvsnet.evaluation.ball_search` for the queries the fine one leaves. In the DTU protocol one of
the two references is the scan's STL, the same for every cloud evaluated against that scan; building
its structures took about a fifth of a whole evaluation. :class:`ReferenceIndex` holds them, and
:func:`cached_reference_index` keeps them in a cache folder, keyed by the reference file (path, size,
modification time), the bound and the structures' layout, so a changed STL or a new layout is never
read from a stale entry. Entries are written whole (temporary file, then rename); an unreadable or
mismatched entry is rebuilt and replaced, with a warning.
"""
from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from dmvsnet.errors import PathLike
from dmvsnet.evaluation.ball_search import COARSE_CELLS_PER_BOUND, coarse_grid
from dmvsnet.evaluation.bounded_nn import GRID_CELLS_PER_BOUND, MAX_CELLS_PER_AXIS, NearCells
from dmvsnet.evaluation.hash_grid import HashGrid
from dmvsnet.evaluation.file_cache import file_key, read_entry, write_entry

logger = logging.getLogger(__name__)

# Bump when NearCells or HashGrid change what they store or how they lay it out, or the index its parts.
INDEX_VERSION = 2


@dataclass
class ReferenceIndex:
    """The structures :func:`~dmvsnet.evaluation.bounded_nn.bounded_nearest` searches for one reference
    cloud and one bound.

    cells: the coarse test "may a reference point lie within the bound?"; grid: the reference points
    hashed into cells of ``bound / GRID_CELLS_PER_BOUND``; coarse: the same in the cells of
    :func:`~dmvsnet.evaluation.ball_search.coarse_grid`, for the queries the fine grid leaves;
    num_points: the reference's size (a check that an index is used with its own cloud).
    """

    cells: NearCells
    grid: HashGrid
    coarse: HashGrid
    num_points: int

    @classmethod
    def build(cls, reference: np.ndarray, bound: float) -> "ReferenceIndex":
        """Index ``reference`` (M, 3), M > 0, for queries bounded by ``bound`` (> 0)."""
        reference = np.ascontiguousarray(reference, dtype=np.float64)
        if len(reference) == 0:
            raise ValueError("cannot index an empty reference cloud")
        return cls(NearCells(reference, bound), HashGrid.build(reference, bound / GRID_CELLS_PER_BOUND),
                   coarse_grid(reference, bound), len(reference))

    @property
    def bound(self) -> float:
        return self.cells.bound

    def arrays(self) -> dict:
        """Every array and number of the index, by name (what :meth:`from_arrays` takes). The points are
        stored in float32 where that is exact (DTU's STL files are float32), the positions in int32
        where they fit: the entry then takes about 2.6 times the STL file's bytes (two grids)."""
        c = self.cells
        arrays = {"near": c.near, "near_cell": np.float64(c.cell), "near_origin": c.origin,
                  "bound": np.float64(c.bound), "num_points": np.int64(self.num_points)}
        for prefix, g in (("", self.grid), ("coarse_", self.coarse)):
            local = g.local.astype(np.float32)
            if not np.array_equal(local, g.local):
                local = g.local
            position = g.position.astype(np.int32) if self.num_points < 2 ** 31 else g.position
            arrays.update({f"{prefix}table": g.table, f"{prefix}local": local, f"{prefix}position": position,
                           f"{prefix}grid_origin": g.origin, f"{prefix}inv_cell": np.float64(g.inv_cell)})
        return arrays

    @classmethod
    def from_arrays(cls, a) -> "ReferenceIndex":
        cells = NearCells.from_arrays(a["near"], float(a["near_cell"]), a["near_origin"], float(a["bound"]))
        grid, coarse = (HashGrid(np.ascontiguousarray(a[f"{p}table"], np.int64),
                                 np.ascontiguousarray(a[f"{p}local"], np.float64),
                                 np.ascontiguousarray(a[f"{p}position"], np.int64),
                                 np.asarray(a[f"{p}grid_origin"], np.float64),
                                 float(a[f"{p}inv_cell"])) for p in ("", "coarse_"))
        return cls(cells, grid, coarse, int(a["num_points"]))


def index_key(source: PathLike, bound: float) -> str:
    """A key that changes with the reference file (resolved path, size, modification time), the bound
    and the index's layout."""
    return file_key([source], bound=float(bound), version=INDEX_VERSION,
                    grid_cells_per_bound=GRID_CELLS_PER_BOUND, max_cells_per_axis=MAX_CELLS_PER_AXIS,
                    coarse_cells_per_bound=COARSE_CELLS_PER_BOUND)


def default_cache_dir() -> Path:
    """``$DMVSNET_CACHE`` or ``$XDG_CACHE_HOME/dmvsnet`` (default ``~/.cache/dmvsnet``), plus ``dtu``."""
    root = os.environ.get("DMVSNET_CACHE") or Path(os.environ.get("XDG_CACHE_HOME") or
                                                   Path.home() / ".cache") / "dmvsnet"
    return Path(root) / "dtu"


def _read(path: Path, key: str, num_points: int, bound: float) -> Optional[ReferenceIndex]:
    arrays = read_entry(path, key, "reference index")
    if arrays is None:
        return None
    try:
        index = ReferenceIndex.from_arrays(arrays)
    except Exception as error:  # an entry of another layout: rebuild it
        logger.warning("reference index %s is unreadable (%s); rebuilding it", path, error)
        return None
    if index.num_points != num_points or index.bound != float(bound):
        logger.warning("reference index %s is of another cloud or bound; rebuilding it", path)
        return None
    return index


def cached_reference_index(reference: np.ndarray, source: PathLike, bound: float,
                           cache_dir: Optional[PathLike]) -> ReferenceIndex:
    """The index of ``reference`` (M, 3), the points of file ``source``, for ``bound``: read from
    ``cache_dir`` when an entry of this file, bound and layout is there, else built and stored there.
    ``cache_dir=None``: built, not stored."""
    if cache_dir is None:
        return ReferenceIndex.build(reference, bound)
    key = index_key(source, bound)
    path = Path(cache_dir) / f"{Path(source).stem}_{key}.npz"
    index = _read(path, key, len(reference), bound)
    if index is not None:
        logger.debug("reference index read from %s", path)
        return index
    index = ReferenceIndex.build(reference, bound)
    write_entry(path, key, index.arrays(), "reference index")
    logger.info("reference index of %s stored in %s", source, path)
    return index


__all__ = ["INDEX_VERSION", "ReferenceIndex", "index_key", "default_cache_dir", "cached_reference_index"]
