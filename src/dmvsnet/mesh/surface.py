"""A fused point cloud -> a trimmed, coloured triangle mesh (``dmvsnet mesh``).

Steps: oriented normals (the cloud's own, from ``dmvsnet fuse``, or estimated); screened Poisson
reconstruction (:mod:`.poisson`); trimming of the faces no point supports (:mod:`.support`) and of
those on non-manifold edges; optional decimation to a face budget; vertex colours from the nearest
point; PLY and/or glb.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Dict, Optional, Sequence

import numpy as np

from dmvsnet.errors import DMVSNetError, FormatError, PathLike
from dmvsnet.io.ply import PointCloud, read_ply
from dmvsnet.mesh.depth_choice import choose_depth
from dmvsnet.mesh.export import check_outputs, write_meshes
from dmvsnet.mesh.options import MeshOptions
from dmvsnet.mesh.poisson import decimate, estimate_normals, manifold_edges, poisson_surface
from dmvsnet.mesh.support import keep_faces, nearest_colors, nearest_points, supported_vertices

logger = logging.getLogger(__name__)

# fewer points than this cannot outline a surface (a tetrahedron's worth of planes, with neighbours)
MIN_POINTS = 10


@dataclass
class Mesh:
    """``vertices`` (V, 3) float64, ``faces`` (F, 3) int64, ``colors`` (V, 3) uint8 or None;
    ``stats``: counts and seconds per stage."""

    vertices: np.ndarray
    faces: np.ndarray
    colors: Optional[np.ndarray] = None
    stats: Dict[str, float] = field(default_factory=dict)


def check_cloud(cloud: PointCloud, source: PathLike = "<points>") -> None:
    """Refuse (:class:`FormatError` naming ``source``) a cloud that cannot be meshed: too few points,
    all at one place, or non-finite normals."""
    if len(cloud) == 0:
        raise FormatError(source, "the cloud has no points")
    if len(cloud) < MIN_POINTS:
        raise FormatError(source, f"{len(cloud)} points are too few to mesh (at least {MIN_POINTS})")
    if np.ptp(cloud.points, axis=0).max() == 0:
        raise FormatError(source, "every point is at the same place")
    if cloud.normals is not None and not np.isfinite(cloud.normals).all():
        bad = int(np.argwhere(~np.isfinite(cloud.normals).all(axis=1))[0, 0])
        raise FormatError(source, f"vertex {bad} has a non-finite normal")


def mesh_cloud(cloud: PointCloud, options: Optional[MeshOptions] = None,
               source: PathLike = "<points>") -> Mesh:
    """The trimmed, decimated and coloured Poisson mesh of ``cloud`` (checked first, :func:`check_cloud`);
    ``stats["depth"]`` the octree depth solved at (``options.depth``, or the one chosen from the cloud)."""
    from scipy.spatial import cKDTree

    options = options or MeshOptions()
    check_cloud(cloud, source)
    if options.depth is None:  # (the cloud decides: module doc of depth_choice)
        options = options.with_(depth=choose_depth(cloud.points, options.cell_points, options.max_depth))
    stats: Dict[str, float] = {"points": len(cloud), "depth": options.depth}
    t = time.perf_counter()
    normals = cloud.normals
    if normals is None:
        logger.info("%s has no normals: estimating them from %d neighbours", source,
                    options.normal_neighbours)
        normals = estimate_normals(cloud.points, options.normal_neighbours)
        stats["normals_s"] = time.perf_counter() - t
        t = time.perf_counter()
    surface = poisson_surface(cloud.points, normals, options)
    stats.update(poisson_s=time.perf_counter() - t, poisson_faces=len(surface.faces), cell=surface.cell)
    logger.info("Poisson depth %d (cells of %.3g): %d faces in %.1f s", options.depth, surface.cell,
                len(surface.faces), stats["poisson_s"])

    t = time.perf_counter()
    tree = cKDTree(cloud.points)
    distance, _ = nearest_points(tree, surface.vertices, options.threads)
    keep = supported_vertices(distance, options.trim_cells * surface.cell, surface.densities,
                              options.density_quantile)
    vertices, faces = keep_faces(surface.vertices, surface.faces, keep)
    if len(faces) == 0:
        raise DMVSNetError(f"{source}: trimming removed every face (--trim-cells {options.trim_cells:g}, "
                           f"--density-quantile {options.density_quantile:g}); loosen or turn them off (0)")
    vertices, faces = manifold_edges(vertices, faces)
    stats["trimmed_faces"] = len(faces)
    if options.faces is not None and len(faces) > options.faces:
        vertices, faces = decimate(vertices, faces, options.faces)
    colors = None if cloud.colors is None else nearest_colors(tree, cloud.colors, vertices, options.threads)
    stats.update(trim_s=time.perf_counter() - t, faces=len(faces), vertices=len(vertices))
    logger.info("trimmed to %d faces%s, %d vertices, in %.1f s", stats["trimmed_faces"],
                f", decimated to {len(faces)}" if len(faces) < stats["trimmed_faces"] else "",
                len(vertices), stats["trim_s"])
    return Mesh(vertices, faces, colors, stats)


def mesh_file(cloud_path: PathLike, outputs: Sequence[PathLike],
              options: Optional[MeshOptions] = None) -> Mesh:
    """Mesh the PLY cloud ``cloud_path`` and write each of ``outputs`` (.ply / .glb); every output and
    the cloud are checked before any work, and nothing is written unless all of it succeeds."""
    paths = check_outputs(outputs, cloud_path)
    cloud = read_ply(cloud_path)
    mesh = mesh_cloud(cloud, options, cloud_path)
    write_meshes(paths, mesh.vertices, mesh.faces, mesh.colors)
    return mesh


__all__ = ["Mesh", "MIN_POINTS", "check_cloud", "mesh_cloud", "mesh_file"]
