"""Whether a triangle mesh is closed and manifold: the checks a mesh for printing, simulation or a
game engine must pass, and what trimming gives up on purpose (it opens the surface where no point
supports it)."""
from __future__ import annotations

from typing import Dict

import numpy as np

from dmvsnet.mesh.poisson import open3d_mesh


def edge_use(faces: np.ndarray) -> np.ndarray:
    """How many faces use each distinct undirected edge of ``faces`` (F, 3) -> (E,) counts."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return counts


def topology(vertices: np.ndarray, faces: np.ndarray) -> Dict[str, object]:
    """``watertight``: every edge is shared by exactly two faces (trimesh's definition; Open3D's also
    tests self-intersection, quadratic in the faces); ``edge_manifold``: no edge has more than two;
    ``vertex_manifold``: the faces around each vertex form one fan; ``boundary_edges``: edges of one
    face (the rims of the holes and cuts); ``non_manifold_edges``: edges of three faces or more."""
    counts = edge_use(np.asarray(faces, np.int64))
    return {"watertight": bool((counts == 2).all()), "edge_manifold": bool((counts <= 2).all()),
            "vertex_manifold": bool(open3d_mesh(vertices, faces).is_vertex_manifold()),
            "boundary_edges": int((counts == 1).sum()), "non_manifold_edges": int((counts > 2).sum())}


__all__ = ["edge_use", "topology"]
