"""Structure from motion with COLMAP on the CPU: a folder of photos -> sparse model -> MVSNet scene.

SIFT features, matching (exhaustive for small sets, sequential for large ones or videos, spatial with
GPS priors), incremental mapping; the largest model is written as the scene by
:func:`dmvsnet.sfm.colmap_import.write_scene`, and kept as ``SCENE/sparse`` (COLMAP binary, the
original cameras) for inspection in COLMAP. COLMAP reads the photos as :mod:`dmvsnet.sfm.photo_prep`
writes them (upright, 8-bit, shrunk to ``--max-size``), so the model's cameras are those of the photos
as shown and at that size.
"""
from __future__ import annotations

import logging
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import pycolmap
from tqdm import tqdm

from dmvsnet.sfm.colmap_import import (ImportOptions, ImportResult, registered_images,
                                        rescale_to_median_depth, write_scene)
from dmvsnet.sfm.colmap_logging import colmap_logging
from dmvsnet.sfm.intrinsics import (DISTORTION_GAIN, MAX_OFFSET as PRINCIPAL_MAX_OFFSET, IntrinsicsFit,
                                    refine_intrinsics)
from dmvsnet.sfm.two_view import two_view_model
from dmvsnet.sfm.image_set import PhotoListing, common_size, exif_camera, scan_images, verify_images
from dmvsnet.sfm.photo_prep import prepare_photos
from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.io.image_names import check_image_names
from dmvsnet.pipeline.whole_out import whole_out_folder
from dmvsnet.sfm.scene_layout import SFM_SCENE

log = logging.getLogger(__name__)

MATCHERS = ("auto", "exhaustive", "sequential", "spatial")
MIN_PHOTOS = 2  # two photos take the two-view path (sfm/two_view.py): COLMAP's mapper cannot start from them
# the relaxed second attempt: COLMAP's initial pair needs a median triangulation angle of 16 degrees by
# default, which photos taken from nearby spots (a stereo pair, a few steps along a facade) never reach
RELAXED_INIT_ANGLE = 2.0
# and, when that still places too few, once more with this angle: photos a small step apart (a hand-held
# sweep, a turntable's few degrees) see their first pair under well under 2 degrees
CLOSE_INIT_ANGLE = 0.5
SPARSE_DIR = "sparse"
# SfM knows no units: scenes are scaled so views see their points at a median depth of 600, as on DTU
# (millimetres), so DTU-tuned settings (fusion, depth planes) apply to them unchanged.
SFM_MEDIAN_DEPTH = 600.0


@dataclass(frozen=True)
class SfmOptions:
    """How photos become a sparse model.

    Attributes:
        matcher: "exhaustive" (every pair), "sequential" (each photo with the next ``sequential_overlap``
            in name order: videos, walks), "spatial" (neighbours by EXIF GPS), or "auto": exhaustive up
            to ``exhaustive_max_images`` photos, sequential beyond.
        camera_model: COLMAP camera model estimated (SIMPLE_RADIAL suits most photos; the import
            undistorts to pinhole).
        shared_camera: one camera for all photos; None: shared when all photos have the same size and
            the same EXIF make, model and focal length.
        refine_principal_point: let bundle adjustment move the principal point from the image centre
            while mapping (COLMAP's default keeps it: refining it is ill-posed for most photo sets).
        principal_point_max_offset: otherwise, refine it once the model is built and keep it where
            it stays this close to the centre (a fraction of the image size); 0: keep it at the centre.
        distortion_min_gain: once the model is built, hold the radial distortion at zero where it
            lowers the reprojection error by less than this share (0: keep it always). Both checks:
            :mod:`.intrinsics`; models of two photos skip them.
        max_image_size: photos are shrunk to this longer side for feature extraction, and to the
            scene's ``import_options.max_size`` (``--max-size``) where that is smaller: features are
            not taken from pixels the scene does not keep.
        max_num_features: SIFT features per photo.
        init_min_tri_angle: median triangulation angle (degrees) the initial pair needs (COLMAP: 16).
        relax: when too few photos are placed, map once more with an initial-pair angle of
            :data:`RELAXED_INIT_ANGLE` and lower inlier counts, then with :data:`CLOSE_INIT_ANGLE`, before
            giving up.
        min_registered, min_registered_fraction: fewer registered photos than either is a failure.
        num_threads: CPU threads for COLMAP (-1: all).
        seed: COLMAP's random seed, for repeatable models.
        import_options: how the model is written as a scene (by default scaled to DTU-like units,
            see :data:`SFM_MEDIAN_DEPTH`; the written ``sparse/`` model is scaled the same way).
    """

    matcher: str = "auto"
    exhaustive_max_images: int = 50
    sequential_overlap: int = 10
    camera_model: str = "SIMPLE_RADIAL"
    shared_camera: Optional[bool] = None
    refine_principal_point: bool = False
    principal_point_max_offset: float = PRINCIPAL_MAX_OFFSET
    distortion_min_gain: float = DISTORTION_GAIN
    max_image_size: int = 3200
    max_num_features: int = 8192
    init_min_tri_angle: float = 16.0
    relax: bool = True
    min_registered: int = MIN_PHOTOS
    min_registered_fraction: float = 0.5
    num_threads: int = -1
    seed: int = 0
    import_options: ImportOptions = field(
        default_factory=lambda: ImportOptions(median_depth=SFM_MEDIAN_DEPTH))

    def __post_init__(self):
        self.check()

    def check(self) -> "SfmOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting and what it allows; return self."""
        def fail(message: str) -> None:
            raise DMVSNetError(f"sfm: {message}")

        if self.matcher not in MATCHERS:
            fail(f"unknown matcher {self.matcher!r}; choose from {', '.join(MATCHERS)}")
        check_camera_model(self.camera_model)
        if not 0 < self.init_min_tri_angle < 90:
            fail(f"init_min_tri_angle must be in (0, 90) degrees, got {self.init_min_tri_angle}")
        for name, low in (("exhaustive_max_images", 2), ("sequential_overlap", 1), ("max_image_size", 32),
                          ("max_num_features", 1), ("min_registered", 2)):
            if getattr(self, name) < low:
                fail(f"{name} must be at least {low}, got {getattr(self, name)}")
        if not 0 <= self.principal_point_max_offset < 0.5:
            fail(f"principal_point_max_offset must be in [0, 0.5), got {self.principal_point_max_offset}")
        if not 0 <= self.distortion_min_gain < 1:
            fail(f"distortion_min_gain must be in [0, 1), got {self.distortion_min_gain}")
        if not 0 < self.min_registered_fraction <= 1:
            fail(f"min_registered_fraction must be in (0, 1], got {self.min_registered_fraction}")
        if self.num_threads == 0 or self.num_threads < -1:
            fail(f"num_threads must be -1 (all cores) or at least 1, got {self.num_threads}")
        if not isinstance(self.import_options, ImportOptions):
            fail("import_options must be an ImportOptions")
        return self

    @classmethod
    def photos(cls) -> "SfmOptions":
        """Hand-held photos: radial distortion, matcher by count."""
        return cls()

    @classmethod
    def video(cls) -> "SfmOptions":
        """Frames of a video or a walk in name order: sequential matching."""
        return cls(matcher="sequential")

    @classmethod
    def synthetic(cls) -> "SfmOptions":
        """Rendered views: one distortion-free pinhole camera, its principal point refined (renderers
        need not put it at the image centre, and one camera seen by many points pins it down)."""
        return cls(camera_model="SIMPLE_PINHOLE", shared_camera=True, refine_principal_point=True)


# Preset name -> constructor, for the CLI's --preset choices.
SFM_PRESETS = {"photos": SfmOptions.photos, "video": SfmOptions.video, "synthetic": SfmOptions.synthetic}


@dataclass
class SfmResult:
    """What :func:`run_sfm` made.

    Attributes:
        scene: the scene folder (MVSNet layout plus ``sparse/``).
        photos: every photo found, sorted by name.
        unregistered: photos the model does not contain.
        matcher: the matcher that ran.
        num_points: sparse points of the model.
        mean_reprojection_error: pixels.
        scene_import: what the scene writer wrote (view ids follow ``scene_import.image_names``).
        skipped: ``(name, why)`` of the folder's files that are not photos read (other formats).
        intrinsics: what the check of the cameras' intrinsics kept (None for two photos).
        exif_focal: whether every camera started from a focal length in the photos' EXIF (else
            from COLMAP's guess, 1.2 times the longer side, which SfM then estimates).
    """

    scene: Path
    photos: List[str]
    unregistered: List[str]
    matcher: str
    num_points: int
    mean_reprojection_error: float
    scene_import: ImportResult
    skipped: List[Tuple[str, str]] = field(default_factory=list)
    intrinsics: Optional[IntrinsicsFit] = None
    exif_focal: bool = False

    def cameras_text(self) -> str:
        """A sentence for the report on how well the photos determine the cameras."""
        focal = ("focal length from the photos' EXIF, refined" if self.exif_focal else
                 "no focal length in the photos' EXIF: estimated from the photos alone (photos a small "
                 "step apart determine it least)")
        fit = f"; {self.intrinsics.describe()}" if self.intrinsics is not None else ""
        return f"Cameras: {focal}{fit}; mean reprojection error {self.mean_reprojection_error:.2f} px."

    @property
    def sparse_dir(self) -> Path:
        """The COLMAP model (binary, original cameras, scaled like the scene) kept in the scene."""
        return self.scene / SPARSE_DIR


def choose_matcher(options: SfmOptions, num_images: int) -> str:
    if options.matcher != "auto":
        return options.matcher
    return "exhaustive" if num_images <= options.exhaustive_max_images else "sequential"


def check_camera_model(name: str) -> None:
    """Refuse camera models COLMAP does not know or that have no pinhole equivalent."""
    models = [m for m in pycolmap.CameraModelId.__members__ if m != "INVALID"]
    if name not in models:
        raise DMVSNetError(f"unknown camera model {name!r}: choose one of {', '.join(models)}")
    if not pycolmap.Camera.create_from_model_name(1, name, 1.0, 2, 2).is_perspective():
        raise DMVSNetError(f"camera model {name} has no pinhole equivalent: choose a perspective model "
                           f"(SIMPLE_RADIAL, OPENCV, ...)")


def check_photos(images_dir: PathLike, options: SfmOptions) -> Tuple[PhotoListing, bool]:
    """Validate options and a photo folder before any work: ``(photos, shared_camera)``; the photos'
    sizes are those they are shown and read at (EXIF orientation applied, shrunk to ``--max-size``).

    Raises:
        DMVSNetError / FormatError: unknown matcher or camera model, a bad angle, no folder, no photos,
            a photo name that is not valid UTF-8, fewer than 3, an unreadable photo, photos of different
            shapes.
    """
    options.check()
    listing = scan_images(images_dir)
    names = listing.names
    check_image_names(names, images_dir)  # pycolmap and the scene's names file need text names
    choose_matcher(options, len(names))
    if len(names) < MIN_PHOTOS:
        raise DMVSNetError(f"{images_dir}: {len(names)} photo(s); structure from motion needs at least "
                           f"{MIN_PHOTOS} overlapping photos (10-50 work well, each part of the scene in "
                           f"3 or more)")
    sizes = verify_images(images_dir, names, options.import_options.max_size)
    common_size(sizes, names, options.import_options.aspect_tolerance)
    shared = options.shared_camera
    if shared is None:
        shared = len(set(sizes)) == 1 and len({exif_camera(Path(images_dir) / n) for n in names}) == 1
    return listing, shared


def _pycolmap_options(options: SfmOptions):
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = options.camera_model
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = options.num_threads
    extraction.max_image_size = min(options.max_image_size,
                                    options.import_options.max_size or options.max_image_size)
    extraction.sift.max_num_features = options.max_num_features
    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = options.num_threads
    mapping = pycolmap.IncrementalPipelineOptions()
    mapping.num_threads = options.num_threads
    mapping.random_seed = options.seed
    mapping.ba_refine_principal_point = options.refine_principal_point
    mapping.mapper.init_min_tri_angle = options.init_min_tri_angle
    mapping.min_model_size = min(mapping.min_model_size, options.min_registered)
    return reader, extraction, matching, mapping


def relaxed(mapping, angle: float = RELAXED_INIT_ANGLE):
    """``mapping`` options for nearby viewpoints: an initial-pair angle of at most ``angle`` degrees,
    fewer inliers needed."""
    mapping.mapper.init_min_tri_angle = min(mapping.mapper.init_min_tri_angle, angle)
    mapping.mapper.init_min_num_inliers = min(mapping.mapper.init_min_num_inliers, 50)
    mapping.mapper.abs_pose_min_num_inliers = min(mapping.mapper.abs_pose_min_num_inliers, 15)
    mapping.triangulation.min_angle = min(mapping.triangulation.min_angle, 0.5)
    mapping.mapper.filter_min_tri_angle = min(mapping.mapper.filter_min_tri_angle, 0.5)
    return mapping


def _match(database: Path, matcher: str, matching, options: SfmOptions) -> None:
    cpu = pycolmap.Device.cpu
    if matcher == "exhaustive":
        pycolmap.match_exhaustive(database, matching_options=matching, device=cpu)
    elif matcher == "sequential":
        pairing = pycolmap.SequentialPairingOptions()
        pairing.overlap = options.sequential_overlap
        pairing.loop_detection = False  # needs a vocabulary tree
        pycolmap.match_sequential(database, matching_options=matching, pairing_options=pairing, device=cpu)
    else:
        db = pycolmap.Database.open(database)
        try:
            located = db.num_pose_priors()
        finally:
            db.close()
        if located == 0:
            raise DMVSNetError("spatial matching needs the photos' positions (EXIF GPS), and these photos "
                               "have none: use the exhaustive or sequential matcher")
        pycolmap.match_spatial(database, matching_options=matching, device=cpu)


def sparse_reconstruction(images_dir: PathLike, names: Sequence[str], work: PathLike, shared_camera: bool,
                          options: SfmOptions) -> Tuple[Optional[pycolmap.Reconstruction], str]:
    """Features, matches and incremental mapping in ``work``; the largest model (None: no model)."""
    images_dir, work = Path(images_dir), Path(work)
    (work / "models").mkdir(parents=True, exist_ok=True)
    database = work / "database.db"
    matcher = choose_matcher(options, len(names))
    reader, extraction, matching, mapping = _pycolmap_options(options)
    mode = pycolmap.CameraMode.SINGLE if shared_camera else pycolmap.CameraMode.AUTO
    with colmap_logging(log):
        log.info("extracting SIFT features from %d photos (%s camera%s)", len(names), options.camera_model,
                 ", shared" if shared_camera else "s")
        pycolmap.extract_features(database, images_dir, image_names=list(names), camera_mode=mode,
                                  reader_options=reader, extraction_options=extraction,
                                  device=pycolmap.Device.cpu)
        log.info("matching features (%s)", matcher)
        _match(database, matcher, matching, options)
        if len(names) == 2:
            log.info("two photos: relative pose and triangulation")
            pair_mapping = relaxed(mapping) if options.relax else mapping
            return two_view_model(database, images_dir, work, pair_mapping), matcher
        log.info("incremental mapping")
        best = _map(database, images_dir, work / "models", mapping, len(names))
        need = max(options.min_registered, options.min_registered_fraction * len(names))
        for angle in (RELAXED_INIT_ANGLE, CLOSE_INIT_ANGLE) if options.relax else ():
            if (best is not None and best.num_reg_images() >= need) or angle >= options.init_min_tri_angle:
                continue
            log.info("%s of %d photos placed; mapping again for nearby viewpoints (initial-pair angle %g "
                     "degrees instead of %g)", 0 if best is None else best.num_reg_images(), len(names),
                     angle, options.init_min_tri_angle)
            shutil.rmtree(work / "models")
            (work / "models").mkdir()
            retry = _map(database, images_dir, work / "models", relaxed(mapping, angle), len(names))
            if retry is not None and (best is None or retry.num_reg_images() > best.num_reg_images()):
                best = retry
    return best, matcher


def _map(database: Path, images_dir: Path, models_dir: Path, mapping, count: int):
    with tqdm(total=count, desc="registering photos", unit="photo", disable=None) as bar:
        models = pycolmap.incremental_mapping(database, images_dir, models_dir, options=mapping,
                                              next_image_callback=lambda: bar.update(1))
    return max(models.values(), key=lambda r: r.num_reg_images(), default=None)


def _match_counts(database: Path, min_inliers: int = 15) -> Tuple[Dict[str, int], Dict[str, int]]:
    """Per photo name: SIFT features, and photos it has a verified match (>= ``min_inliers``) with."""
    db = pycolmap.Database.open(database)
    try:
        images = {im.image_id: im.name for im in db.read_all_images()}
        features = {name: db.num_keypoints_for_image(iid) for iid, name in images.items()}
        partners = dict.fromkeys(images.values(), 0)
        for pair_id, inliers in zip(*db.read_two_view_geometry_num_inliers()):
            if inliers >= min_inliers:
                for iid in pycolmap.pair_id_to_image_pair(pair_id):
                    partners[images[iid]] += 1
    finally:
        db.close()
    return features, partners


def registration_failure(names: Sequence[str], registered: Sequence[str], database: Path,
                         options: SfmOptions) -> Optional[str]:
    """The message for a failed reconstruction, or None when enough photos registered."""
    need = max(options.min_registered, options.min_registered_fraction * len(names))
    if len(registered) >= need:
        return None
    features, partners = _match_counts(database)
    failed = [n for n in names if n not in set(registered)]
    shown = ", ".join(f"{n} ({features.get(n, 0)} features, matched with {partners.get(n, 0)} photos)"
                      for n in failed[:10]) + (", ..." if len(failed) > 10 else "")
    unmatched = [n for n in failed if partners.get(n, 0) == 0]
    if unmatched and len(unmatched) == len(failed):
        cause = (f"too few matches: {len(unmatched)} of them share no verified features with any other "
                 f"photo. Take photos that overlap (neighbouring photos 10-20 degrees apart, each part of "
                 f"the scene in 3 or more), of surfaces with texture (not blank, shiny or transparent), "
                 f"without motion blur")
    else:
        angle = min(options.init_min_tri_angle, CLOSE_INIT_ANGLE) if options.relax \
            else options.init_min_tri_angle
        cause = (f"they match each other but too little parallax was found to place them (the first pair "
                 f"needs {angle:g} degrees of triangulation angle): move the camera sideways between photos "
                 f"rather than turning it on the spot, or lower --init-min-angle")
    return (f"only {len(registered)} of {len(names)} photos could be placed (need {math.ceil(need)}); not "
            f"placed: {shown}. Cause: {cause}")


def run_sfm(images_dir: PathLike, out_scene: PathLike, options: Optional[SfmOptions] = None) -> SfmResult:
    """Photos in ``images_dir`` -> MVSNet test scene at ``out_scene`` (complete or not at all).

    Raises:
        DMVSNetError / FormatError: see :func:`check_photos`; too few photos registered (names them,
            says what to do); an existing output without ``options.import_options.overwrite``, and
            with it one holding files that are not a scene's (:mod:`~dmvsnet.pipeline.whole_out`);
            an ``out_scene`` that is ``images_dir`` or a folder above it.
    """
    options = options or SfmOptions()
    images_dir = Path(images_dir)
    with whole_out_folder(out_scene, SFM_SCENE, options.import_options.overwrite,
                          inputs=[("--images", images_dir)]) as tmp:
        # (after the checks of --out: an --out holding the photos is refused before they are read)
        listing, shared = check_photos(images_dir, options)
        names = listing.names
        work = tmp / "_sfm"
        photos = prepare_photos(images_dir, names, work / "photos", options.import_options.max_size)
        rec, matcher = sparse_reconstruction(photos, names, work, shared, options)
        registered = ([im.name for im in registered_images(rec, options.import_options.min_view_points)]
                      if rec is not None else [])
        failure = registration_failure(names, registered, work / "database.db", options)
        if failure:
            raise DMVSNetError(f"{images_dir}: {failure}")
        unregistered = [n for n in names if n not in set(registered)]
        if unregistered:
            log.warning("%d photo(s) could not be placed and are left out: %s", len(unregistered),
                        ", ".join(unregistered))
        # (two views leave the intrinsics free to trade against their relative pose)
        intrinsics = None
        if len(registered) > 2:
            max_offset = 0.0 if options.refine_principal_point else options.principal_point_max_offset
            rec, intrinsics = refine_intrinsics(rec, max_offset, options.distortion_min_gain)
        log.info("model: %d photos, %d points, mean reprojection error %.2f px", len(registered),
                 rec.num_points3D(), rec.compute_mean_reprojection_error())
        imp = options.import_options
        scale = (rescale_to_median_depth(rec, imp.median_depth, imp.min_view_points)
                 if imp.median_depth else 1.0)
        (tmp / SPARSE_DIR).mkdir()
        rec.write(tmp / SPARSE_DIR)
        scene_import = write_scene(rec, photos, tmp, imp)
        shutil.rmtree(work)
    scene_import.scene, scene_import.world_scale = Path(out_scene), scale
    return SfmResult(scene=Path(out_scene), photos=names, unregistered=unregistered, matcher=matcher,
                     num_points=rec.num_points3D(),
                     mean_reprojection_error=rec.compute_mean_reprojection_error(),
                     scene_import=scene_import, skipped=list(listing.skipped), intrinsics=intrinsics,
                     exif_focal=all(cam.has_prior_focal_length for cam in rec.cameras.values()))


__all__ = ["SfmOptions", "SFM_PRESETS", "SfmResult", "MATCHERS", "MIN_PHOTOS", "RELAXED_INIT_ANGLE",
           "CLOSE_INIT_ANGLE", "relaxed",
           "choose_matcher", "check_camera_model", "check_photos", "sparse_reconstruction",
           "registration_failure", "run_sfm"]
