"""The Poisson mesh of a sampled sphere: closed, on the sphere, coloured from its points; trimming,
estimated normals, the solver's prints kept off the terminal, and the refusals of clouds that cannot be
meshed (decimation: tests/cli/test_mesh_cli.py)."""
import logging
import os

import numpy as np
import pytest

from dmvsnet.errors import DMVSNetError, FormatError
from dmvsnet.io.ply import PointCloud
from dmvsnet.mesh import MeshOptions, mesh_cloud, surface
from dmvsnet.mesh.poisson import PoissonSurface, manifold_edges
from dmvsnet.mesh.support import keep_faces, supported_vertices
from dmvsnet.mesh.topology import topology
from support.spheres import sphere_cloud

FAST = MeshOptions(depth=5)


def _radial_error(mesh, radius=1.0):
    return np.abs(np.linalg.norm(mesh.vertices, axis=1) - radius)


def test_sphere_mesh_is_closed_and_on_thesphere_cloud():
    mesh = mesh_cloud(sphere_cloud(), FAST)
    # cells of 2.2 / 32 = 0.069: the surface lies within a fraction of one; points 0.079 apart, so no
    # vertex is 2 cells from every point and nothing is trimmed
    assert _radial_error(mesh).max() < 0.02
    top = topology(mesh.vertices, mesh.faces)
    assert top == {"watertight": True, "edge_manifold": True, "vertex_manifold": True, "boundary_edges": 0,
                   "non_manifold_edges": 0}
    assert mesh.stats["faces"] == mesh.stats["poisson_faces"]  # nothing unsupported to trim
    z = mesh.vertices[:, 2]
    assert (mesh.colors[z > 0.1] == [255, 0, 0]).all() and (mesh.colors[z < -0.1] == [0, 0, 255]).all()


def test_trimming_removes_the_surface_no_point_supports():
    cap = sphere_cloud(4000)
    half = cap.points[:, 2] > 0  # only the upper half seen: Poisson closes it with an invented lid
    cap = PointCloud(cap.points[half], cap.colors[half], cap.normals[half])
    trimmed = mesh_cloud(cap, FAST.with_(trim_cells=2))
    # the cap (area 2 pi) closed by a lid (pi, in the solve's box), then the cap alone
    assert trimmed.stats["poisson_faces"] > 1.25 * trimmed.stats["faces"]
    assert trimmed.vertices[:, 2].min() > -2 * trimmed.stats["cell"]  # within the 2 cells of the rim
    assert trimmed.vertices[:, 2].max() > 0.99
    assert topology(trimmed.vertices, trimmed.faces)["boundary_edges"] > 0  # an open cap now


def test_support_by_distance_and_density():
    distance = np.array([0.0, 0.5, 1.0, 2.0])
    densities = np.array([5.0, 1.0, 4.0, 3.0])
    assert supported_vertices(distance, 1.0).tolist() == [True, True, True, False]
    assert supported_vertices(distance, 0.0, densities, 0.3).tolist() == [True, False, True, True]
    vertices = np.arange(12.0).reshape(4, 3)
    v, f = keep_faces(vertices, np.array([[0, 1, 2], [1, 2, 3]]), np.array([True, True, True, False]))
    assert f.tolist() == [[0, 1, 2]] and np.array_equal(v, vertices[:3])  # vertex 3 unused, dropped


def test_a_cloud_without_normals_gets_them_estimated():
    cloud = sphere_cloud(seed=1)
    cloud.normals = None
    mesh = mesh_cloud(cloud, FAST)
    assert _radial_error(mesh).max() < 0.02 and "normals_s" in mesh.stats


@pytest.mark.parametrize("points, message", [
    (np.zeros((0, 3)), "no points"),
    (np.random.default_rng(0).random((5, 3)), "too few"),
    (np.ones((50, 3)), "same place"),
])
def test_clouds_that_cannot_be_meshed_are_refused(points, message):
    with pytest.raises(FormatError, match=message):
        mesh_cloud(PointCloud(points), FAST, "c.ply")


def test_non_finite_normals_are_refused():
    cloud = sphere_cloud()
    cloud.normals[7] = np.nan
    with pytest.raises(FormatError, match="vertex 7 has a non-finite normal"):
        mesh_cloud(cloud, FAST, "c.ply")


def test_trimming_every_face_is_one_error(monkeypatch):
    corners = np.array([[5.0, 5, 5], [6, 5, 5], [5, 6, 5]])
    far = PoissonSurface(corners, np.array([[0, 1, 2]]), np.ones(3), 0.1)
    monkeypatch.setattr(surface, "poisson_surface", lambda *a: far)  # a surface nowhere near the points
    with pytest.raises(DMVSNetError, match="trimming removed every face"):
        mesh_cloud(sphere_cloud(), FAST)


@pytest.mark.parametrize("bad, setting", [({"depth": 3}, "mesh: depth"), ({"depth": 14}, "mesh: depth"),
                                          ({"faces": 2}, "mesh: faces"), ({"trim_cells": -1}, "trim_cells"),
                                          ({"density_quantile": 1.0}, "density_quantile"),
                                          ({"point_weight": float("nan")}, "point_weight"),
                                          ({"max_depth": 14}, "mesh: max_depth"),
                                          ({"cell_points": 0.0}, "cell_points")])
def test_options_refuse_bad_values(bad, setting):
    with pytest.raises(DMVSNetError, match=setting):
        MeshOptions(**bad)
    MeshOptions(**{k: type(v)(4) if not isinstance(v, float) else 0.5 for k, v in bad.items()})


def test_the_solver_s_own_prints_go_to_the_debug_log(capfd, caplog):
    from dmvsnet.mesh.poisson import _native_output_to_log

    with caplog.at_level(logging.DEBUG, "dmvsnet.mesh.poisson"), _native_output_to_log():
        os.write(1, b"[WARNING] bad average roots: 2\n")  # as PoissonRecon writes, past Python
        os.write(2, b"Extract\n")
    assert capfd.readouterr() == ("", "")
    assert "PoissonRecon: [WARNING] bad average roots: 2 Extract" in caplog.text


def test_faces_on_non_manifold_edges_are_removed():
    # three fins on the edge (0, 1), the third the smallest: it goes, the other two stay
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 0.1]])
    faces = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    assert topology(vertices, faces)["non_manifold_edges"] == 1
    v, f = manifold_edges(vertices, faces)
    assert topology(v, f)["edge_manifold"] and len(f) == 2 and 0.1 not in v[:, 2]
