"""Settings of structure from motion (``dmvsnet sfm``, ``reconstruct``'s first step), with a check
that names the first bad setting, and their presets."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import pycolmap

from dmvsnet.options import Options
from dmvsnet.errors import DMVSNetError
from dmvsnet.sfm.colmap_import import ImportOptions
from dmvsnet.sfm.intrinsics import DISTORTION_GAIN, MAX_OFFSET as PRINCIPAL_MAX_OFFSET

MATCHERS = ("auto", "exhaustive", "sequential", "spatial")
MIN_PHOTOS = 2  # two photos take the two-view path (sfm/two_view.py): COLMAP's mapper cannot start from them
# the relaxed second attempt: COLMAP's initial pair needs a median triangulation angle of 16 degrees by
# default, which photos taken from nearby spots (a stereo pair, a few steps along a facade) never reach
RELAXED_INIT_ANGLE = 2.0
# and, when that still places too few, once more with this angle: photos a small step apart (a hand-held
# sweep, a turntable's few degrees) see their first pair under well under 2 degrees
CLOSE_INIT_ANGLE = 0.5
# SfM knows no units: scenes are scaled so views see their points at a median depth of 600, as on DTU
# (millimetres), so DTU-tuned settings (fusion, depth planes) apply to them unchanged.
SFM_MEDIAN_DEPTH = 600.0


@dataclass(frozen=True)
class SfmOptions(Options):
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
        flow_refinement: once the model is built, refine its cameras on correspondences tracked by optical
            flow (:mod:`dmvsnet.sfm.flow_refinement`; photos a small step apart need it most).
        init_min_tri_angle: median triangulation angle (degrees) the initial pair needs (COLMAP: 16).
        relax: while photos are left out, map again with an initial-pair angle of
            :data:`RELAXED_INIT_ANGLE` and lower inlier counts, then with :data:`CLOSE_INIT_ANGLE`, keeping
            the model that places the most.
        mapping_runs: the mapper runs up to this many times from different starts, each model scored on
            the same dense tracks and the best kept, stopping once two runs agree
            (:mod:`dmvsnet.sfm.model_choice`); 1: once.
        runs_max_photos: only photo sets of up to this many photos are mapped more than once (larger
            ones take longest to map, and place their photos further apart).
        min_registered, min_registered_fraction: fewer registered photos than either is a failure.
        num_threads: CPU threads for COLMAP (-1: all).
        seed: COLMAP's random seed, for repeatable models.
        import_options: how the model is written as a scene (by default scaled to DTU-like units,
            see :data:`SFM_MEDIAN_DEPTH`; the written ``sparse/`` model is scaled the same way).
    """

    PREFIX = "sfm"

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
    flow_refinement: bool = True
    init_min_tri_angle: float = 16.0
    relax: bool = True
    mapping_runs: int = 8
    runs_max_photos: int = 50
    min_registered: int = MIN_PHOTOS
    min_registered_fraction: float = 0.5
    num_threads: int = -1
    seed: int = 0
    import_options: ImportOptions = field(
        default_factory=lambda: ImportOptions(median_depth=SFM_MEDIAN_DEPTH))


    def check(self) -> "SfmOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting and what it allows; return self."""
        fail = self.fail
        if self.matcher not in MATCHERS:
            fail(f"unknown matcher {self.matcher!r}; choose from {', '.join(MATCHERS)}")
        check_camera_model(self.camera_model)
        if not 0 < self.init_min_tri_angle < 90:
            fail(f"init_min_tri_angle must be in (0, 90) degrees, got {self.init_min_tri_angle}")
        self.require_int("exhaustive_max_images", at_least=2,
                         why=" (up to it every pair of photos is matched, sequentially beyond)")
        for name, low in (("sequential_overlap", 1), ("max_image_size", 32), ("max_num_features", 1),
                          ("min_registered", 2), ("mapping_runs", 1), ("runs_max_photos", 3)):
            self.require_int(name, at_least=low)
        if not 0 <= self.principal_point_max_offset < 0.5:
            fail(f"principal_point_max_offset must be in [0, 0.5), got {self.principal_point_max_offset}")
        if not 0 <= self.distortion_min_gain < 1:
            fail(f"distortion_min_gain must be in [0, 1), got {self.distortion_min_gain}")
        if not 0 < self.min_registered_fraction <= 1:
            fail(f"min_registered_fraction must be in (0, 1], got {self.min_registered_fraction}")
        self.require_threads()
        self.require_type("import_options", ImportOptions)
        self.require_type("flow_refinement", bool)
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


def check_camera_model(name: str) -> None:
    """Refuse camera models COLMAP does not know or that have no pinhole equivalent."""
    models = [m for m in pycolmap.CameraModelId.__members__ if m != "INVALID"]
    if name not in models:
        raise DMVSNetError(f"unknown camera model {name!r}: choose one of {', '.join(models)}")
    if not pycolmap.Camera.create_from_model_name(1, name, 1.0, 2, 2).is_perspective():
        raise DMVSNetError(f"camera model {name} has no pinhole equivalent: choose a perspective model "
                           f"(SIMPLE_RADIAL, OPENCV, ...)")


__all__ = ["SfmOptions", "SFM_PRESETS", "MATCHERS", "MIN_PHOTOS", "RELAXED_INIT_ANGLE", "CLOSE_INIT_ANGLE",
           "SFM_MEDIAN_DEPTH", "check_camera_model"]
