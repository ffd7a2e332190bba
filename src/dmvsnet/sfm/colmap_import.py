"""Import a COLMAP sparse model (binary or text) as an MVSNet test scene.

Writes::

    SCENE/images/00000000.jpg     pinhole images, one size for the whole scene
    SCENE/cams/00000000_cam.txt   world-to-camera extrinsic, intrinsic at that size, depth range
    SCENE/pair.txt                source views by the MVSNet view-selection score
    SCENE/image_names.json        the image name in the model of each view, a JSON list

Views are the model's registered images sorted by name, numbered from 0. Cameras other than
SIMPLE_PINHOLE/PINHOLE are undistorted to PINHOLE by COLMAP's undistorter first. Different image sizes
of one shape are resized to one size (see :mod:`dmvsnet.sfm.image_set`).

Pixel convention: COLMAP puts the centre of the top-left pixel at (0.5, 0.5), dmvsnet at (0, 0), so the
principal point moves by -0.5 on the way in.
"""
from __future__ import annotations

import logging
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import numpy as np
import pycolmap
from tqdm import tqdm

from dmvsnet.sfm.colmap_logging import colmap_logging
from dmvsnet.sfm.image_set import Size, common_size, plain_jpeg
from dmvsnet.options import Options
from dmvsnet.errors import DMVSNetError, FormatError, PathLike
from dmvsnet.geometry.view_selection import select_views, view_selection_scores
from dmvsnet.sfm.depth_ranges import range_points, view_depth_range
from dmvsnet.io.cams import CamFile, write_cam
from dmvsnet.io.image_names import check_image_names, write_image_names
from dmvsnet.io.images import image_size, read_image_uint8, resize_rgb8, write_image
from dmvsnet.io.pair import ViewPair, write_pair
from dmvsnet.pipeline.whole_out import whole_out_folder
from dmvsnet.sfm.scene_layout import IMPORTED_SCENE

log = logging.getLogger(__name__)

PINHOLE_MODELS = ("SIMPLE_PINHOLE", "PINHOLE")
_MODEL_FILES = ("cameras", "images", "points3D")
# Smallest record of each binary file (count header excluded): camera id, model, width, height;
# image id, quaternion, translation, camera id, empty name, point count; point id, xyz, rgb, error,
# track length.
_MIN_RECORD_BYTES = {"cameras": 4 + 4 + 8 + 8, "images": 4 + 32 + 24 + 4 + 1 + 8,
                     "points3D": 8 + 24 + 3 + 8 + 8}


@dataclass(frozen=True)
class ImportOptions(Options):
    """How a COLMAP model becomes a scene.

    Attributes:
        num_depth: depth planes the written interval is meant for
            (depth_max = depth_min + interval * (num_depth - 1)).
        num_src: source views per reference view in ``pair.txt``.
        max_size: shrink images so their longer side is at most this many pixels (None: keep).
        aspect_tolerance: relative aspect-ratio difference up to which images of different sizes are
            resized to one size; beyond it the import is refused.
        min_view_points: registered images observing fewer sparse points are left out (their pose
            rests on too little, and their depth range would be a guess).
        max_pair_elements: bound on views x points for the view-selection score; points are subsampled
            (fixed seed) beyond it to bound memory.
        jpeg_quality: quality of the images that have to be re-encoded (others are copied).
        median_depth: scale the world so the median depth of the sparse points the views observe is
            this (600 puts a scene in DTU-like millimetres); None keeps the model's units.
        overwrite: replace an existing output scene.
        num_threads: threads for COLMAP's undistorter (-1: all).
    """

    PREFIX = "import"

    num_depth: int = 192
    num_src: int = 10
    max_size: Optional[int] = None
    aspect_tolerance: float = 0.01
    min_view_points: int = 10
    max_pair_elements: int = 10_000_000
    jpeg_quality: int = 95
    median_depth: Optional[float] = None
    overwrite: bool = False
    num_threads: int = -1


    def check(self) -> "ImportOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting and what it allows; return self."""
        fail = self.fail
        for name, low in (("num_depth", 2), ("num_src", 1), ("min_view_points", 1), ("max_pair_elements", 1)):
            if getattr(self, name) < low:
                fail(f"{name} must be at least {low}, got {getattr(self, name)}")
        if self.max_size is not None and self.max_size < 32:
            fail(f"max_size must be at least 32 pixels (or None to keep the size), got {self.max_size}")
        if self.aspect_tolerance < 0:
            fail(f"aspect_tolerance must not be negative, got {self.aspect_tolerance}")
        if not 1 <= self.jpeg_quality <= 100:
            fail(f"jpeg_quality must be in 1..100, got {self.jpeg_quality}")
        if self.median_depth is not None and not self.median_depth > 0:
            fail(f"median_depth must be positive (None keeps the model's units), got {self.median_depth}")
        self.require_threads()
        return self

    @classmethod
    def full_resolution(cls) -> "ImportOptions":
        """Images at their own resolution, 192 planes, 10 source views (the MVSNet test setting)."""
        return cls()

    @classmethod
    def preview(cls) -> "ImportOptions":
        """Images shrunk to 640 pixels on the longer side: quick CPU runs."""
        return cls(max_size=640)


@dataclass
class ImportResult:
    """What an import wrote.

    Attributes:
        scene: the scene folder.
        image_names: name in the COLMAP model of each view, indexed by view id.
        size: ``(height, width)`` of every written image.
        depth_ranges: (V, 2) ``depth_min, depth_interval`` per view, the interval for ``num_depth``
            planes (depth_max = depth_min + interval * (num_depth - 1)).
        num_points: sparse points used.
        undistorted: whether COLMAP's undistorter ran.
        pairs: the view selection written to ``pair.txt``.
        world_scale: factor the model's world was scaled by (``options.median_depth``).
    """

    scene: Path
    image_names: List[str]
    size: Size
    depth_ranges: np.ndarray
    num_points: int
    undistorted: bool
    pairs: List[ViewPair]
    num_depth: int = 192
    world_scale: float = 1.0


def _check_binary_lengths(model_dir: Path) -> None:
    """Refuse truncated binary files up front: COLMAP would read on past their end for minutes."""
    for name, record in _MIN_RECORD_BYTES.items():
        path = model_dir / f"{name}.bin"
        if not path.is_file():
            continue
        size = path.stat().st_size
        with open(path, "rb") as f:
            header = f.read(8)
        count = int.from_bytes(header, "little") if len(header) == 8 else -1
        if count < 0 or 8 + count * record > size:
            raise FormatError(path, f"truncated: {size} bytes cannot hold the {max(count, 0)} records its "
                                    f"header announces (copy the model again)")


def read_model(model_dir: PathLike) -> pycolmap.Reconstruction:
    """Read a COLMAP sparse model folder (``cameras``, ``images``, ``points3D`` as .bin or .txt).

    Raises:
        DMVSNetError / FormatError: the folder is missing, is not a model, or does not parse.
    """
    model_dir = Path(model_dir)
    if not model_dir.is_dir():
        raise DMVSNetError(f"{model_dir}: no such folder (give COLMAP's sparse model folder, e.g. sparse/0)")
    if not any(all((model_dir / f"{n}{ext}").is_file() for n in _MODEL_FILES) for ext in (".bin", ".txt")):
        raise FormatError(model_dir, "not a COLMAP sparse model: expected cameras, images and points3D "
                                     "(.bin or .txt) in it (COLMAP writes them to sparse/0, sparse/1, ...)")
    _check_binary_lengths(model_dir)
    rec = pycolmap.Reconstruction()
    try:
        rec.read(model_dir)
    except Exception as e:  # pycolmap reports parse failures as ValueError/RuntimeError/MemoryError
        raise FormatError(model_dir, f"cannot read the COLMAP model: {e}") from None
    return rec


def registered_images(rec: pycolmap.Reconstruction, min_points: int = 0) -> List[pycolmap.Image]:
    """The model's images that have a pose and observe at least ``min_points`` sparse points, by name."""
    return sorted((im for im in rec.images.values() if im.has_pose and im.num_points3D >= min_points),
                  key=lambda im: im.name)


def _check_images(rec: pycolmap.Reconstruction, views: Sequence[pycolmap.Image], images_dir: Path) -> None:
    """Every view's image exists, reads, and has its camera's size."""
    if not images_dir.is_dir():
        raise DMVSNetError(f"{images_dir}: no such folder (give the folder COLMAP read the images from)")
    for im in views:
        cam = rec.cameras[im.camera_id]
        path = images_dir / im.name
        if not path.is_file():
            raise FormatError(path, f"image {im.name!r} of the model is missing: --images must be the folder "
                                    f"COLMAP read the images from")
        h, w = image_size(path)
        if (h, w) != (cam.height, cam.width):
            raise FormatError(path, f"is {w}x{h} but its camera in the model is {cam.width}x{cam.height}: "
                                    f"give the images COLMAP was run on")


def _choose_views(rec: pycolmap.Reconstruction, options: ImportOptions) -> List[pycolmap.Image]:
    """The registered images that observe enough points; refuses cameras with no pinhole equivalent."""
    views = registered_images(rec)
    for cam in {im.camera_id: rec.cameras[im.camera_id] for im in views}.values():
        if cam.model_name not in PINHOLE_MODELS and not cam.is_perspective():
            raise DMVSNetError(f"camera {cam.camera_id} is {cam.model_name}, which has no pinhole "
                               f"equivalent; reconstruct with a perspective model (e.g. OPENCV, RADIAL)")
    if rec.num_points3D() == 0:
        raise DMVSNetError("the model has no 3-D points, so depth ranges and view pairs cannot be "
                           "derived: triangulate points first (COLMAP point_triangulator)")
    weak = [im.name for im in views if im.num_points3D < options.min_view_points]
    if weak:
        log.warning("left out %d image(s) observing fewer than %d sparse points: %s", len(weak),
                    options.min_view_points, ", ".join(weak))
    views = [im for im in views if im.num_points3D >= options.min_view_points]
    if len(views) < 2:
        raise DMVSNetError(f"the model has {len(views)} registered image(s) observing "
                           f"{options.min_view_points} or more sparse points; a scene needs at least 2 "
                           f"(reconstruct with more overlapping photos)")
    return views


def _undistort(rec: pycolmap.Reconstruction, views: Sequence[pycolmap.Image], images_dir: Path, work: Path,
               options: ImportOptions) -> Tuple[pycolmap.Reconstruction, Path]:
    """Undistort to PINHOLE with COLMAP; returns the undistorted model and its image folder."""
    distorted = work / "distorted"
    distorted.mkdir(parents=True)
    rec.write(distorted)
    out = work / "undistorted"
    log.info("undistorting %d images to pinhole (COLMAP undistorter)", len(views))
    try:
        with colmap_logging(log):
            pycolmap.undistort_images(out, distorted, images_dir, image_names=[im.name for im in views],
                                      jpeg_quality=options.jpeg_quality, num_threads=options.num_threads)
        und = pycolmap.Reconstruction(out / "sparse")
    except Exception as e:
        raise DMVSNetError(f"COLMAP could not undistort the images in {images_dir}: {e}") from None
    return und, out / "images"


def colmap_intrinsic(camera: pycolmap.Camera, size: Size) -> np.ndarray:
    """(3, 3) float64 K of a pinhole COLMAP camera for images resized to ``size`` (h, w).

    Scales COLMAP's corner-origin coordinates by the resize, then moves the origin to the centre of
    the top-left pixel (-0.5), the dmvsnet convention.
    """
    sx, sy = size[1] / camera.width, size[0] / camera.height
    return np.array([[camera.focal_length_x * sx, 0.0, camera.principal_point_x * sx - 0.5],
                     [0.0, camera.focal_length_y * sy, camera.principal_point_y * sy - 0.5],
                     [0.0, 0.0, 1.0]])


def colmap_extrinsic(image: pycolmap.Image) -> np.ndarray:
    """(4, 4) float64 world-to-camera matrix from COLMAP's ``cam_from_world``."""
    E = np.eye(4)
    E[:3] = image.cam_from_world().matrix()
    return E


def sparse_visibility(rec: pycolmap.Reconstruction, views: Sequence[pycolmap.Image]
                      ) -> Tuple[np.ndarray, np.ndarray]:
    """``points (P, 3)`` float64 and ``visibility (V, P)`` bool from the points' tracks."""
    view_of = {im.image_id: v for v, im in enumerate(views)}
    points = np.zeros((rec.num_points3D(), 3))
    vis = np.zeros((len(views), rec.num_points3D()), dtype=bool)
    for k, point in enumerate(rec.points3D.values()):
        points[k] = point.xyz
        for el in point.track.elements:
            v = view_of.get(el.image_id)
            if v is not None:
                vis[v, k] = True
    return points, vis


def rescale_to_median_depth(rec: pycolmap.Reconstruction, median_depth: float, min_points: int = 0) -> float:
    """Scale ``rec``'s world in place (about the origin) so the median over views of each view's median
    observed point depth is ``median_depth``; returns the factor."""
    views = registered_images(rec, max(1, min_points))
    if not views:
        raise DMVSNetError("no registered image observes a sparse point: the model cannot be scaled")
    points, vis = sparse_visibility(rec, views)
    depth_row = [colmap_extrinsic(im)[2] for im in views]  # z = row . [x, 1]
    per_view = [np.median(points[vis[v]] @ row[:3] + row[3]) for v, row in enumerate(depth_row)]
    scale = float(median_depth / np.median(per_view))
    if not np.isfinite(scale) or scale <= 0:
        raise DMVSNetError(f"the model's points lie behind its cameras (median depth {np.median(per_view)})")
    rec.transform(pycolmap.Sim3d(scale, pycolmap.Rotation3d(), np.zeros(3)))
    return scale


def pair_views(points: np.ndarray, vis: np.ndarray, centers: np.ndarray, options: ImportOptions
               ) -> List[ViewPair]:
    """MVSNet view selection over the points seen by at least two views (subsampled to bound memory)."""
    keep = np.flatnonzero(vis.sum(axis=0) >= 2)
    limit = max(1000, options.max_pair_elements // max(1, vis.shape[0]))
    if keep.size > limit:
        keep = np.sort(np.random.default_rng(0).choice(keep, limit, replace=False))
    scores = view_selection_scores(points[keep], vis[:, keep], centers)
    return select_views(scores, num_src=options.num_src)


def _write_image(src: Path, dst: Path, size: Size, jpeg_quality: int) -> None:
    if plain_jpeg(src, size):
        shutil.copyfile(src, dst)  # already right: no second JPEG compression
        return
    # the stored pixels, which the model's cameras describe (COLMAP ignores EXIF orientation); SfM
    # hands this the photos already written upright (sfm/photo_prep.py)
    write_image(dst, resize_rgb8(read_image_uint8(src), size), jpeg_quality=jpeg_quality)


def write_scene(rec: pycolmap.Reconstruction, images_dir: PathLike, scene: PathLike,
                options: Optional[ImportOptions] = None) -> ImportResult:
    """Write the scene of ``rec`` into the existing empty folder ``scene`` (no atomicity of its own).

    Use :func:`import_colmap` for a complete-or-nothing output; this is the step a caller that builds
    more into the same temporary folder (the SfM pipeline) runs itself.
    """
    options = options or ImportOptions()
    images_dir, scene = Path(images_dir), Path(scene)
    views = _choose_views(rec, options)
    _check_images(rec, views, images_dir)
    names = [im.name for im in views]
    check_image_names(names, "the COLMAP model")  # before undistorting, not after
    work = scene / "_undistort"
    undistorted = any(rec.cameras[im.camera_id].model_name not in PINHOLE_MODELS for im in views)
    if undistorted:
        rec, images_dir = _undistort(rec, views, images_dir, work, options)
        views = registered_images(rec, options.min_view_points)
        if [im.name for im in views] != names:
            raise DMVSNetError("COLMAP's undistorter dropped images: " + ", ".join(
                sorted(set(names) - {im.name for im in views})))
    cameras = [rec.cameras[im.camera_id] for im in views]
    size = common_size([(c.height, c.width) for c in cameras], names, options.aspect_tolerance,
                       options.max_size)
    points, vis = sparse_visibility(rec, views)
    log.info("%d views at %dx%d, %d sparse points", len(views), size[1], size[0], len(points))

    cams = []
    for v, (im, camera) in enumerate(zip(views, cameras)):
        E, K = colmap_extrinsic(im), colmap_intrinsic(camera, size)
        dmin, dint = view_depth_range(points, range_points(vis, v), E, options.num_depth)
        cams.append(CamFile(extrinsic=E, intrinsic=K, depth_min=dmin, depth_interval=dint))
    centers = np.array([im.projection_center() for im in views])
    pairs = pair_views(points, vis, centers, options)
    lonely = [names[p.ref] for p in pairs if not p.srcs]
    if lonely:
        log.warning("no source views share points with: %s", ", ".join(lonely))

    (scene / "images").mkdir()
    (scene / "cams").mkdir()
    for v, im in enumerate(tqdm(views, desc="writing views", unit="view", disable=None)):
        _write_image(images_dir / im.name, scene / "images" / f"{v:08d}.jpg", size, options.jpeg_quality)
        write_cam(scene / "cams" / f"{v:08d}_cam.txt", cams[v])
    write_pair(scene / "pair.txt", pairs)
    write_image_names(scene, names)
    shutil.rmtree(work, ignore_errors=True)
    return ImportResult(scene=scene, image_names=names, size=size,
                        depth_ranges=np.array([[c.depth_min, c.depth_interval] for c in cams]),
                        num_points=len(points), undistorted=undistorted, pairs=pairs,
                        num_depth=options.num_depth)


def import_colmap(model_dir: PathLike, images_dir: PathLike, out_scene: PathLike,
                  options: Optional[ImportOptions] = None) -> ImportResult:
    """COLMAP sparse model + its images -> MVSNet test scene at ``out_scene``, complete or not at all.

    Raises:
        DMVSNetError / FormatError: unreadable model, missing or wrongly sized images, cameras without a
            pinhole equivalent, images of different shapes, fewer than 2 registered images, an
            existing output without ``options.overwrite`` (with it, one that is not a scene folder:
            :mod:`~dmvsnet.pipeline.whole_out`), an ``out_scene`` holding the images or the model.
    """
    options = options or ImportOptions()
    with whole_out_folder(out_scene, IMPORTED_SCENE, options.overwrite,
                          [("--images", images_dir), ("--model", model_dir)]) as tmp:
        rec = read_model(model_dir)
        scale = (rescale_to_median_depth(rec, options.median_depth, options.min_view_points)
                 if options.median_depth else 1.0)
        result = write_scene(rec, images_dir, tmp, options)
    result.scene, result.world_scale = Path(out_scene), scale
    return result


__all__ = ["ImportOptions", "ImportResult", "read_model", "registered_images", "colmap_intrinsic",
           "colmap_extrinsic", "sparse_visibility", "rescale_to_median_depth",
           "pair_views", "write_scene",
           "import_colmap", "PINHOLE_MODELS"]
