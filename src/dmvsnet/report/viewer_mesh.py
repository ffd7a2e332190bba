"""The surface mesh inside the report's viewer: a preview of at most :data:`MAX_FACES` faces
(:func:`~dmvsnet.mesh.preview.preview_mesh`), packed as the cloud is: positions quantised to 16 bits
over the mesh's bounding box, colours as bytes, the faces' vertex indices as 16-bit integers where
the vertices allow (else 32-bit), each base64. The demo's 108,000-face mesh takes 1.5 MB this way;
its glb, with float positions and normals, 2.8 MB.
"""
from __future__ import annotations

import numpy as np

from dmvsnet.mesh.preview import preview_mesh
from dmvsnet.mesh.surface import Mesh
from dmvsnet.report.inline import b64_array

MAX_FACES = 120_000  # (about 60,000 vertices: 16-bit indices, some 1.7 MB of base64)
GREY = 180  # vertex colour of a mesh without colours


def mesh_payload(mesh: Mesh, max_faces: int = MAX_FACES) -> dict:
    """The JSON the viewer script reads for ``mesh``: ``origin`` and ``step`` (3,) of the quantised
    ``vertices`` (V, 3) uint16, ``colors`` (V, 3) uint8, ``faces`` (F, 3) as ``index_bits`` 16 or 32,
    and the face counts shown and in the whole mesh."""
    shown = preview_mesh(mesh, max_faces)
    vertices = np.asarray(shown.vertices, np.float64)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    step = np.maximum(hi - lo, 1e-12) / 65535.0
    colors = shown.colors if shown.colors is not None else np.full((len(vertices), 3), GREY, np.uint8)
    bits = 16 if len(vertices) <= 65536 else 32
    return {"origin": lo.tolist(), "step": step.tolist(),
            "vertices": b64_array(np.round((vertices - lo) / step).astype("<u2")),
            "colors": b64_array(np.asarray(colors, np.uint8)), "index_bits": bits,
            "faces": b64_array(np.asarray(shown.faces).astype("<u2" if bits == 16 else "<u4")),
            "count": int(len(shown.faces)), "total": int(len(mesh.faces))}


__all__ = ["MAX_FACES", "mesh_payload"]
