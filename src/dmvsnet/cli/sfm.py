"""``dmvsnet sfm``: photos -> COLMAP structure from motion (CPU) -> MVSNet test scene."""
from __future__ import annotations

import argparse
import dataclasses
import logging
from dmvsnet.cli.argtypes import output_folder, positive_int

log = logging.getLogger(__name__)

def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sfm", help="photos -> camera poses (COLMAP, CPU) -> MVSNet scene",
        description="Recover the cameras of a folder of photos with COLMAP (SIFT features, matching, "
                    "incremental mapping, all on the CPU) and write an MVSNet test scene (undistorted "
                    "images, cams, pair.txt, and the COLMAP model in sparse/) for 'dmvsnet predict'.")
    p.add_argument("--images", required=True, help="folder of photos (.jpg, .png, ...) of one scene")
    p.add_argument("--out", type=output_folder, required=True,
                   help="scene folder to write (must not exist unless --overwrite)")
    add_sfm_args(p)
    p.add_argument("--threads", type=int, default=-1, help="CPU threads for COLMAP (-1: all; default -1)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a scene folder sfm or import-colmap wrote (any other folder is refused)")
    p.set_defaults(func=run)


def add_sfm_args(p: argparse.ArgumentParser) -> None:
    """The SfM settings ``sfm`` and ``reconstruct`` share: preset, matching, camera model, sizes, and
    those that decide whether nearby photos get placed."""
    from dmvsnet.sfm.mapping import MATCHERS, SFM_PRESETS

    p.add_argument("--preset", choices=sorted(SFM_PRESETS), default="photos",
                   help="photos: hand-held photos; video: frames in name order (sequential matching); "
                        "synthetic: rendered distortion-free views (default photos)")
    p.add_argument("--matcher", choices=MATCHERS, default=None,
                   help="override the preset's matcher (auto: exhaustive up to 50 photos, else sequential)")
    p.add_argument("--camera-model", default=None,
                   help="COLMAP camera model, e.g. SIMPLE_RADIAL (default), OPENCV, SIMPLE_PINHOLE")
    p.add_argument("--shared-camera", choices=("auto", "yes", "no"), default=None,
                   help="one camera for all photos (auto: when sizes and EXIF camera agree)")
    p.add_argument("--max-size", type=positive_int, default=None,
                   help="shrink the photos (for SIFT features too) and the scene's images so the longer side "
                        "is at most this many pixels; large JPEGs are then decoded at a reduced size")
    p.add_argument("--max-features", type=positive_int, default=None,
                   help="SIFT features per photo (default 8192; fewer is faster, less complete)")
    p.add_argument("--init-min-angle", type=float, default=None, metavar="DEGREES",
                   help="triangulation angle the first photo pair needs (default 16, COLMAP's)")
    p.add_argument("--no-relax", action="store_true",
                   help="do not map again with 2- and 0.5-degree first-pair angles if few photos are placed")
    p.add_argument("--mapping-runs", type=positive_int, default=None, metavar="N",
                   help="map up to N times from different first pairs and keep the model that best "
                        "explains dense tracks of the photos, stopping once two runs agree (default 8, for "
                        "sets of up to 50 photos; 1: map once)")
    p.add_argument("--no-flow-refine", action="store_true",
                   help="keep COLMAP's cameras as built instead of refining them on correspondences tracked "
                        "by optical flow (photos a small step apart need the refinement most)")


def options_from_args(args: argparse.Namespace):
    """The preset with the command line's overrides applied."""
    from dmvsnet.sfm.mapping import SFM_PRESETS

    options = SFM_PRESETS[args.preset]()
    threads = args.threads or -1  # reconstruct shares --threads with torch (0: all cores)
    changes = {"num_threads": threads}
    if args.matcher is not None:
        changes["matcher"] = args.matcher
    if args.max_features is not None:
        changes["max_num_features"] = args.max_features
    if args.camera_model is not None:
        changes["camera_model"] = args.camera_model
    if getattr(args, "init_min_angle", None) is not None:
        changes["init_min_tri_angle"] = args.init_min_angle
    if getattr(args, "no_relax", False):
        changes["relax"] = False
    if getattr(args, "mapping_runs", None) is not None:
        changes["mapping_runs"] = args.mapping_runs
    if getattr(args, "no_flow_refine", False):
        changes["flow_refinement"] = False
    if args.shared_camera is not None:
        changes["shared_camera"] = {"auto": None, "yes": True, "no": False}[args.shared_camera]
    changes["import_options"] = dataclasses.replace(
        options.import_options, max_size=args.max_size, overwrite=args.overwrite, num_threads=threads)
    return dataclasses.replace(options, **changes)


def run(args: argparse.Namespace) -> int:
    from dmvsnet.cli.import_colmap import print_summary
    from dmvsnet.sfm.mapping import run_sfm

    result = run_sfm(args.images, args.out, options_from_args(args))
    print(f"photos     {len(result.photos) - len(result.unregistered)} of {len(result.photos)} placed "
          f"({result.matcher} matching, reprojection error {result.mean_reprojection_error:.2f} px)")
    if result.unregistered:
        print(f"left out   {', '.join(result.unregistered)}")
    print_summary(result.scene_import)
    return 0
