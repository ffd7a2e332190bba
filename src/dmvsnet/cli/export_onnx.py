"""``dmvsnet export-onnx``: the network as an ONNX file with COLMAP's learned-MVS interface."""
from __future__ import annotations

import argparse
import logging
from pathlib import Path

from dmvsnet.errors import DMVSNetError
from dmvsnet.model.options import SELECTIONS

logger = logging.getLogger(__name__)


def register(sub) -> None:
    p = sub.add_parser("export-onnx", help="write the network as ONNX for COLMAP's learned-MVS estimator",
                       description="Export the network behind COLMAP's learned-MVS ONNX interface "
                                   "(images, source_from_reference_stage1..4, "
                                   "reference_inverse_intrinsics_stage1, depth_values -> depth, confidence; "
                                   "height and width dynamic). The file also runs with "
                                   "`dmvsnet predict --backend onnxruntime`. See docs/colmap.md.")
    p.add_argument("--checkpoint", help="weights (.ckpt/.pt); default: the weights shipped with dmvsnet "
                                        "(trained on synthetic scenes only)")
    p.add_argument("--num-views", type=int, default=5,
                   help="views per prediction, fixed in the file; COLMAP accepts 5 or 10 (default 5)")
    p.add_argument("--out", required=True, help="the .onnx file to write")
    p.add_argument("--selection", choices=SELECTIONS, default="checkerboard",
                   help="final depth from the dual depths (default: the checkerboard)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing file")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import torch

    from dmvsnet.export.onnx_export import export_onnx
    from dmvsnet.inference.model import build_model
    from dmvsnet.inference.onnx_backend import METADATA_KEY
    from dmvsnet.inference.options import PredictOptions
    from dmvsnet.model.checkpoint import read_checkpoint
    from dmvsnet.weights import checkpoint_or_shipped

    out = Path(args.out)
    if out.suffix != ".onnx":
        raise DMVSNetError(f"{out}: the output must be an .onnx file")
    if out.exists() and not args.overwrite:
        raise DMVSNetError(f"{out}: exists (--overwrite to replace it)")
    if args.num_views < 2:
        raise DMVSNetError(f"export-onnx: --num-views must be at least 2, got {args.num_views}")
    opts = PredictOptions(fast=False)
    opts = opts.with_(model=opts.model.with_(selection=args.selection))
    net, opts = build_model(args.checkpoint, opts, torch.device("cpu"), prefer_stored=True)
    ckpt = read_checkpoint(checkpoint_or_shipped(args.checkpoint))
    mo = opts.model
    meta = {METADATA_KEY: {"variant": mo.variant, "num_depth": mo.num_depth,
                           "inverse_depth": mo.inverse_depth,
                           "ndepths": list(mo.ndepths), "selection": mo.selection, "weights": opts.weights,
                           "training": ckpt.get("training", "not recorded in the checkpoint")}}
    export_onnx(net, args.num_views, out, meta)
    print(f"wrote {out} ({args.num_views} views)")
    return 0
