"""Screened Poisson surface reconstruction (Kazhdan and Hoppe 2013), normal estimation and quadric
decimation, through Open3D's CPU build.

Why Open3D and not PyMeshLab (both wrap Kazhdan's PoissonRecon; measured on 2 cores, docs/mesh.md):

* licence: Open3D is MIT like dmvsnet; PyMeshLab is GPL-3, and an MIT package that requires it
  would hand every user a GPL obligation for the whole program they distribute;
* speed: on the demo's 720,436-point cloud at depth 9, on 2 cores shared with other work, Open3D
  took 5.3-18.5 s in five runs; PyMeshLab with 2 threads 8.1-258 s (82, 157 and 258 s in three of
  five: its threads stall when another process holds a core), with 1 thread 13.7-15.0 s. The meshes
  score alike (DTU protocol, trimmed 2 mm from the points: overall 1.696 and 1.721 mm);
* size: both wheels are about 105 MB; Open3D brings 46 small pure-Python packages with it (dash,
  flask, ipywidgets: its web visualiser), 33 MB more to download.

The library is imported inside the functions: ``dmvsnet --help`` must not load it.
"""
from __future__ import annotations

import contextlib
import logging
import os
import sys
import tempfile
from dataclasses import dataclass
from typing import Iterator

import numpy as np

from dmvsnet.errors import DMVSNetError
from dmvsnet.mesh.options import MeshOptions

logger = logging.getLogger(__name__)

# Open3D's default: the solve's cube is the points' bounding box enlarged by this factor
_SCALE = 1.1


def _open3d():
    import open3d as o3d

    # its progress and warnings go to stdout; dmvsnet reports through logging
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    return o3d


def _cloud(points: np.ndarray, normals: np.ndarray = None):
    o3d = _open3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    if normals is not None:
        pcd.normals = o3d.utility.Vector3dVector(np.asarray(normals, np.float64))
    return pcd


@contextlib.contextmanager
def _native_output_to_log() -> Iterator[None]:
    """Run the block with the process's stdout and stderr (file descriptors 1 and 2) in a temporary
    file, then log what it holds at debug level: PoissonRecon writes its warnings ("bad average
    roots") straight to them, past Open3D's verbosity setting."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            sink.seek(0)
            text = sink.read().decode(errors="replace").strip()
            if text:
                logger.debug("PoissonRecon: %s", " ".join(text.split()))


@dataclass
class PoissonSurface:
    """``vertices`` (V, 3) float64, ``faces`` (F, 3) int64, ``densities`` (V,) (how many points
    support each vertex: low where the surface was extrapolated) and ``cell`` (the finest octree
    cell's size, in the points' units)."""

    vertices: np.ndarray
    faces: np.ndarray
    densities: np.ndarray
    cell: float


def cell_size(points: np.ndarray, depth: int) -> float:
    """Edge of the finest cell of a depth-``depth`` solve over ``points`` (N, 3)."""
    return float(np.ptp(points, axis=0).max()) * _SCALE / 2 ** depth


def poisson_surface(points: np.ndarray, normals: np.ndarray, options: MeshOptions) -> PoissonSurface:
    """Screened Poisson surface of ``points`` (N, 3) with oriented ``normals`` (N, 3)."""
    o3d = _open3d()
    cloud = _cloud(points, normals)
    with _native_output_to_log():
        mesh, densities = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
            cloud, depth=options.depth, scale=_SCALE, point_weight=options.point_weight,
            n_threads=options.threads or -1)
    faces = np.asarray(mesh.triangles, np.int64)
    if len(faces) == 0:
        raise DMVSNetError(f"Poisson reconstruction of {len(points)} points gave no surface (are they "
                           f"all on a line, or the normals zero?)")
    return PoissonSurface(np.asarray(mesh.vertices), faces, np.asarray(densities),
                          cell_size(points, options.depth))


def estimate_normals(points: np.ndarray, neighbours: int) -> np.ndarray:
    """Unit normals (N, 3) of a cloud that has none: a plane through each point's ``neighbours``
    nearest points, oriented consistently by propagating along the neighbour graph (Hoppe 1992), then
    all turned so that most face away from the centroid.

    Without the cameras nothing says which side a surface was seen from; propagation makes the sides
    agree (what Poisson needs), the centroid test guesses the whole cloud's side (right for an object
    seen from around it). Clouds from ``dmvsnet fuse`` carry normals facing their cameras instead.
    """
    o3d = _open3d()
    pcd = _cloud(points)
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(neighbours))
    pcd.orient_normals_consistent_tangent_plane(neighbours)
    normals = np.asarray(pcd.normals)
    if np.einsum("ij,ij->i", normals, points - points.mean(axis=0)).mean() < 0:
        normals = -normals
    return normals


def open3d_mesh(vertices: np.ndarray, faces: np.ndarray):
    """An Open3D TriangleMesh of ``vertices`` (V, 3) and ``faces`` (F, 3)."""
    o3d = _open3d()
    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(vertices, np.float64)),
                                     o3d.utility.Vector3iVector(np.asarray(faces, np.int32)))


def manifold_edges(vertices: np.ndarray, faces: np.ndarray):
    """The mesh without the faces that make an edge non-manifold (shared by three faces or more), the
    smallest of each such edge's faces going first -> (vertices (V', 3), faces (F', 3)).

    PoissonRecon's iso-surface leaves such edges where strong screening folds the surface (about 2,650
    of 0.85 M edges on the demo's cloud at depth 9; removing their faces, 0.8 % of them, changed no
    DTU figure by 0.001 mm), and decimation, viewers' normals and printing all assume two faces an edge.
    """
    mesh = open3d_mesh(vertices, faces).remove_non_manifold_edges()
    mesh.remove_unreferenced_vertices()
    return np.asarray(mesh.vertices), np.asarray(mesh.triangles, np.int64)


def decimate(vertices: np.ndarray, faces: np.ndarray, target: int):
    """Quadric edge-collapse decimation (Garland and Heckbert) to at most ``target`` faces ->
    (vertices (V', 3), faces (F', 3))."""
    mesh = open3d_mesh(vertices, faces).simplify_quadric_decimation(target_number_of_triangles=int(target))
    mesh.remove_unreferenced_vertices()
    return np.asarray(mesh.vertices), np.asarray(mesh.triangles, np.int64)


__all__ = ["PoissonSurface", "cell_size", "poisson_surface", "estimate_normals", "manifold_edges", "decimate",
           "open3d_mesh"]
