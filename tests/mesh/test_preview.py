"""The report's preview of a large mesh: within its face budget, the same surface, and every face
wound as the surface around it faces (vertex clustering turns some over)."""
import numpy as np

from dmvsnet.mesh import MeshOptions, mesh_cloud
from dmvsnet.mesh.preview import facing, preview_mesh
from support.f_shape import f_grid_mesh
from support.spheres import sphere_cloud


def test_a_face_turned_against_its_vertices_normals_is_turned_back():
    vertices = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    up = np.tile([0.0, 0, 1], (3, 1))
    assert facing(vertices, np.array([[0, 1, 2]]), up).tolist() == [[0, 1, 2]]  # already facing +z
    assert facing(vertices, np.array([[0, 2, 1]]), up).tolist() == [[0, 1, 2]]


def test_the_preview_of_a_sphere_keeps_its_shape_colours_and_outward_faces():
    mesh = mesh_cloud(sphere_cloud(4000), MeshOptions(depth=6))
    small = preview_mesh(mesh, len(mesh.faces) // 6)
    assert len(mesh.faces) // 12 < len(small.faces) <= len(mesh.faces) // 6
    assert np.abs(np.linalg.norm(small.vertices, axis=1) - 1).max() < 0.05
    top = small.vertices[:, 2] > 0.2
    assert (small.colors[top] == [255, 0, 0]).all(axis=1).mean() > 0.95
    assert preview_mesh(mesh, len(mesh.faces)) is mesh  # within the budget: as it is


def _normals(mesh):
    corners = mesh.vertices[mesh.faces]
    return np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])


def test_no_face_of_a_flat_surface_is_turned_over_in_its_preview():
    mesh = f_grid_mesh(cell=0.01)  # every face towards +z
    mesh.vertices = mesh.vertices + np.random.default_rng(0).normal(0, 0.001, mesh.vertices.shape) * [1, 1, 0]
    assert (_normals(mesh)[:, 2] > 0).all()
    small = preview_mesh(mesh, 5000)
    assert len(small.faces) <= 5000 and (_normals(small)[:, 2] > 0).all()  # (12 turned over unfixed)
