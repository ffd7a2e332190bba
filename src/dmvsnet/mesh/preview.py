"""A lighter copy of a mesh for display: the report embeds its surface in the page, where a million
faces would make a 15 MB file the browser parses before it draws anything.

Quadric decimation keeps the shape best but is an order of magnitude slower than vertex clustering
(every vertex in a grid cell merged into one, at their mean) for the same budget (docs/performance.md).
A preview is looked at, not measured, so clustering it is.
"""
from __future__ import annotations

import numpy as np

from dmvsnet.mesh.poisson import open3d_mesh
from dmvsnet.mesh.surface import Mesh

# attempts at a coarser grid when the first one leaves more faces than the budget
_TRIES = 4


def mean_edge(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Mean length of the edges of ``faces`` (F, 3) over ``vertices`` (V, 3) (each edge of a face once)."""
    corners = vertices[faces]
    return float(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).mean())


def facing(vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``faces`` (F, 3) with the winding of each turned where its normal points against the mean of its
    vertices' ``normals`` (V, 3)."""
    corners = vertices[faces]
    own = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    against = np.einsum("ij,ij->i", own, normals[faces].sum(axis=1)) < 0
    faces = faces.copy()
    faces[against] = faces[against][:, [0, 2, 1]]
    return faces


def cluster(mesh: Mesh, cell: float) -> Mesh:
    """``mesh`` with the vertices of each cubic cell of edge ``cell`` merged at their mean position,
    normal and colour; faces that collapse are dropped, and each kept face is wound as the surface
    around it faces (merging turns some over, and a viewer shades a turned face as its back: dark
    specks all over the preview)."""
    import open3d as o3d

    o3d_mesh = open3d_mesh(mesh.vertices, mesh.faces)
    o3d_mesh.compute_vertex_normals()
    if mesh.colors is not None:
        o3d_mesh.vertex_colors = o3d.utility.Vector3dVector(mesh.colors / 255.0)
    merged = o3d_mesh.simplify_vertex_clustering(cell, o3d.geometry.SimplificationContraction.Average)
    merged.remove_degenerate_triangles()
    merged.remove_unreferenced_vertices()
    colors = None
    if mesh.colors is not None:
        colors = np.clip(np.round(np.asarray(merged.vertex_colors) * 255.0), 0, 255).astype(np.uint8)
    vertices = np.asarray(merged.vertices)
    faces = facing(vertices, np.asarray(merged.triangles, np.int64), np.asarray(merged.vertex_normals))
    return Mesh(vertices, faces, colors)


def preview_mesh(mesh: Mesh, max_faces: int) -> Mesh:
    """``mesh`` itself when it has at most ``max_faces`` faces, else a clustered copy with at most
    that many: the grid cell starts at the mean edge times the square root of the excess (faces of a
    surface grow with the inverse square of the cell) and grows until the budget is met."""
    if len(mesh.faces) <= max_faces:
        return mesh
    cell = mean_edge(mesh.vertices, mesh.faces) * np.sqrt(len(mesh.faces) / max_faces)
    for _ in range(_TRIES):
        small = cluster(mesh, cell)
        if len(small.faces) <= max_faces:
            return small
        cell *= 1.05 * np.sqrt(len(small.faces) / max_faces)
    keep = np.sort(np.random.default_rng(0).choice(len(small.faces), max_faces, replace=False))
    return Mesh(small.vertices, small.faces[keep], small.colors)  # (a fixed subset: the budget holds)


__all__ = ["mean_edge", "facing", "cluster", "preview_mesh"]
