"""``dmvsnet view``: a local web viewer (viser) of a fused cloud, its surface mesh, its cameras with their
photos, and the depth maps they predicted.

viser is the web viewer nerfstudio and gsplat use: a Python server and a three.js client in the
browser. Everything is centred on the cloud's median before it is sent, because viser stores positions
in float32 and SfM coordinates can sit far from the origin.

The server answers only the URL it prints, which carries a random token, and only pages of its own
origin (:mod:`dmvsnet.report.viewer_access`); it listens on a socket bound before the scene is read,
so an address that cannot be bound fails at once (:mod:`dmvsnet.report.viewer_server`).
"""
from __future__ import annotations

import logging
import socket
import threading
import time
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional

import numpy as np

from dmvsnet.errors import DMVSNetError
from dmvsnet.geometry.backproject import depth_to_world
from dmvsnet.io import read_pfm, read_ply
from dmvsnet.io.images import read_image_uint8
from dmvsnet.mesh.export import encode, read_mesh, with_matte_material
from dmvsnet.mesh.preview import preview_mesh
from dmvsnet.mesh.surface import Mesh
from dmvsnet.options import Options
from dmvsnet.report.cloud_viewer import ViewerCamera, cameras_up, decimate, scene_cameras
from dmvsnet.report.view_sources import ViewSources
from dmvsnet.report.viewer_access import ViewerAccess
from dmvsnet.report.viewer_server import listen, start_viser

logger = logging.getLogger(__name__)

# Camera updates within this long of a browser reaching an input camera's pose are its own echoes,
# not the user turning the view (they arrive out of order during the connection handshake).
SETTLE_SECONDS = 1.0
DEFAULT_PORT = 8080
SHOW = ("surface", "points", "both")  # what a run's viewer with a mesh shows


@dataclass(frozen=True)
class ViewOptions(Options):
    """``port``: that port exactly (0: one the system picks), or None: :data:`DEFAULT_PORT` or the
    next free one; ``max_points``: cloud points sent to the browser; ``max_faces``: mesh faces sent
    (a larger mesh is sent as a preview, :func:`~dmvsnet.mesh.preview.preview_mesh`);
    ``depth_points``: points per depth map; ``min_confidence``: depth-map pixels shown;
    ``thumbnail``: longest side of the photos in the frustums."""

    host: str = "127.0.0.1"
    port: Optional[int] = None
    max_points: int = 1_000_000
    max_faces: int = 1_000_000
    depth_points: int = 200_000
    min_confidence: float = 0.3
    thumbnail: int = 256

    def check(self) -> "ViewOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting; return self."""
        if self.port is not None and not 0 <= self.port <= 65535:
            self.fail(f"port must be in 0..65535, got {self.port}")
        for name in ("max_points", "max_faces", "depth_points", "thumbnail"):
            self.require_int(name, at_least=1)
        self.require_in_range("min_confidence", 0, 1)
        return self


def _quaternion(rotation: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a (3, 3) rotation matrix."""
    m = rotation
    w = np.sqrt(max(0.0, 1.0 + m[0, 0] + m[1, 1] + m[2, 2])) / 2
    x = np.sqrt(max(0.0, 1.0 + m[0, 0] - m[1, 1] - m[2, 2])) / 2
    y = np.sqrt(max(0.0, 1.0 - m[0, 0] + m[1, 1] - m[2, 2])) / 2
    z = np.sqrt(max(0.0, 1.0 - m[0, 0] - m[1, 1] + m[2, 2])) / 2
    x = np.copysign(x, m[2, 1] - m[1, 2])
    y = np.copysign(y, m[0, 2] - m[2, 0])
    z = np.copysign(z, m[1, 0] - m[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def _thumbnail(image: np.ndarray, longest: int) -> np.ndarray:
    step = max(1, int(np.ceil(max(image.shape[:2]) / longest)))
    return np.ascontiguousarray(image[::step, ::step])


@dataclass
class ViewerContent:
    """What the viewer shows, read from disk once: cloud (centred), cameras, photos, depth maps, and
    the surface mesh (centred like the cloud; ``total_faces``: of the mesh on disk) or None."""

    centre: np.ndarray
    points: np.ndarray
    colors: np.ndarray
    total_points: int
    cameras: List[ViewerCamera]
    photos: Dict[int, np.ndarray]
    depth_clouds: Dict[int, np.ndarray]
    depth_colors: Dict[int, np.ndarray]
    view_ids: List[int]
    mesh: Optional[Mesh] = None
    total_faces: int = 0


def load_content(sources: ViewSources, options: ViewOptions) -> ViewerContent:
    """Read the cloud, cameras, photos and depth maps of ``sources``."""
    cameras: List[ViewerCamera] = []
    ids: List[int] = []
    photos: Dict[int, np.ndarray] = {}
    depth_clouds: Dict[int, np.ndarray] = {}
    depth_colors: Dict[int, np.ndarray] = {}
    scene = sources.depth_scene
    if scene is not None:
        cameras = scene_cameras(scene, sources.names)
        ids = sorted(int(p.name.split("_")[0]) for p in (scene / "cams").glob("*_cam.txt"))
        for v, cam in zip(ids, cameras):
            image_path = scene / "images" / f"{v:08d}.jpg"
            photo = read_image_uint8(image_path) if image_path.is_file() else None
            if photo is not None:
                photos[v] = _thumbnail(photo, options.thumbnail)
            depth_path = scene / "depth_est" / f"{v:08d}.pfm"
            if not depth_path.is_file():
                continue
            depth = read_pfm(depth_path)
            conf_path = scene / "confidence" / f"{v:08d}.pfm"
            mask = read_pfm(conf_path) > options.min_confidence if conf_path.is_file() else None
            stride = max(1, int(np.ceil(np.sqrt(depth.size / options.depth_points))))
            depth_clouds[v] = depth_to_world(depth, cam.intrinsic, cam.extrinsic, mask, stride)
            if photo is not None and photo.shape[:2] == depth.shape:
                keep = depth[::stride, ::stride] > 0
                if mask is not None:
                    keep &= mask[::stride, ::stride]
                depth_colors[v] = photo[::stride, ::stride][keep]
    if sources.ply is not None:
        cloud = read_ply(sources.ply)
        total = len(cloud)
        points, colors = decimate(cloud.points.astype(np.float64), cloud.colors, options.max_points)
    else:  # a predicted scene without a fused cloud: show its depth maps together
        points = np.concatenate(list(depth_clouds.values())) if depth_clouds else np.zeros((0, 3))
        colors = np.full((len(points), 3), 160, np.uint8)
        total = len(points)
    if len(points) == 0:
        raise DMVSNetError(f"{sources.ply or sources.depth_scene}: nothing to show (no points)")
    centre = np.median(points, axis=0)
    mesh, faces = None, 0
    if sources.mesh is not None:
        whole = read_mesh(sources.mesh)
        shown = preview_mesh(whole, options.max_faces)
        mesh, faces = Mesh(shown.vertices - centre, shown.faces, shown.colors), len(whole.faces)
    return ViewerContent(centre, points - centre, colors, total, cameras, photos,
                         {v: p - centre for v, p in depth_clouds.items()}, depth_colors, ids, mesh, faces)


class LiveViewer:
    """A viser server showing :class:`ViewerContent`; every new browser tab starts at the first camera."""

    def __init__(self, content: ViewerContent, options: ViewOptions, sock: Optional[socket.socket] = None):
        """``sock``: a socket from :func:`listen_for` to serve on (default: one bound here)."""
        self.content, self.options = content, options
        self.current, self.arrived = -1, 0.0  # input camera being looked through; when it was reached
        self.show_frusta = None  # the "cameras" checkbox, made in _gui
        sock = sock if sock is not None else listen_for(options)
        self.access = ViewerAccess(options.host, sock.getsockname()[1])
        self.server = start_viser(sock, self.access)
        c = content
        radius = float(np.percentile(np.linalg.norm(c.points, axis=1), 95)) + 1e-9
        self.point_size = radius / 400
        self.up = cameras_up(c.cameras)
        if self.up is not None:
            self.server.scene.set_up_direction(tuple(self.up))
        self.cloud = self.server.scene.add_point_cloud("/cloud", c.points.astype(np.float32), c.colors,
                                                       point_size=self.point_size, precision="float32",
                                                       visible=c.mesh is None)
        self.surface = None
        if c.mesh is not None:  # (as binary glTF: viser draws its vertex colours and smooth normals)
            glb = with_matte_material(encode("glb", c.mesh.vertices, c.mesh.faces, c.mesh.colors))
            self.surface = self.server.scene.add_glb("/surface", glb)
        self.frusta = []
        self.depths = {}
        self.poses = []
        for i, (v, cam) in enumerate(zip(c.view_ids or range(len(c.cameras)), c.cameras)):
            centre = cam.centre - c.centre
            forward = cam.axes()[2]
            ahead = (c.points - centre) @ forward
            distance = float(np.median(ahead[ahead > 0])) if (ahead > 0).any() else radius
            h, w = cam.size
            fov = float(2 * np.arctan(0.5 * h / float(cam.intrinsic[1, 1])))
            frustum = self.server.scene.add_camera_frustum(
                f"/cameras/{i}", fov=fov, aspect=w / h, scale=0.06 * distance, image=c.photos.get(v),
                wxyz=_quaternion(cam.axes().T), position=tuple(centre), color=(214, 39, 40))
            frustum.on_click(lambda event, i=i: self.go_to(event.client, i))
            self.frusta.append(frustum)
            self.poses.append((centre, centre + distance * forward, fov))
            if v in c.depth_clouds:
                colors = c.depth_colors.get(v, np.full((len(c.depth_clouds[v]), 3), 200, np.uint8))
                self.depths[cam.name] = self.server.scene.add_point_cloud(
                    f"/depth/{i}", c.depth_clouds[v].astype(np.float32), colors, point_size=self.point_size,
                    precision="float32", visible=False)
        if self.poses:  # a point covers about one pixel of an input photo at its median depth
            footprints = [np.linalg.norm(t - p) / float(cam.intrinsic[0, 0])
                          for (p, t, _), cam in zip(self.poses, c.cameras)]
            self._set_base_point_size(float(np.median(footprints)))
        self._gui()
        # Every browser starts at the first camera, so the frusta start hidden: set here, before any
        # client connects (a change made while a client's scene is being sent to it can be lost).
        self.current, self.arrived = (0 if self.poses else -1), 0.0
        self._update_frusta()
        self.server.on_client_connect(self._connected)

    def _gui(self) -> None:
        gui = self.server.gui
        c = self.content
        faces = "" if c.mesh is None else f"**{len(c.mesh.faces):,}** of {c.total_faces:,} faces, "
        gui.add_markdown(f"**{len(c.points):,}** of {c.total_points:,} points, {faces}"
                         f"{len(c.cameras)} cameras")
        size = gui.add_slider("point size", min=0.25, max=8.0, step=0.25, initial_value=1.0)
        size.on_update(lambda _: self._set_point_size(size.value))
        show = gui.add_checkbox("cameras", initial_value=True)
        self.show_frusta = show
        show.on_update(lambda _: self._update_frusta())
        if self.surface is None:
            cloud = gui.add_checkbox("fused cloud", initial_value=True)
            cloud.on_update(lambda _: setattr(self.cloud, "visible", cloud.value))
        else:  # the surface first, the points a choice away
            self.shown = gui.add_dropdown("show", options=list(SHOW), initial_value=SHOW[0])
            self.shown.on_update(lambda _: self.show(self.shown.value))
        if self.depths:
            pick = gui.add_dropdown("depth map", options=["none"] + list(self.depths), initial_value="none")
            pick.on_update(lambda _: [setattr(h, "visible", name == pick.value)
                                      for name, h in self.depths.items()])
        if self.poses:
            names = [c.name for c in self.content.cameras]
            jump = gui.add_dropdown("go to camera", options=names, initial_value=names[0])
            jump.on_update(lambda event: self.go_to(event.client, names.index(jump.value)))

    def show(self, what: str) -> None:
        """Show the surface, the points or both (one of :data:`SHOW`)."""
        self.surface.visible = what in ("surface", "both")
        self.cloud.visible = what in ("points", "both")

    def _set_base_point_size(self, size: float) -> None:
        self.point_size = size
        self._set_point_size(1.0)

    def _set_point_size(self, factor: float) -> None:
        self.cloud.point_size = self.point_size * factor
        for h in self.depths.values():
            h.point_size = self.point_size * factor

    def _connected(self, client) -> None:
        client.camera.on_update(self._camera_moved)
        if self.poses:
            self.go_to(client, 0)

    def go_to(self, client, index: int) -> None:
        """Put a browser's camera at input camera ``index``, looking at the cloud along its axis."""
        if client is None:
            return
        position, target, fov = self.poses[index]
        self.current, self.arrived = index, 0.0
        self._update_frusta()
        with client.atomic():
            client.camera.fov = fov
            if self.up is not None:
                client.camera.up_direction = tuple(self.up)
            client.camera.position = tuple(position)
            client.camera.look_at = tuple(target)

    def _update_frusta(self) -> None:
        """While a browser looks through an input camera every frustum is hidden: the neighbours'
        photos would cover the view (in a forward-facing set they all face the same way)."""
        shown = self.show_frusta is None or self.show_frusta.value
        for f in self.frusta:
            f.visible = shown and self.current < 0

    def _camera_moved(self, camera) -> None:
        """Show the frusta again once the browser's camera has left the input camera's pose."""
        if self.current < 0:
            return
        position, target, _ = self.poses[self.current]
        offset = np.linalg.norm(np.asarray(camera.position) - position)
        away = offset > 0.01 * np.linalg.norm(target - position)
        now = time.monotonic()
        if not away:
            # updates the browser sent before, or just after, it took the pose do not count
            self.arrived = self.arrived or now
        elif self.arrived and now - self.arrived > SETTLE_SECONDS:
            self.current = -1
            self._update_frusta()

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        """The address to open, with the token the server asks for."""
        return self.access.url

    def stop(self) -> None:
        self.server.stop()


def listen_for(options: ViewOptions) -> socket.socket:
    """The socket ``options`` ask for (:class:`DMVSNetError` "cannot listen on ..." if it cannot be bound)."""
    if options.port is None:
        return listen(options.host, DEFAULT_PORT, next_free=True)
    return listen(options.host, options.port)


def serve(sources: ViewSources, options: ViewOptions, stop: Optional[threading.Event] = None,
          announce: Optional[Callable[[str], None]] = None) -> None:
    """Serve until ``stop`` is set (or Ctrl-C). ``announce`` gets the URL to open once the server
    answers (default: a log line); without the token in it a browser gets 403, so the CLI prints it."""
    sock = listen_for(options)  # before reading the scene, which can take a while: fail at once
    try:
        viewer = LiveViewer(load_content(sources, options), options, sock)
    except BaseException:
        sock.close()
        raise
    (announce or (lambda url: logger.info("viewer at %s (Ctrl-C to stop)", url)))(viewer.url)
    if options.host in ("0.0.0.0", "::", ""):
        logger.info("listening on all addresses: from another machine, put this machine's address in "
                    "that URL")
    try:
        (stop or threading.Event()).wait()
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()


__all__ = ["ViewOptions", "ViewerContent", "load_content", "LiveViewer", "listen_for", "serve",
           "DEFAULT_PORT"]
