"""An interactive view of a fused cloud, its surface mesh and its cameras inside a self-contained HTML
page.

The page carries everything: a decimated cloud (positions quantised to 16 bits over its bounding box,
colours as bytes, both base64), optionally a preview of the mesh packed the same way
(:mod:`~dmvsnet.report.viewer_mesh`; a "surface / points" choice switches between them), the camera
frustums, three.js (npm's build, bundled by ``tools/viewer``) and the viewer script
(``cloud_viewer.js``). It opens offline from a file.
The first view is the first input camera; "up" is the cameras' mean up direction, so photos taken
upright come out upright whatever axes SfM chose (COLMAP's y points down).
"""
from __future__ import annotations

import html
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from dmvsnet.errors import DMVSNetError
from dmvsnet.io.cams import read_cam
from dmvsnet.io.images import image_size
from dmvsnet.mesh.surface import Mesh
from dmvsnet.report.inline import b64_array, inline_json, inline_script
from dmvsnet.report.viewer_mesh import MAX_FACES, mesh_payload


@dataclass(frozen=True)
class ViewerCamera:
    """One input camera: ``extrinsic`` world-to-camera (4, 4), ``intrinsic`` (3, 3), ``size`` (H, W)."""

    name: str
    extrinsic: np.ndarray
    intrinsic: np.ndarray
    size: Tuple[int, int]

    @property
    def centre(self) -> np.ndarray:
        """Camera centre in world coordinates, (3,)."""
        r, t = self.extrinsic[:3, :3].astype(np.float64), self.extrinsic[:3, 3].astype(np.float64)
        return -r.T @ t

    def axes(self) -> np.ndarray:
        """(3, 3) world directions of the camera's x (right), y (down) and z (forward) axes, as rows."""
        return self.extrinsic[:3, :3].astype(np.float64)


def scene_cameras(scene: Path, names: Optional[Dict[int, str]] = None) -> List[ViewerCamera]:
    """The cameras of an MVSNet scene folder (``cams/*_cam.txt`` with ``images/*.jpg``)."""
    scene = Path(scene)
    names = names or {}
    cams = []
    for path in sorted((scene / "cams").glob("*_cam.txt")):
        view = int(path.name.split("_")[0])
        cam = read_cam(path)
        image = scene / "images" / f"{view:08d}.jpg"
        size = image_size(image) if image.is_file() else (int(2 * cam.intrinsic[1, 2]),
                                                          int(2 * cam.intrinsic[0, 2]))
        cams.append(ViewerCamera(names.get(view, f"view {view}"), cam.extrinsic, cam.intrinsic, size))
    return cams


def cameras_up(cameras: Sequence[ViewerCamera]) -> Optional[np.ndarray]:
    """The cameras' mean "up" (minus their y axis) as a unit (3,) vector; None without cameras."""
    if not cameras:
        return None
    up = -np.mean([c.axes()[1] for c in cameras], axis=0)
    norm = np.linalg.norm(up)
    return up / norm if norm > 1e-9 else -cameras[0].axes()[1]


def decimate(points: np.ndarray, colors: np.ndarray, max_points: int) -> Tuple[np.ndarray, np.ndarray]:
    """At most ``max_points`` of (N, 3) ``points`` and their colours, a fixed random subset."""
    if len(points) <= max_points:
        return points, colors
    keep = np.sort(np.random.default_rng(0).choice(len(points), max_points, replace=False))
    return points[keep], colors[keep]


def _frustum_lines(cam: ViewerCamera, scale: float) -> np.ndarray:
    """(16, 3) segment end points of a camera's pyramid: apex to four corners, then the image rectangle."""
    h, w = cam.size
    corners = np.array([[0, 0, 1], [w, 0, 1], [w, h, 1], [0, h, 1]], np.float64)
    rays = corners @ np.linalg.inv(cam.intrinsic.astype(np.float64)).T  # camera frame, z = 1
    world = cam.centre + (rays * scale) @ cam.axes()
    apex = np.repeat(cam.centre[None], 4, axis=0)
    rim = np.stack([world, np.roll(world, -1, axis=0)], axis=1).reshape(-1, 3)
    return np.concatenate([np.stack([apex, world], axis=1).reshape(-1, 3), rim])


def viewer_payload(points: np.ndarray, colors: np.ndarray, cameras: Sequence[ViewerCamera],
                   max_points: int = 150_000, mesh: Optional[Mesh] = None,
                   max_faces: int = MAX_FACES) -> dict:
    """The JSON the viewer script reads: quantised cloud, frustums, camera poses and the up vector,
    and with ``mesh`` its preview (``"mesh"``, :func:`~dmvsnet.report.viewer_mesh.mesh_payload`)."""
    if len(points) == 0:
        raise DMVSNetError("the cloud is empty: nothing to show")
    pts, cols = decimate(np.asarray(points, np.float64), np.asarray(colors, np.uint8), max_points)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    step = np.maximum(hi - lo, 1e-12) / 65535.0
    quantised = np.round((pts - lo) / step).astype("<u2")
    centre = np.median(pts, axis=0)
    radius = float(np.percentile(np.linalg.norm(pts - centre, axis=1), 95)) + 1e-9
    views = []
    frusta = []
    for cam in cameras:
        forward = cam.axes()[2]
        depth = (pts - cam.centre) @ forward
        ahead = depth[depth > 0]
        target_depth = float(np.median(ahead)) if len(ahead) else radius
        frusta.append(_frustum_lines(cam, 0.15 * target_depth))
        h, w = cam.size
        views.append({"name": cam.name, "centre": cam.centre.tolist(),
                      "target": (cam.centre + target_depth * forward).tolist(),
                      "fov": float(np.degrees(2 * np.arctan(0.5 * h / float(cam.intrinsic[1, 1])))),
                      "aspect": w / h})
    up = cameras_up(cameras)
    up = up if up is not None else np.array([0.0, 0.0, 1.0])
    side = np.cross(up, [1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.cross(up, [0.0, 1.0, 0.0])
    eye = centre + 2.5 * radius * (up + side / np.linalg.norm(side))
    home = {"name": "overview", "centre": eye.tolist(),
            "target": centre.tolist(), "fov": 50.0, "aspect": 4 / 3}
    extent = radius + max([float(np.linalg.norm(c.centre - centre)) for c in cameras] + [0.0])
    return {
        "count": int(len(pts)), "total": int(len(points)),
        "origin": lo.tolist(), "step": step.tolist(), "points": b64_array(quantised),
        "colors": b64_array(cols),
        "frusta": b64_array(np.concatenate(frusta).astype("<f4")) if frusta else "",
        "cameras": views, "home": home, "up": up.tolist(),
        "centre": centre.tolist(), "radius": radius, "near": extent * 1e-4, "far": extent * 20.0,
        "mesh": None if mesh is None else mesh_payload(mesh, max_faces),
    }


@lru_cache(maxsize=None)
def _script(name: str) -> str:
    """The ``<script>`` element of one of the package's JavaScript files."""
    return inline_script(resources.files("dmvsnet.report").joinpath(name).read_text(encoding="utf-8"), name)


# the "surface / points" choice, shown only with a mesh (the surface first: what a newcomer came for)
_SHOW = ('<label>show <select class="viewer-show"><option value="mesh" selected>surface</option>'
         '<option value="points">points</option></select></label>')


def viewer_html(points: np.ndarray, colors: np.ndarray, cameras: Sequence[ViewerCamera],
                max_points: int = 150_000, mesh: Optional[Mesh] = None) -> str:
    """The HTML of one interactive viewer (canvas, controls, data and scripts), to embed in a page;
    with ``mesh`` it starts on the surface, and a choice switches to the points."""
    payload = inline_json(viewer_payload(points, colors, cameras, max_points, mesh))
    buttons = "".join(f'<button type="button" data-camera="{i}">{html.escape(c.name)}</button>'
                      for i, c in enumerate(cameras))
    what = "fused point cloud and surface" if mesh is not None else "fused point cloud"
    return (
        '<div class="dmvsnet-viewer">'
        f'<canvas aria-label="{what}, drag to turn, scroll to zoom"></canvas>'
        f'<div class="viewer-bar">{_SHOW if mesh is not None else ""}'
        '<label>point size <input type="range" min="1" max="8" value="2" '
        'class="viewer-size"></label><label><input type="checkbox" class="viewer-frusta" checked> '
        f'cameras</label><span class="viewer-cams">{buttons}</span></div>'
        '<p class="viewer-status note">Drag to turn, right-drag to move, scroll to zoom. '
        'The buttons jump to an input camera.</p>'
        f'<script type="application/json" class="viewer-data">{payload}</script>'
        f"{_script('vendor/three-bundle.min.js')}{_script('cloud_viewer.js')}</div>")


VIEWER_STYLE = """
.dmvsnet-viewer canvas{width:100%;box-sizing:border-box;display:block;background:#fafafa;
border:1px solid #ccc;touch-action:none}
.viewer-bar{display:flex;flex-wrap:wrap;gap:.6em;align-items:center;font-size:.9em;margin:.4em 0}
.viewer-bar button{font-size:.85em}
"""


__all__ = ["ViewerCamera", "scene_cameras", "cameras_up", "decimate", "viewer_payload", "viewer_html",
           "VIEWER_STYLE"]
