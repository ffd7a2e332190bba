"""Writing and reading meshes: binary PLY (vertex colours as ``red green blue alpha``) and binary glTF
(``.glb``, vertex colours as ``COLOR_0``: browsers' glTF viewers and Blender open it), through trimesh.

Every file is encoded in memory, then written beside its target, and only when all are complete are
they renamed into place: a failure (a full disk) leaves no file half-written and replaces none.
"""
from __future__ import annotations

import contextlib
import json
import os
import struct
from pathlib import Path
from typing import Dict, Sequence

import numpy as np

from dmvsnet.errors import DMVSNetError, FormatError, PathLike
from dmvsnet.io.atomic import atomic_path, check_name_length

FORMATS = {".ply": "ply", ".glb": "glb"}


def check_outputs(outputs: Sequence[PathLike], source: PathLike) -> list:
    """The output paths, after refusing (one :class:`DMVSNetError`) an unknown suffix, a repeated path,
    the input itself, a folder, or a parent folder that is missing or not writable."""
    paths = [Path(p) for p in outputs]
    if not paths:
        raise DMVSNetError("no output: give --out MESH.ply and/or --out MESH.glb")
    seen = set()
    for path in paths:
        if path.suffix.lower() not in FORMATS:
            raise DMVSNetError(f"{path}: unknown mesh format {path.suffix or '(no suffix)'!r}; "
                               f"use {' or '.join(FORMATS)}")
        resolved = path.resolve()
        if resolved in seen:
            raise DMVSNetError(f"{path}: given twice as an output")
        seen.add(resolved)
        if resolved == Path(source).resolve():
            raise DMVSNetError(f"{path}: is the input cloud; write the mesh elsewhere")
        if path.is_dir():
            raise DMVSNetError(f"{path}: is a folder")
        parent = path.parent
        if not parent.is_dir():
            raise DMVSNetError(f"{parent}: no such folder for {path.name}")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise DMVSNetError(f"{parent}: not writable")
        check_name_length(path)
    return paths


def encode(fmt: str, vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray) -> bytes:
    """The bytes of a mesh file of format ``fmt`` ('ply' or 'glb'): ``vertices`` (V, 3), ``faces``
    (F, 3) int, ``colors`` (V, 3) uint8 or None."""
    import trimesh

    rgba = None if colors is None else np.c_[colors, np.full(len(colors), 255, np.uint8)]
    mesh = trimesh.Trimesh(np.asarray(vertices, np.float32), np.asarray(faces, np.int64),
                           vertex_colors=rgba, process=False)
    # glb: smooth vertex normals, or viewers shade every face flat; PLY readers compute their own
    return mesh.export(file_type=fmt, include_normals=True) if fmt == "glb" else mesh.export(file_type=fmt)


# A glTF primitive without a material gets the format's default: metallic, and drawn from the front
# only, so a trimmed surface vanishes where it is seen from behind. This one is matte, white (the
# vertex colours show as they are) and two-sided. The files keep no material (trimesh, for one, then
# drops the vertex colours on reading); ``dmvsnet view`` sends its glb with it (three.js keeps both).
MATTE = {"name": "matte", "doubleSided": True,
         "pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1], "metallicFactor": 0.0,
                                  "roughnessFactor": 1.0}}
_GLB_JSON = 0x4E4F534A  # the chunk types of binary glTF: "JSON" and "BIN\0"


def with_matte_material(glb: bytes) -> bytes:
    """``glb`` (binary glTF 2.0) with :data:`MATTE` as the material of every primitive that has none."""
    magic, version, _ = struct.unpack_from("<4sII", glb, 0)
    length, kind = struct.unpack_from("<II", glb, 12)
    if magic != b"glTF" or version != 2 or kind != _GLB_JSON:
        raise DMVSNetError("not a binary glTF 2.0 file")
    doc = json.loads(glb[20:20 + length])
    materials = doc.setdefault("materials", [])
    for mesh in doc.get("meshes", []):
        for primitive in mesh.get("primitives", []):
            if "material" not in primitive:
                if MATTE not in materials:
                    materials.append(MATTE)
                primitive["material"] = materials.index(MATTE)
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)  # chunks are 4-byte aligned, JSON padded with spaces
    rest = glb[20 + length:]
    chunk = struct.pack("<II", len(text), _GLB_JSON) + text
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunk) + len(rest)) + chunk + rest


def write_meshes(paths: Sequence[Path], vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray) -> None:
    """Encode the mesh once per format, write every one of ``paths`` to a temporary file beside it,
    then rename them all into place (none if any write failed)."""
    data: Dict[str, bytes] = {}
    for path in paths:
        fmt = FORMATS[path.suffix.lower()]
        if fmt not in data:
            data[fmt] = encode(fmt, vertices, faces, colors)
    with contextlib.ExitStack() as stack:
        for path in paths:
            stack.enter_context(atomic_path(path)).write_bytes(data[FORMATS[path.suffix.lower()]])


def read_mesh(path: PathLike):
    """A mesh file written here (or any PLY / glb trimesh reads) -> :class:`~dmvsnet.mesh.surface.Mesh`
    (vertices (V, 3) float64, faces (F, 3) int64, colours (V, 3) uint8 or None).

    Raises:
        FormatError: the file cannot be read as a mesh with faces.
    """
    import trimesh

    from dmvsnet.mesh.surface import Mesh

    try:
        mesh = trimesh.load(Path(path), process=False, force="mesh")
    except Exception as e:  # trimesh raises many kinds for a damaged file
        raise FormatError(path, f"not a readable mesh ({e})") from None
    if len(mesh.faces) == 0:
        raise FormatError(path, "the mesh has no faces")
    colors = None
    if mesh.visual.kind == "vertex":
        colors = np.asarray(mesh.visual.vertex_colors)[:, :3].astype(np.uint8)
    return Mesh(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64), colors)


__all__ = ["FORMATS", "MATTE", "check_outputs", "encode", "with_matte_material", "write_meshes", "read_mesh"]
