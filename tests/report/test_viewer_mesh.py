"""The surface in the report's viewer: packed compactly and read back as it was (positions within
their 16-bit quantisation, colours and faces exactly), 32-bit indices where 16 bits do not reach,
and a preview within its face budget when the mesh is larger."""
import base64

import numpy as np

from support.f_shape import GREEN, f_grid_mesh
from dmvsnet.mesh import Mesh
from dmvsnet.report.viewer_mesh import GREY, mesh_payload


def _unpack(data):
    q = np.frombuffer(base64.b64decode(data["vertices"]), "<u2").reshape(-1, 3)
    vertices = np.asarray(data["origin"]) + q * np.asarray(data["step"])
    faces = np.frombuffer(base64.b64decode(data["faces"]), f"<u{data['index_bits'] // 8}").reshape(-1, 3)
    colors = np.frombuffer(base64.b64decode(data["colors"]), np.uint8).reshape(-1, 3)
    return vertices, faces, colors


def test_a_mesh_within_the_budget_round_trips():
    mesh = f_grid_mesh()
    data = mesh_payload(mesh)
    vertices, faces, colors = _unpack(data)
    assert data["index_bits"] == 16 and data["count"] == data["total"] == len(mesh.faces)
    assert np.abs(vertices - mesh.vertices).max() <= 0.51 * max(data["step"]) + 1e-12
    assert np.array_equal(faces, mesh.faces) and (colors == GREEN).all()


def test_many_vertices_take_32_bit_indices_and_a_mesh_without_colours_is_grey():
    n = 300  # 90,601 vertices: past what 16 bits index
    g = np.arange(n + 1)
    gx, gy = np.meshgrid(g, g, indexing="xy")
    vertices = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)]).astype(float)
    a = (gy[:-1, :-1] * (n + 1) + gx[:-1, :-1]).ravel()
    faces = np.concatenate([np.column_stack([a, a + 1, a + n + 2]),
                            np.column_stack([a, a + n + 2, a + n + 1])])
    data = mesh_payload(Mesh(vertices, faces), max_faces=len(faces))
    v, f, c = _unpack(data)
    assert data["index_bits"] == 32 and np.array_equal(f, faces) and f.max() == len(vertices) - 1
    assert (c == GREY).all() and np.allclose(v, vertices, atol=0.51 * max(data["step"]))


def test_a_larger_mesh_is_shown_as_a_preview_within_the_budget():
    mesh = f_grid_mesh(cell=0.01)  # some 48,000 faces
    data = mesh_payload(mesh, max_faces=5000)
    vertices, faces, colors = _unpack(data)
    assert data["total"] == len(mesh.faces) and 2500 < data["count"] <= 5000
    assert faces.max() < len(vertices) and (colors == GREEN).all()
    # the preview is the same surface: on the plane, inside the F's square
    assert np.allclose(vertices[:, 2], 5.0, atol=1e-3) and np.abs(vertices[:, :2]).max() <= 1.0 + 1e-3
