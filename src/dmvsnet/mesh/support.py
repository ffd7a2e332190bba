"""How a reconstructed surface relates to the points it came from: trimming where no point supports
it, and vertex colours from the nearest point.

Poisson reconstruction closes every surface: where the cloud has holes or ends (the back of an
object no camera saw, the edge of the table) it extrapolates smooth sheets. Two signals say where:
the distance from a vertex to the nearest point, and the solver's density (how many points lie
behind a vertex; low where it extrapolated).
"""
from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
from scipy.spatial import cKDTree


def nearest_points(tree: cKDTree, vertices: np.ndarray, threads: int = 0) -> Tuple[np.ndarray, np.ndarray]:
    """Distance ``(V,)`` and index ``(V,)`` of the nearest point of ``tree`` to each vertex (``threads``
    0: all cores)."""
    return tree.query(vertices, workers=threads or -1)


def supported_vertices(distance: np.ndarray, max_distance: float, densities: Optional[np.ndarray] = None,
                       density_quantile: float = 0.0) -> np.ndarray:
    """``(V,)`` bool: vertices within ``max_distance`` of a point (0: no limit) whose density is at
    least the ``density_quantile`` quantile of ``densities`` (0: no limit)."""
    keep = np.ones(len(distance), bool)
    if max_distance > 0:
        keep &= distance <= max_distance
    if densities is not None and density_quantile > 0:
        keep &= densities >= np.quantile(densities, density_quantile)
    return keep


def keep_faces(vertices: np.ndarray, faces: np.ndarray, keep: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """The faces whose three vertices are kept, with the vertices they use (renumbered) ->
    (vertices (V', 3), faces (F', 3)); a face with any removed vertex goes (no face is cut)."""
    faces = faces[keep[faces].all(axis=1)]
    used = np.zeros(len(vertices), bool)
    used[faces.ravel()] = True
    renumber = np.cumsum(used) - 1
    return vertices[used], renumber[faces]


def nearest_colors(tree: cKDTree, colors: np.ndarray, vertices: np.ndarray, threads: int = 0) -> np.ndarray:
    """``(V, 3)`` uint8: each vertex takes the colour of its nearest point (``colors`` (N, 3) uint8,
    the tree's points' colours)."""
    return colors[nearest_points(tree, vertices, threads)[1]]


__all__ = ["nearest_points", "supported_vertices", "keep_faces", "nearest_colors"]
