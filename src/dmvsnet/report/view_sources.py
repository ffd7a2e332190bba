"""What ``dmvsnet view`` shows, found from one path: a PLY, a predicted scene, or a run's output; with
the surface mesh ``demo`` and ``reconstruct`` write beside their cloud (``NAME_mesh.ply``)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.io.image_names import view_names
from dmvsnet.pipeline.mesh_step import MESH_SUFFIX, MeshFiles


@dataclass(frozen=True)
class ViewSources:
    """``ply``: the fused cloud; ``depth_scene``: a folder of ``dmvsnet predict`` output
    (``depth_est/``, ``confidence/``, ``cams/``, ``images/``); ``names``: view id -> the user's file
    name; ``mesh``: the cloud's surface mesh (PLY or glb)."""

    ply: Optional[Path] = None
    depth_scene: Optional[Path] = None
    names: Dict[int, str] = field(default_factory=dict)
    mesh: Optional[Path] = None

    def check(self) -> "ViewSources":
        if self.ply is None and self.depth_scene is None:
            raise DMVSNetError("nothing to show: give a PLY file, a predicted scene or a run's output folder")
        if self.ply is not None and not self.ply.is_file():
            raise DMVSNetError(f"{self.ply}: no such PLY file")
        if self.depth_scene is not None:
            missing = [d for d in ("depth_est", "cams") if not (self.depth_scene / d).is_dir()]
            if missing:
                raise DMVSNetError(f"{self.depth_scene}: not a predicted scene (no {', '.join(missing)}/)")
        return self


def mesh_beside(cloud: Optional[Path]) -> Optional[Path]:
    """The surface mesh written beside the cloud ``cloud`` (``NAME_mesh.ply``), if there is one."""
    if cloud is None:
        return None
    mesh = MeshFiles.for_cloud(cloud).ply
    return mesh if mesh.is_file() else None


def _is_depth_scene(path: Path) -> bool:
    return (path / "depth_est").is_dir() and (path / "cams").is_dir()


def _run_output(folder: Path) -> Optional[ViewSources]:
    """``dmvsnet reconstruct`` (report/scene.ply, depths/scene, scene/) or ``dmvsnet demo``
    (report/scan1.ply, depths/scan1) output."""
    plys: List[Path] = sorted(p for p in (folder / "report").glob("*.ply")
                              if not p.stem.endswith(MESH_SUFFIX)) if (folder / "report").is_dir() else []
    depths = folder / "depths"
    scenes = sorted(d for d in depths.iterdir() if _is_depth_scene(d)) if depths.is_dir() else []
    if not plys and not scenes:
        return None
    scene = next((d for d in scenes if plys and d.name == plys[0].stem), scenes[0] if scenes else None)
    names = view_names(folder / "scene") if (folder / "scene").is_dir() else {}
    cloud = plys[0] if plys else None
    return ViewSources(cloud, scene, names, mesh_beside(cloud))


def find_sources(path: PathLike, depths: Optional[PathLike] = None) -> ViewSources:
    """The cloud and cameras to show for ``path`` (a .ply, a predicted scene folder or a run's output
    folder), with ``depths`` (a predicted scene) adding cameras, photos and depth maps to a bare PLY."""
    p = Path(path)
    if not p.exists():
        raise DMVSNetError(f"{p}: no such file or folder")
    extra = Path(depths) if depths is not None else None
    if p.is_file():
        if p.suffix.lower() != ".ply":
            raise DMVSNetError(f"{p}: not a .ply file (give a PLY, a predicted scene or a run's output)")
        return ViewSources(p, extra, mesh=mesh_beside(p)).check()
    if _is_depth_scene(p):
        return ViewSources(None, p, view_names(p)).check()
    found = _run_output(p)
    if found is None:
        raise DMVSNetError(f"{p}: neither a predicted scene (depth_est/, cams/) nor the output of "
                           "`dmvsnet reconstruct` or `dmvsnet demo` (report/*.ply, depths/)")
    if extra is not None:
        found = ViewSources(found.ply, extra, found.names, found.mesh)
    return found.check()


__all__ = ["ViewSources", "find_sources"]
