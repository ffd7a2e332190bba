"""``dmvsnet import-colmap``: a COLMAP sparse model and its images -> an MVSNet test scene."""
from __future__ import annotations

import argparse
import logging
from dmvsnet.cli.argtypes import output_folder

log = logging.getLogger(__name__)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "import-colmap", help="COLMAP sparse model + images -> MVSNet scene (images, cams, pair.txt)",
        description="Write a COLMAP sparse model (binary or text) as an MVSNet test scene: pinhole images "
                    "(undistorted when the cameras are not pinhole), cam files with per-view depth ranges "
                    "from the sparse points, and pair.txt by the MVSNet view-selection score. "
                    "'dmvsnet predict' and 'dmvsnet fuse' then run on the scene.")
    p.add_argument("--model", required=True, help="COLMAP sparse model folder (e.g. sparse/0)")
    p.add_argument("--images", required=True, help="the folder COLMAP read the images from")
    p.add_argument("--out", type=output_folder, required=True,
                   help="scene folder to write (must not exist unless --overwrite)")
    p.add_argument("--max-size", type=int, default=None,
                   help="shrink images so the longer side is at most this many pixels")
    p.add_argument("--num-depth", type=int, default=192, help="depth planes the depth interval is for")
    p.add_argument("--num-src", type=int, default=10, help="source views per view in pair.txt")
    p.add_argument("--median-depth", type=float, default=None,
                   help="scale the world so the views' median point depth is this (600: DTU-like "
                        "millimetres, for models in arbitrary units); default: keep the model's units")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a scene folder import-colmap or sfm wrote (any other folder is refused)")
    p.set_defaults(func=run)


def print_summary(result) -> None:
    """The scene's final table on stdout (shared with ``dmvsnet sfm``)."""
    h, w = result.size
    d = result.depth_ranges
    print(f"scene      {result.scene}")
    print(f"views      {len(result.image_names)} views at {w}x{h}"
          f"{' (undistorted)' if result.undistorted else ''}")
    print(f"points     {result.num_points} sparse points"
          f"{f' (world scaled by {result.world_scale:.4g})' if result.world_scale != 1.0 else ''}")
    print(f"depths     {d[:, 0].min():.4g} .. {(d[:, 0] + d[:, 1] * (result.num_depth - 1)).max():.4g}")


def run(args: argparse.Namespace) -> int:
    from dmvsnet.sfm.colmap_import import ImportOptions, import_colmap

    options = ImportOptions(num_depth=args.num_depth, num_src=args.num_src, max_size=args.max_size,
                            median_depth=args.median_depth, overwrite=args.overwrite)
    log.info("importing %s with images from %s", args.model, args.images)
    result = import_colmap(args.model, args.images, args.out, options)
    print_summary(result)
    return 0
