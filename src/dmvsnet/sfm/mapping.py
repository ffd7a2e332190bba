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
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import pycolmap
from tqdm import tqdm

from dmvsnet.sfm.colmap_import import (ImportResult, registered_images,
                                        rescale_to_median_depth, write_scene)
from dmvsnet.sfm.colmap_logging import colmap_logging
from dmvsnet.sfm.flow_refinement import FlowRefinement, refine_with_flow
from dmvsnet.sfm.model_choice import MappingChoice, choose_model, initial_pairs
from dmvsnet.sfm.intrinsics import IntrinsicsFit, refine_intrinsics, without_distortion
# (the settings are re-exported: run_sfm takes them, and callers import both from here)
from dmvsnet.sfm.options import (CLOSE_INIT_ANGLE, MATCHERS, MIN_PHOTOS, RELAXED_INIT_ANGLE, SFM_PRESETS,
                                 SfmOptions, check_camera_model)
from dmvsnet.sfm.two_view import two_view_model
from dmvsnet.sfm.image_set import PhotoListing, common_size, exif_camera, scan_images, verify_images
from dmvsnet.sfm.photo_prep import prepare_photos
from dmvsnet.sfm.plausible import implausible
from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.io.image_names import check_image_names
from dmvsnet.pipeline.whole_out import whole_out_folder
from dmvsnet.sfm.scene_layout import SFM_SCENE

log = logging.getLogger(__name__)

SPARSE_DIR = "sparse"
# Two photos do not determine the focal length; a guessed one bends the depth (the motorcycle pair as
# two photos: 4.9 % within 2 % of the true depth, docs/photos.md)
TWO_PHOTOS_GUESS = ("no focal length in the photos' EXIF, and two photos cannot determine it: it is COLMAP's "
                    "guess (1.2 times the longer side), so depth may be stretched or bent; photos with EXIF "
                    "(as phones and cameras write it) or 3 or more photos fix it")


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
        flow: what the refinement on dense correspondences did (None: not run).
        exif_focal: whether every camera started from a focal length in the photos' EXIF (else
            from COLMAP's guess, 1.2 times the longer side, which SfM then estimates).
        mapping: which of several runs of the mapper gave the model (None: it ran once).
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
    flow: Optional[FlowRefinement] = None
    mapping: Optional[MappingChoice] = None

    def cameras_text(self) -> str:
        """A sentence for the report on how well the photos determine the cameras."""
        if len(self.photos) == 2:  # the two-view path keeps the prior focal length (sfm/two_view.py)
            focal = ("focal length from the photos' EXIF, kept as it is (two photos)" if self.exif_focal
                     else TWO_PHOTOS_GUESS)
        else:
            focal = ("focal length from the photos' EXIF, refined" if self.exif_focal else
                     "no focal length in the photos' EXIF: estimated from the photos alone (photos a small "
                     "step apart determine it least)")
        fit = f"; {self.mapping.describe()}" if self.mapping is not None else ""
        fit += f"; {self.intrinsics.describe()}" if self.intrinsics is not None else ""
        fit += f"; {self.flow.describe()}" if self.flow is not None else ""
        return f"Cameras: {focal}{fit}; mean reprojection error {self.mean_reprojection_error:.2f} px."

    @property
    def sparse_dir(self) -> Path:
        """The COLMAP model (binary, original cameras, scaled like the scene) kept in the scene."""
        return self.scene / SPARSE_DIR


def choose_matcher(options: SfmOptions, num_images: int) -> str:
    if options.matcher != "auto":
        return options.matcher
    return "exhaustive" if num_images <= options.exhaustive_max_images else "sequential"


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
                          options: SfmOptions
                          ) -> Tuple[Optional[pycolmap.Reconstruction], str, Optional[MappingChoice]]:
    """Features, matches and incremental mapping in ``work``: ``(model, matcher, choice)``, the model
    kept (the largest of a run; None: no model) and, where the mapper ran more than once, which run's
    model was kept and why (:mod:`~dmvsnet.sfm.model_choice`)."""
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
            return two_view_model(database, images_dir, work, pair_mapping), matcher, None
        log.info("incremental mapping")
        began = time.perf_counter()
        best = _map(database, images_dir, work / "models", mapping, len(names))
        last_angle: Optional[float] = None  # of the last relaxed attempt

        def placed(rec) -> int:  # (as run_sfm counts them: posed and seeing enough points)
            return 0 if rec is None else len(registered_images(rec, options.import_options.min_view_points))

        def rank(rec) -> Tuple[bool, int]:  # cameras a lens could have first, then photos placed
            return rec is not None and implausible(rec) is None, placed(rec)

        # each relaxed attempt runs while photos are left out or the cameras are implausible, and the
        # best ranked model is kept: photos a small step apart place a few with a 2-degree first pair
        # and all with 0.5 degrees
        for angle in (RELAXED_INIT_ANGLE, CLOSE_INIT_ANGLE) if options.relax else ():
            if rank(best) == (True, len(names)) or angle >= options.init_min_tri_angle:
                continue
            log.info("%d of %d photos placed%s; mapping again for nearby viewpoints (initial-pair angle %g "
                     "degrees instead of %g)", placed(best), len(names),
                     f", with {implausible(best)}" if best is not None and implausible(best) else "",
                     angle, options.init_min_tri_angle)
            retry = _map(database, images_dir, _fresh(work / "models"), relaxed(mapping, angle), len(names))
            last_angle = angle
            if rank(retry) > rank(best):
                best = retry

        first_seconds = time.perf_counter() - began
        runs = options.mapping_runs if len(names) <= options.runs_max_photos else 1
        starts = initial_pairs(database) if runs > 1 else []

        def again(run: int):  # the last attempt's settings (relaxed as far as needed), another start
            again_mapping = _pycolmap_options(options)[3]
            again_mapping.random_seed = options.seed + run
            # one model from the given start; a run that fails to grow can take many times a good one
            again_mapping.multiple_models = False
            again_mapping.init_num_trials = 10
            again_mapping.max_runtime_seconds = max(10, round(3 * first_seconds))
            if run <= len(starts):
                again_mapping.init_image_id1, again_mapping.init_image_id2 = starts[run - 1]
            if options.relax:  # (a pair chosen for its matches need not see 16 degrees)
                relaxed(again_mapping, last_angle or RELAXED_INIT_ANGLE)
            return _map(database, images_dir, _fresh(work / "models"), again_mapping, len(names))

        best, choice = choose_model(best, again, images_dir, runs)
    return best, matcher, choice


def _fresh(folder: Path) -> Path:
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    return folder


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
        rec, matcher, choice = sparse_reconstruction(photos, names, work, shared, options)
        registered = ([im.name for im in registered_images(rec, options.import_options.min_view_points)]
                      if rec is not None else [])
        failure = registration_failure(names, registered, work / "database.db", options)
        if failure:
            raise DMVSNetError(f"{images_dir}: {failure}")
        exif_focal = all(cam.has_prior_focal_length for cam in rec.cameras.values())
        wrong = implausible(rec)
        if wrong:  # (depth maps made with such cameras fail every check that follows)
            raise DMVSNetError(f"{images_dir}: SfM placed {len(registered)} of {len(names)} photos, but with "
                               f"{wrong}: the photos do not determine the cameras. Take them further apart "
                               f"(a step sideways of a tenth of the distance or more between neighbours)"
                               + ("" if exif_focal else ", or photos that carry their focal length in EXIF"))
        unregistered = [n for n in names if n not in set(registered)]
        if unregistered:
            log.warning("%d photo(s) could not be placed and are left out: %s", len(unregistered),
                        ", ".join(unregistered))
        # (two views leave the intrinsics free to trade against their relative pose)
        intrinsics = None
        if len(registered) > 2:
            max_offset = 0.0 if options.refine_principal_point else options.principal_point_max_offset
            rec, intrinsics = refine_intrinsics(rec, max_offset, options.distortion_min_gain)
        flow = None
        if len(registered) > 2 and options.flow_refinement:
            # a kept distortion is tried against none on the dense tracks (flow_refinement)
            gain = options.distortion_min_gain
            pinhole = (without_distortion(rec, intrinsics.principal_point)
                       if intrinsics is not None and intrinsics.distortion and gain > 0 else None)
            rec, flow = refine_with_flow(rec, photos, pinhole=pinhole, distortion_gain=gain)
            log.info("%s", flow.describe())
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
    if len(names) == 2 and not exif_focal:
        log.warning("%s", TWO_PHOTOS_GUESS[0].upper() + TWO_PHOTOS_GUESS[1:])
    return SfmResult(scene=Path(out_scene), photos=names, unregistered=unregistered, matcher=matcher,
                     num_points=rec.num_points3D(),
                     mean_reprojection_error=rec.compute_mean_reprojection_error(),
                     scene_import=scene_import, skipped=list(listing.skipped), intrinsics=intrinsics,
                     exif_focal=exif_focal, flow=flow,
                     mapping=choice)


__all__ = ["SfmOptions", "SFM_PRESETS", "SfmResult", "MATCHERS", "MIN_PHOTOS", "RELAXED_INIT_ANGLE",
           "CLOSE_INIT_ANGLE", "relaxed",
           "choose_matcher", "check_camera_model", "check_photos", "sparse_reconstruction",
           "registration_failure", "run_sfm"]
