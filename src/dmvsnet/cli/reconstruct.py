"""``dmvsnet reconstruct``: photos in, point cloud and report out (sfm -> predict -> fuse -> report)."""
from __future__ import annotations

import argparse

from dmvsnet.adaptation import AdaptOptions
from dmvsnet.cli.common import adapt_from_args, add_adapt_args, add_device_arg, resolve_device
from dmvsnet.cli.sfm import add_sfm_args
from dmvsnet.cli.argtypes import output_folder


def register(sub) -> None:
    p = sub.add_parser("reconstruct", help="photos -> SfM -> depth maps -> fused cloud -> HTML report")
    p.add_argument("--images", required=True, help="folder of photos (all of one size)")
    p.add_argument("--out", type=output_folder, required=True,
                   help="output folder (scene/, depths/, report/)")
    p.add_argument("--checkpoint", help="weights (default: the shipped synthetic-trained weights)")
    p.add_argument("--max-h", type=int, help="inference image height limit (default 864, or less where the "
                                             "weights declare a smaller size they are meant for)")
    p.add_argument("--max-w", type=int, help="inference image width limit (default 1152, or as --max-h)")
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
    from dmvsnet.pipeline.reconstruct import ReconstructOptions, reconstruct

    resolve_device(args)
    sizes = {k: getattr(args, k) for k in ("max_h", "max_w") if getattr(args, k)}  # else the preset's
    if sizes:  # a size the user sets is kept, whatever the weights declare
        sizes["size_from_weights"] = False
    opts = ReconstructOptions(
        sfm=options_from_args(args),
        predict=PredictOptions.photos(num_views=args.num_views, device=args.device,
                                      adapt=adapt_from_args(args), **sizes),
        fusion=FusionOptions.photos(min_views=args.min_views, device=args.device),
        checkpoint=args.checkpoint)
    res = reconstruct(args.images, args.out, opts)
    print(f"{res.registered}/{res.photos} photos registered, {res.points} points -> {res.ply}")
    print(f"report: {res.report}")
    return 0
