"""Nearest-neighbour distances that are only needed below a bound.

The DTU protocol uses a distance only when it is below 20 mm. A KD-tree search for a point far from
the reference (a floater, or a reference point in a hole of the cloud) visits every node within the
bound, and those searches dominated the whole evaluation. Here a dense grid of cells at least as wide
as the bound answers "is any reference point within the bound?" for all points at once. A point whose
own cell and 26 neighbours hold no reference point is farther than the bound: a reference point
within the bound differs from it by less than one cell along every axis, so it would lie in one of
those 27 cells. Only the remaining points are searched, with the bound as the search radius. The
distances below the bound are exactly the KD-tree's.

Each searched point reads the 27 fine cells around it (cells whose gap exceeds the best distance so far
are skipped); where that does not settle it, the next ring of cells, and only then a search of coarse
cells in order of distance (:mod:`~dmvsnet.evaluation.ball_search`): the ring settles the noise tails of
a cloud near its surface, the coarse search the floaters and the rims of holes.

The searched points are visited cell by cell (a counting sort over quarter cells): neighbouring
queries then read the same memory, which halves the search time against the cloud's own (file or
shuffled) order.

The grid passes are compiled (numba): in NumPy the cell keys, sorts and unique calls they replace took
longer than the KD-tree searches themselves.
"""
from __future__ import annotations


import numba
import numpy as np

from dmvsnet.evaluation.ball_search import ball_nearest, coarse_grid
from dmvsnet.evaluation.hash_grid import HashGrid, column_bounds, nearest_in_cell
from dmvsnet.compiled_threads import compiled_threads

_JIT = dict(cache=True, error_model="numpy")
# Cells per axis at most: the grid stays under 17 MB of bytes whatever the cloud's extent. Cells wider
# than the bound keep the test exact (only less selective).
MAX_CELLS_PER_AXIS = 256
# Cells of the exact grid search per bound: 1 mm at DTU's 20 mm, about 25 points of a surface sampled
# every 0.2 mm (the protocol's reduction). With the reads pruned by gap, 1 mm searched fastest of 0.625,
# 0.8, 1 and 1.25 mm on the benchmark's 1 M point cloud (docs/performance.md).
GRID_CELLS_PER_BOUND = 20
_CHUNK_QUERIES = 4096
# Rings of cells read around a query before it goes to the KD-tree: ring 2 settles the noise tails of a
# surface; farther rings cost more than the tree for floaters.
SHELLS = 2
# The search order groups points by sub-cells of a quarter cell, where 2^24 counters allow.
_ORDER_SUBDIVISION = 4
_ORDER_KEYS = 1 << 24


@numba.njit(**_JIT)
def _dilated_occupancy(points, origin, inv_cell, dims):
    """uint8 grid ``dims``: 1 in every cell within one cell (27-neighbourhood) of a point's cell (the
    points' cells must lie in the grid)."""
    occupied = np.zeros((dims[0], dims[1], dims[2]), np.uint8)
    for p in range(points.shape[0]):
        i = np.int64(np.floor((points[p, 0] - origin[0]) * inv_cell))
        j = np.int64(np.floor((points[p, 1] - origin[1]) * inv_cell))
        k = np.int64(np.floor((points[p, 2] - origin[2]) * inv_cell))
        occupied[i, j, k] = 1
    near = np.zeros_like(occupied)
    for i in range(dims[0]):
        for j in range(dims[1]):
            for k in range(dims[2]):
                if occupied[i, j, k]:
                    near[max(i - 1, 0):i + 2, max(j - 1, 0):j + 2, max(k - 1, 0):k + 2] = 1
    return near


@numba.njit(parallel=True, **_JIT)
def _lookup(points, near, origin, inv_cell, sub):
    """Per point: where a reference point may be within the bound (its cell is marked in ``near``),
    the linear index of its cell and of its sub-cell of ``sub^3`` in that cell; else -1."""
    n = points.shape[0]
    dims = near.shape
    index = np.full(n, -1, np.int64)
    for p in numba.prange(n):
        x = (points[p, 0] - origin[0]) * inv_cell
        y = (points[p, 1] - origin[1]) * inv_cell
        z = (points[p, 2] - origin[2]) * inv_cell
        if not (x >= 0 and y >= 0 and z >= 0 and x < dims[0] and y < dims[1] and z < dims[2]):
            continue  # also NaN coordinates
        i, j, k = np.int64(np.floor(x)), np.int64(np.floor(y)), np.int64(np.floor(z))
        if near[i, j, k]:
            si = min(np.int64((x - i) * sub), sub - 1)
            sj = min(np.int64((y - j) * sub), sub - 1)
            sk = min(np.int64((z - k) * sub), sub - 1)
            index[p] = (((i * dims[1] + j) * dims[2] + k) * sub + si) * sub * sub + sj * sub + sk
    return index


@numba.njit(**_JIT)
def _cell_order(index, num_cells):
    """The points with ``index >= 0``, grouped by cell (a counting sort): (K,) int64."""
    start = np.zeros(num_cells + 1, np.int64)
    for p in range(index.shape[0]):
        if index[p] >= 0:
            start[index[p] + 1] += 1
    for c in range(num_cells):
        start[c + 1] += start[c]
    order = np.empty(start[num_cells], np.int64)
    for p in range(index.shape[0]):
        if index[p] >= 0:
            order[start[index[p]]] = p
            start[index[p]] += 1
    return order


@numba.njit(inline="always", **_JIT)
def _locate(query, p, origin, inv_cell, r, gap):
    """Query ``p``'s coordinates, in cells from ``origin`` and as its cell, and per axis the squared gap
    from it to the cells at offsets ``-r .. r`` written into ``gap`` (3, 2r + 1). Returns
    ``(x, y, z, fx, fy, fz, cx, cy, cz)``."""
    x, y, z = query[p, 0], query[p, 1], query[p, 2]
    fx = (x - origin[0]) * inv_cell
    fy = (y - origin[1]) * inv_cell
    fz = (z - origin[2]) * inv_cell
    cx, cy, cz = np.int64(np.floor(fx)), np.int64(np.floor(fy)), np.int64(np.floor(fz))
    cell = 1.0 / inv_cell
    for a, (f, lo) in enumerate(((fx, cx), (fy, cy), (fz, cz))):
        # less 1e-9 cells for the rounding of the cell coordinates, as for the margins
        below = max(0.0, f - lo - 1e-9)
        above = max(0.0, lo + 1 - f - 1e-9)
        gap[a, r] = 0.0
        for d in range(1, r + 1):
            gap[a, r - d] = ((below + d - 1) * cell) ** 2
            gap[a, r + d] = ((above + d - 1) * cell) ** 2
    return x, y, z, fx, fy, fz, cx, cy, cz


@numba.njit(parallel=True, **_JIT)
def _grid_nearest(query, table, local, origin, inv_cell, bound, chunks):
    """Nearest distances found among the 27 cells around each query point, where they are exact.

    A reference point outside the 3 x 3 x 3 block is at least ``margin`` away (the query's distance
    to the block's faces), so the best distance inside the block is the nearest when it is at most
    ``margin``; when nothing inside is nearer than the bound and the margin is at least the bound,
    the answer is the bound. Returns the squared best distance in the block (inf: none) and where its
    root, capped at ``bound``, is the answer.

    The query's own cell is read first, then the faces', edges' and corners' neighbours, each only
    if the gap between the query and that cell is below the best distance so far: a query on a
    surface usually settles within its own cell and a few faces, and the minimum is the same.
    """
    n = query.shape[0]
    best2 = np.full(n, np.inf)
    exact = np.zeros(n, np.bool_)
    cell = 1.0 / inv_cell
    for c in numba.prange(chunks):
        gap = np.empty((3, 3))  # per axis, the squared gap to the cells at offset -1, 0, +1
        for p in range(n * c // chunks, n * (c + 1) // chunks):
            x, y, z, fx, fy, fz, cx, cy, cz = _locate(query, p, origin, inv_cell, 1, gap)
            best = nearest_in_cell(table, local, x, y, z, cx, cy, cz, np.inf)
            for offsets in range(1, 4):  # faces, then edges, then corners
                for i in range(3):
                    for j in range(3):
                        for k in range(3):
                            if (i != 1) + (j != 1) + (k != 1) != offsets:
                                continue
                            if gap[0, i] + gap[1, j] + gap[2, k] >= best:
                                continue  # every point of that cell is at least this far
                            best = nearest_in_cell(table, local, x, y, z, cx + i - 1, cy + j - 1, cz + k - 1,
                                              best)
            # in cells; less 1e-9 for the rounding of the cell coordinates (below 2^21 cells)
            faces = min(fx - (cx - 1), cx + 2 - fx, fy - (cy - 1), cy + 2 - fy, fz - (cz - 1), cz + 2 - fz)
            margin = max(0.0, faces - 1e-9) * cell
            best2[p] = best
            exact[p] = best <= margin * margin or margin >= bound
    return best2, exact


@numba.njit(parallel=True, **_JIT)
def _shell_nearest(query, best2, table, local, origin, inv_cell, bound, r, chunks):
    """The next ring of :func:`_grid_nearest` for the queries it did not settle: the cells at Chebyshev
    distance ``r`` (>= 2) from each query's cell, read only where their gap is below the query's best
    squared distance so far (``best2``, updated in place). The block of cells within ``r`` then has
    faces at least ``r`` cells away, so most points just off the reference (noise tails, a hole's rim)
    settle at ``r`` = 2 without a tree. Returns where the best is now the answer."""
    n = query.shape[0]
    exact = np.zeros(n, np.bool_)
    cell = 1.0 / inv_cell
    for c in numba.prange(chunks):
        gap = np.empty((3, 2 * r + 1))  # per axis, the squared gap to the cells at offset -r .. r
        for p in range(n * c // chunks, n * (c + 1) // chunks):
            x, y, z, fx, fy, fz, cx, cy, cz = _locate(query, p, origin, inv_cell, r, gap)
            best = best2[p]
            for i in range(2 * r + 1):
                for j in range(2 * r + 1):
                    for k in range(2 * r + 1):
                        if max(abs(i - r), abs(j - r), abs(k - r)) != r:
                            continue  # inside the block already read
                        if gap[0, i] + gap[1, j] + gap[2, k] >= best:
                            continue
                        best = nearest_in_cell(table, local, x, y, z, cx + i - r, cy + j - r, cz + k - r,
                                               best)
            faces = min(fx - (cx - r), cx + r + 1 - fx, fy - (cy - r), cy + r + 1 - fy, fz - (cz - r),
                        cz + r + 1 - fz)
            margin = max(0.0, faces - 1e-9) * cell
            best2[p] = best
            exact[p] = best <= margin * margin or margin >= bound
    return exact


class NearCells:
    """The cells within one cell of a reference point, for the test :meth:`may_be_near`.

    Args:
        reference: ``(M, 3)`` points.
        bound: the distance below which a reference point must be found (> 0).
    """

    def __init__(self, reference: np.ndarray, bound: float):
        if not bound > 0:
            raise ValueError(f"bound must be positive, got {bound}")
        reference = np.ascontiguousarray(reference, dtype=np.float64)
        self.bound = float(bound)
        if len(reference) == 0:
            self.cell, self.origin = 1.0, np.zeros(3)
            self.near = np.zeros((1, 1, 1), np.uint8)
            return
        low, high = column_bounds(reference)
        # The margin keeps rounding in (p - origin) / cell from splitting a pair closer than the bound
        # across two cells; the cap bounds the grid's memory.
        self.cell = max(self.bound * (1 + 1e-6), float((high - low).max()) / (MAX_CELLS_PER_AXIS - 3))
        # at least one empty cell around the reference: room for the dilation
        self.origin = low - 1.5 * self.cell
        dims = np.floor((high - self.origin) / self.cell).astype(np.int64) + 2
        self.near = _dilated_occupancy(reference, self.origin, 1.0 / self.cell, dims)

    @classmethod
    def from_arrays(cls, near: np.ndarray, cell: float, origin: np.ndarray, bound: float) -> "NearCells":
        """The cells as :meth:`__init__` computed them (``near`` uint8 grid, cell side, grid origin)."""
        cells = cls.__new__(cls)
        cells.near = np.ascontiguousarray(near, dtype=np.uint8)
        cells.cell, cells.origin, cells.bound = float(cell), np.asarray(origin, np.float64), float(bound)
        return cells

    def _cells_of(self, points: np.ndarray) -> np.ndarray:
        points = np.ascontiguousarray(points, dtype=np.float64)
        with compiled_threads():
            return _lookup(points, self.near, self.origin, 1.0 / self.cell, self._sub)

    @property
    def _sub(self) -> int:
        """Sub-cells per axis for the search order, as many as 2^24 counters allow (up to 4)."""
        return int(max(1, min(_ORDER_SUBDIVISION, (_ORDER_KEYS / self.near.size) ** (1 / 3))))

    def may_be_near(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: False where no reference point is within ``bound`` of the point (certain); True
        where one may be."""
        return self._cells_of(points) >= 0

    def search_order(self, points: np.ndarray) -> np.ndarray:
        """Indices of the points that :meth:`may_be_near`, grouped by (sub-)cell: (K,) int64."""
        return _cell_order(self._cells_of(points), self.near.size * self._sub ** 3)


def bounded_nearest(query: np.ndarray, reference: np.ndarray, bound: float, index=None) -> np.ndarray:
    """Distance of each ``query`` point ``(N, 3)`` to its nearest ``reference`` point ``(M, 3)``, exact
    where it is below ``bound`` and ``bound`` elsewhere. ``index``: the reference's
    :class:`~dmvsnet.evaluation.reference_index.ReferenceIndex` for this bound, if one was built or
    cached (else it is built here). Returns (N,) float64."""
    dist = np.full(len(query), float(bound))
    if len(reference) == 0 or len(query) == 0:
        return dist
    reference = np.ascontiguousarray(reference, dtype=np.float64)
    if index is not None and (index.num_points != len(reference) or index.bound != float(bound)):
        raise ValueError(f"the index is of {index.num_points} points and bound {index.bound}, not of this "
                         f"reference ({len(reference)} points) and bound {bound}")
    cells = NearCells(reference, bound) if index is None else index.cells
    candidates = cells.search_order(query)
    if len(candidates) == 0:
        return dist
    grid = HashGrid.build(reference, bound / GRID_CELLS_PER_BOUND) if index is None else index.grid
    searched = np.ascontiguousarray(query[candidates], dtype=np.float64)
    with compiled_threads() as threads:
        chunks = max(1, min(16 * threads, len(candidates) // _CHUNK_QUERIES))
        best2, exact = _grid_nearest(searched, grid.table, grid.local, grid.origin, grid.inv_cell,
                                     float(bound), chunks)
        for r in range(2, SHELLS + 1):
            # Ring r settles a query only if its nearest is within about r + 1 cells; one with nothing
            # that near yet (a hole's middle) goes straight to the coarse search.
            ring = np.flatnonzero(~exact & (best2 < ((r + 1) / grid.inv_cell) ** 2))
            if len(ring) == 0:
                break
            part = best2[ring]
            chunks = max(1, min(16 * threads, len(ring) // _CHUNK_QUERIES))
            settled = _shell_nearest(np.ascontiguousarray(searched[ring]), part, grid.table, grid.local,
                                     grid.origin, grid.inv_cell, float(bound), r, chunks)
            best2[ring] = part
            exact[ring] = settled
    dist[candidates] = np.minimum(np.sqrt(best2), bound)
    rest = candidates[~exact]
    if len(rest):  # the fine grid did not settle these (the nearest is beyond a cell or two)
        coarse = coarse_grid(reference, bound) if index is None else index.coarse
        dist[rest] = ball_nearest(query[rest], coarse, bound, best2[~exact])
    return dist


__all__ = ["MAX_CELLS_PER_AXIS", "GRID_CELLS_PER_BOUND", "NearCells", "bounded_nearest"]
