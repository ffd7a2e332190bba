"""``dmvsnet reconstruct``: photos or a video in; point cloud, surface mesh and report out (sfm ->
predict -> fuse -> mesh -> report)."""
from __future__ import annotations

import argparse

from dmvsnet.adaptation import AdaptOptions
from dmvsnet.cli.common import adapt_from_args, add_adapt_args, add_device_arg, resolve_device
from dmvsnet.cli.sfm import add_sfm_args
from dmvsnet.cli.argtypes import output_folder, positive_int

# FrameOptions' default, spelled out so that --help loads no OpenCV (a test compares them)
MAX_FRAMES = 40


def register(sub) -> None:
    p = sub.add_parser("reconstruct", help="photos -> SfM -> depth maps -> fused cloud -> HTML report")
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--images", help="folder of photos (all of one size)")
    source.add_argument("--video", metavar="CLIP",
                        help="a video (.mp4, .mov, ...: what OpenCV's FFmpeg reads): sharp frames far enough "
                             "apart are chosen, written to OUT/images named by time, and matched in order")
    p.add_argument("--max-frames", type=positive_int, default=MAX_FRAMES,
                   help=f"with --video: use at most this many frames (default {MAX_FRAMES})")
    p.add_argument("--out", type=output_folder, required=True,
                   help="output folder (scene/, depths/, report/; images/ with --video)")
    p.add_argument("--no-mesh", action="store_true",
                   help="stop at the fused cloud (by default its surface is meshed: report/scene_mesh.ply "
                        "and report/scene.glb, see docs/mesh.md)")
    p.add_argument("--checkpoint", help="weights (default: the shipped synthetic-trained weights)")
    p.add_argument("--max-h", type=int, help="depth map height limit (default 768: maps of up to 1024x768, "
                                             "measured best on photos in docs/photos.md); for portrait "
                                             "photos the two limits are turned")
    p.add_argument("--max-w", type=int, help="depth map width limit (default 1024)")
    p.add_argument("--num-views", type=int, default=5, help="views per prediction (default 5)")
    p.add_argument("--min-views", type=int, default=3,
                   help="consistent views a fused point needs (default 3: photo sets are smaller than DTU's "
                        "49 views, for which `fuse` defaults to 5)")
    add_sfm_args(p)
    p.add_argument("--overwrite", action="store_true", help="redo the scene's camera poses")
    # photos are what the shipped weights were not trained on: adapting to them is the default here
    # (docs/adaptation.md), while `predict` on benchmark scenes keeps it opt-in
    add_adapt_args(p, default_steps=AdaptOptions.photos().steps)
    add_device_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dmvsnet.cli.sfm import options_from_args
    from dmvsnet.fusion import FusionOptions
    from dmvsnet.inference import PredictOptions
    from dmvsnet.mesh import MeshOptions
    from dmvsnet.pipeline.reconstruct import ReconstructOptions, reconstruct
    from dmvsnet.sfm.video_frames import FrameOptions

    resolve_device(args)
    sizes = {k: getattr(args, k) for k in ("max_h", "max_w") if getattr(args, k)}  # else the preset's
    opts = ReconstructOptions(
        sfm=options_from_args(args),
        predict=PredictOptions.photos(num_views=args.num_views, device=args.device,
                                      adapt=adapt_from_args(args), **sizes),
        fusion=FusionOptions.photos(min_views=args.min_views, device=args.device),
        checkpoint=args.checkpoint,
        mesh=None if args.no_mesh else MeshOptions.from_points(threads=args.threads),
        frames=FrameOptions(max_frames=args.max_frames))
    res = reconstruct(args.images, args.out, opts, video=args.video)
    what = "frames" if args.video else "photos"
    print(f"{res.registered}/{res.photos} {what} registered, {res.points} points -> {res.ply}")
    if res.mesh_files is not None:
        print(f"mesh: {res.faces} faces -> {res.mesh_files.ply}, {res.mesh_files.glb}")
    print(f"report: {res.report}")
    return 0
