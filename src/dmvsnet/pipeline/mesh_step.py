"""The mesh stage of ``demo`` and ``reconstruct``: the fused cloud's surface, written as PLY beside the
cloud and as binary glTF, redone only when it is stale.

A stamp beside the cloud (``.NAME_mesh.json``, hidden: the report folder is the user's to browse)
holds the cloud's SHA-256 and the mesh settings the files were made from. A rerun whose fusion wrote
the same cloud (fusion is deterministic: the same depth maps give the same bytes) with the same
settings, finding both files, reads the mesh back instead of solving it again; anything else is
meshed anew. The stamp is written after the files, so a run killed between them meshes again.
"""
from __future__ import annotations

import dataclasses
import hashlib
import html
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional

from dmvsnet.errors import DMVSNetError

from dmvsnet.io.atomic import atomic_open
from dmvsnet.io.ply import PointCloud
from dmvsnet.mesh import Mesh, MeshOptions, mesh_cloud
from dmvsnet.mesh.export import read_mesh, write_meshes

logger = logging.getLogger(__name__)

_HASH_CHUNK = 1 << 22
MESH_SUFFIX = "_mesh"  # NAME_mesh.ply: the surface of the cloud NAME.ply


@dataclass(frozen=True)
class MeshFiles:
    """Where the mesh of the cloud ``cloud`` goes: ``ply`` and ``glb`` beside it, and the ``stamp`` of
    what they were made from."""

    cloud: Path
    ply: Path
    glb: Path
    stamp: Path

    @classmethod
    def for_cloud(cls, cloud: Path) -> "MeshFiles":
        """Beside ``report/NAME.ply``: ``report/NAME_mesh.ply``, ``report/NAME.glb`` and the stamp."""
        cloud = Path(cloud)
        return cls(cloud, cloud.with_name(f"{cloud.stem}{MESH_SUFFIX}.ply"), cloud.with_suffix(".glb"),
                   cloud.with_name(f".{cloud.stem}{MESH_SUFFIX}.json"))

    def all(self) -> List[Path]:
        """The files the stage writes."""
        return [self.ply, self.glb, self.stamp]


@dataclass
class MeshStep:
    """The stage's result: the ``mesh``, its ``files``, ``seconds`` spent (reading it back when
    ``reused``) and the mesh's own ``stats`` (the solve's, kept in the stamp for a reused one)."""

    mesh: Mesh
    files: MeshFiles
    seconds: float
    reused: bool
    stats: Dict[str, float]

    def describe(self) -> str:
        """A sentence for the report: size, time, files."""
        mb = {p: p.stat().st_size / 1e6 for p in (self.files.ply, self.files.glb)}
        made = (f"made in {self.stats.get('seconds', self.seconds):.1f} s by an earlier run from the same "
                "cloud and settings (reused)" if self.reused else f"made in {self.seconds:.1f} s")
        return (f"{len(self.mesh.faces):,} faces, {len(self.mesh.vertices):,} vertices (screened Poisson "
                f"of the fused cloud at octree depth {self.stats.get('depth', '?')}, trimmed where no "
                f"point supports it), {made}. Files: {self.files.ply.name} ({mb[self.files.ply]:.1f} MB) "
                f"and {self.files.glb.name} ({mb[self.files.glb]:.1f} MB, binary glTF: browsers and "
                "Blender open it).")


def file_links(paths) -> str:
    """HTML links to files beside the report, by name: ``<a href="a.ply">a.ply</a>, ...``."""
    return ", ".join(f'<a href="{html.escape(p.name)}">{html.escape(p.name)}</a>' for p in paths)


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(_HASH_CHUNK), b""):
            digest.update(block)
    return digest.hexdigest()


def _settings(options: MeshOptions) -> Dict:
    """What decides the mesh (the thread count does not)."""
    settings = dataclasses.asdict(options)
    settings.pop("threads")
    return settings


def _stamped(files: MeshFiles) -> Dict:
    try:
        data = json.loads(files.stamp.read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def mesh_stage(cloud: PointCloud, files: MeshFiles, options: MeshOptions) -> MeshStep:
    """Mesh ``cloud`` (the one written at ``files.cloud``) into ``files``, or read back the files an
    earlier run made from the same cloud and settings."""
    t = time.perf_counter()
    key = {"cloud_sha256": file_sha256(files.cloud), "options": _settings(options)}
    stamp = _stamped(files)
    if all(stamp.get(k) == v for k, v in key.items()) and files.ply.is_file() and files.glb.is_file():
        try:
            mesh = read_mesh(files.ply)
        except Exception as e:  # a damaged file is made again, not reported
            logger.info("%s: not readable (%s): meshing again", files.ply, e)
        else:
            logger.info("mesh: reusing %s (same cloud and settings)", files.ply)
            return MeshStep(mesh, files, time.perf_counter() - t, True, stamp.get("stats", {}))
    mesh = mesh_cloud(cloud, options, files.cloud)
    write_meshes([files.ply, files.glb], mesh.vertices, mesh.faces, mesh.colors)
    seconds = time.perf_counter() - t
    stats = {**mesh.stats, "seconds": seconds}  # (its depth: the one solved at, chosen or given)
    with atomic_open(files.stamp, "w") as f:
        json.dump({**key, "stats": stats}, f, indent=1)
    return MeshStep(mesh, files, seconds, False, stats)


def mesh_or_none(cloud: PointCloud, files: MeshFiles, options: Optional[MeshOptions],
                 seconds: Dict[str, float], step: str) -> Optional[MeshStep]:
    """:func:`mesh_stage` as a run's ``step`` (e.g. "4/5", for the log), its time in ``seconds["mesh"]``;
    None without ``options`` (no mesh asked for) and, with a warning, where the cloud cannot be
    meshed: the cloud and the report are the run's result, and a few points from a poor photo set
    should not cost them."""
    if options is None:
        return None
    t = time.perf_counter()
    logger.info("%s surface mesh", step)
    try:
        return mesh_stage(cloud, files, options)
    except DMVSNetError as e:
        logger.warning("no surface mesh: %s", e)
        return None
    finally:
        seconds["mesh"] = time.perf_counter() - t


__all__ = ["MESH_SUFFIX", "MeshFiles", "MeshStep", "file_links", "file_sha256", "mesh_stage", "mesh_or_none"]
