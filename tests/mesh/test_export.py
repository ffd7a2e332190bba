"""Mesh files: PLY and glb that load back with their colours; a failed write replaces nothing."""
import errno
import io
from pathlib import Path

import numpy as np
import pytest
import trimesh

from dmvsnet.mesh.export import write_meshes

TETRA = (np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]), np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2],
                                                                              [1, 2, 3]]))
COLORS = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [9, 9, 9]], np.uint8)


def test_ply_and_glb_keep_vertices_faces_and_colours(tmp_path):
    paths = [tmp_path / "t.ply", tmp_path / "t.glb"]
    write_meshes(paths, *TETRA, COLORS)
    for path in paths:
        mesh = trimesh.load(path, force="mesh", process=False)
        assert np.allclose(mesh.vertices, TETRA[0]) and (mesh.faces == TETRA[1]).all()
        assert (np.asarray(mesh.visual.vertex_colors)[:, :3] == COLORS).all()
        assert mesh.is_watertight


def test_a_failed_write_replaces_nothing(tmp_path, monkeypatch):
    (tmp_path / "old.ply").write_bytes(b"the user's earlier mesh")
    calls = []

    def write_bytes(self, data):
        calls.append(self)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        with Path.open(self, "wb") as f:
            return f.write(data)

    monkeypatch.setattr(Path, "write_bytes", write_bytes)
    with pytest.raises(OSError):
        write_meshes([tmp_path / "old.ply", tmp_path / "new.glb"], *TETRA, COLORS)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.ply"]  # no temporaries, no new.glb
    assert (tmp_path / "old.ply").read_bytes() == b"the user's earlier mesh"


def test_a_matte_two_sided_material_is_added_to_a_glb_without_changing_its_geometry():
    import json
    import struct

    from dmvsnet.errors import DMVSNetError
    from dmvsnet.mesh.export import MATTE, encode, with_matte_material

    plain = encode("glb", *TETRA, COLORS)
    glb = with_matte_material(plain)
    length = struct.unpack_from("<I", glb, 12)[0]
    doc = json.loads(glb[20:20 + length])
    assert doc["materials"] == [MATTE] and MATTE["doubleSided"]
    assert doc["meshes"][0]["primitives"][0]["material"] == 0
    assert struct.unpack_from("<I", glb, 8)[0] == len(glb) and length % 4 == 0
    assert glb.endswith(plain[20 + struct.unpack_from("<I", plain, 12)[0]:])  # the binary chunk as it was
    mesh = trimesh.load(io.BytesIO(glb), file_type="glb", force="mesh", process=False)
    assert np.allclose(mesh.vertices, TETRA[0]) and (mesh.faces == TETRA[1]).all()
    assert with_matte_material(glb) == glb  # once is enough
    with pytest.raises(DMVSNetError, match="glTF"):
        with_matte_material(b"ply\n" + bytes(40))
