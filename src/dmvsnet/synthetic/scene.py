"""In-memory synthetic scenes: geometry, cameras, rendered views, cam files and view pairs.

Randomness is drawn from separate streams of the seed (geometry per scene, the camera rig per seed
(shared by all scenes, as DTU's rig is) or per scene, surface samples per scene), so a scene is the
same whichever other scenes are generated with it.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence, Tuple

import numpy as np

from dmvsnet.synthetic.cameras import Camera, make_rig
from dmvsnet.synthetic.scene_mesh import SceneGeometry, build_geometry
from dmvsnet.synthetic.options import SynthOptions
from dmvsnet.synthetic.render import ViewRender, render_view
from dmvsnet.synthetic.shapes import Part, load_mesh
from dmvsnet.synthetic.surface import SurfaceSamples, sample_scene_surface
from dmvsnet.synthetic.view_files import cam_file, depth_bounds, pair_scores, view_pairs
from dmvsnet.synthetic.visibility import inside_closed_parts, visibility_matrix, visible_in_any
from dmvsnet.io.cams import CamFile
from dmvsnet.io.pair import ViewPair

logger = logging.getLogger(__name__)

# Random streams of a seed.
_GEOMETRY, _RIG, _SAMPLES, _SURFACE = 0, 1, 2, 3
STL_STREAM = 4


def scene_rng(seed: int, stream: int, index: Optional[int] = None) -> np.random.Generator:
    """The random stream ``stream`` of ``seed`` (for scene ``index``, or shared when None)."""
    key = [int(seed), stream] + ([] if index is None else [int(index)])
    return np.random.default_rng(key)


def rig_for(options: SynthOptions, seed: int, index: Optional[int] = None) -> List[Camera]:
    """The camera rig of ``seed`` (shared by all scenes when ``index`` is None)."""
    return make_rig(options, scene_rng(seed, _RIG, index))


def evaluation_bounds(geometry: SceneGeometry, margin: float) -> np.ndarray:
    """(2, 3) box around the objects grown by ``margin`` (mm), reaching ``margin`` below the ground."""
    b = geometry.object_bounds.copy()
    b[0] -= margin
    b[1] += margin
    b[0, 2] = min(b[0, 2], -margin)
    return b


@dataclass
class SyntheticScene:
    """A rendered scene with exact ground truth.

    ``depths`` (V, H, W) float32 z-depth (0 = no surface); ``images`` (V, L, H, W, 3) float32 in [0, 1]
    for the light conditions ``lights`` (None when generated without keeping images); ``cams`` one
    :class:`CamFile` per view (K at image resolution, world-to-camera extrinsic, depth range);
    ``pairs`` the MVSNet view selection; ``scores`` (V, V) its scores; ``view_points`` (P, 3) and
    ``view_visibility`` (V, P) the surface points it was computed from; ``depth_bounds`` (V, 2) min/max
    visible depth per view.
    """

    options: SynthOptions
    seed: int
    scene_index: int
    geometry: SceneGeometry
    cameras: List[Camera]
    depths: np.ndarray
    lights: Tuple[int, ...]
    images: Optional[np.ndarray]
    cams: List[CamFile]
    pairs: List[ViewPair]
    scores: np.ndarray
    view_points: np.ndarray
    view_visibility: np.ndarray
    depth_bounds: np.ndarray

    @property
    def num_views(self) -> int:
        return len(self.cameras)

    @property
    def masks(self) -> np.ndarray:
        """(V, H, W) bool: pixels that see a surface (valid depth)."""
        return self.depths > 0

    @property
    def mesh(self):
        """The scene surface as a ``trimesh.Trimesh``."""
        return self.geometry.mesh

    @property
    def ground_plane(self) -> np.ndarray:
        """(4,) [a, b, c, d] of the ground plane (positive on the objects' side)."""
        return self.geometry.ground_plane

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) evaluation box: the objects grown by ``options.bb_margin``."""
        return evaluation_bounds(self.geometry, self.options.bb_margin)

    def sample_surface(self, spacing: float, visible_only: bool = True,
                       seed: Optional[int] = None) -> np.ndarray:
        """(N, 3) samples of the true surface inside :attr:`bounds`, one per ``spacing``^2 mm^2, keeping
        those some camera sees when ``visible_only``."""
        rng = scene_rng(self.seed if seed is None else seed, _SURFACE, self.scene_index)
        return self.surface_samples(spacing, rng, visible_only).points

    def surface_samples(self, spacing: float, rng: np.random.Generator,
                        visible_only: bool = True) -> SurfaceSamples:
        samples = sample_scene_surface(self.geometry, spacing, rng, self.bounds)
        if not visible_only:
            return samples
        # Ground inside objects is settled with one ray each instead of one per camera.
        ground = np.flatnonzero(samples.part == 0)
        todo = np.ones(len(samples), bool)
        todo[ground[inside_closed_parts(self.geometry, samples.points[ground])]] = False
        todo = np.flatnonzero(todo)
        seen = visible_in_any(self.geometry.caster, self.cameras, samples.points[todo], samples.normals[todo],
                              samples.oriented[todo], self.depths)
        return samples.subset(todo[seen])

    def render(self, view: int, lights: Sequence[int] = ()) -> ViewRender:
        """Render view ``view`` again (depth, and images for ``lights``)."""
        return render_view(self.geometry, self.cameras[view], lights)


def load_user_parts(options: SynthOptions) -> List[Part]:
    """The meshes named in ``options.meshes``, loaded (FormatError names a file that does not load)."""
    return [load_mesh(p) for p in options.meshes]


def scene_geometry(options: SynthOptions, seed: int, scene_index: int,
                   user_parts: Optional[Sequence[Part]] = None) -> SceneGeometry:
    """The geometry and materials of scene ``scene_index`` of ``seed``."""
    parts = load_user_parts(options) if user_parts is None else list(user_parts)
    return build_geometry(options, scene_rng(seed, _GEOMETRY, scene_index), parts)


def _view_point_spacing(geometry: SceneGeometry, bounds: np.ndarray, count: int) -> float:
    """Spacing giving about ``count`` samples over the objects and the ground inside ``bounds``."""
    tri = geometry.vertices[geometry.faces[geometry.face_part > 0]]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    area += float(np.prod(bounds[1, :2] - bounds[0, :2]))
    return float(np.sqrt(area / max(count, 1)))


def generate_scene(options: Optional[SynthOptions] = None, seed: int = 0, scene_index: int = 0,
                   cameras: Optional[Sequence[Camera]] = None, lights: Optional[Sequence[int]] = None,
                   keep_images: bool = True, on_view: Optional[Callable[[int, ViewRender], None]] = None,
                   user_parts: Optional[Sequence[Part]] = None, progress: Optional[Callable[[], None]] = None,
                   geometry: Optional[SceneGeometry] = None) -> SyntheticScene:
    """Build and render one scene.

    Args:
        options: generator options (default :meth:`SynthOptions.dtu`).
        seed, scene_index: the scene is a pure function of (options, seed, scene_index, cameras).
        cameras: the rig; default the rig shared by all scenes of ``seed``.
        lights: light conditions to render (default all ``options.num_lights``).
        keep_images: store the images in the result (V x L x H x W x 3 float32: for a full DTU scene with
            7 lights that is 2.2 GB; writers stream them through ``on_view`` instead).
        on_view: called with (view index, ViewRender) as each view is rendered.
        user_parts: preloaded user meshes (default: load ``options.meshes``).
        progress: called once per rendered view.
        geometry: the prebuilt :func:`scene_geometry` of (options, seed, scene_index), if at hand.
    """
    options = options or SynthOptions.dtu()
    options.check()
    lights = tuple(range(options.num_lights)) if lights is None else tuple(int(x) for x in lights)
    if geometry is None:
        geometry = scene_geometry(options, seed, scene_index, user_parts)
    cameras = list(rig_for(options, seed) if cameras is None else cameras)
    h, w = cameras[0].height, cameras[0].width
    depths = np.zeros((len(cameras), h, w), np.float32)
    images = np.zeros((len(cameras), len(lights), h, w, 3), np.float32) if keep_images and lights else None
    for v, camera in enumerate(cameras):
        view = render_view(geometry, camera, lights)
        depths[v] = view.depth
        if images is not None:
            images[v] = view.images
        if on_view is not None:
            on_view(v, view)
        if progress is not None:
            progress()
    bounds = np.array([depth_bounds(d) for d in depths])
    cams = [cam_file(c, lo, hi, options.num_depth, options.depth_margin)
            for c, (lo, hi) in zip(cameras, bounds)]

    box = evaluation_bounds(geometry, options.bb_margin)
    rng = scene_rng(seed, _SAMPLES, scene_index)
    spacing = _view_point_spacing(geometry, box, options.view_points)
    samples = sample_scene_surface(geometry, spacing, rng, box)
    visibility = visibility_matrix(geometry.caster, cameras, samples.points, samples.normals,
                                   samples.oriented, depths)
    scores = pair_scores(cameras, samples.points, visibility)
    return SyntheticScene(options, int(seed), int(scene_index), geometry, cameras, depths, lights, images,
                          cams, view_pairs(scores, options.num_src), scores, samples.points, visibility,
                          bounds)


__all__ = ["SyntheticScene", "generate_scene", "rig_for", "scene_rng", "evaluation_bounds", "load_user_parts",
           "scene_geometry", "STL_STREAM"]
