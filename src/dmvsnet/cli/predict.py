"""``dmvsnet predict``: depth and confidence maps for scenes in the MVSNet test layout."""
from __future__ import annotations

import argparse
import logging

from dmvsnet.cli.common import adapt_from_args, add_adapt_args, add_device_arg, resolve_device
from dmvsnet.errors import DMVSNetError
from dmvsnet.model.options import SELECTIONS
from dmvsnet.inference import PREDICT_PRESETS, list_scenes, predict_scene
from dmvsnet.inference.options import PREDICT_BACKENDS
from dmvsnet.inference.precision import PRECISIONS
from dmvsnet.inference.runner import open_scene
from dmvsnet.inference.sharded import join_job, predict_sharded, under_torchrun
from dmvsnet.training.distributed import shutdown
from dmvsnet.inference.model import build_estimator
from dmvsnet.cli.argtypes import output_folder

logger = logging.getLogger(__name__)


def register(sub) -> None:
    p = sub.add_parser("predict", help="predict depth maps (MVSNet test layout in, released layout out)",
                       description="Predict depth and confidence maps. Writes OUT/SCENE/depth_est, "
                                   "confidence, cams and images; views already written are skipped "
                                   "(--overwrite to redo).")
    p.add_argument("--data", required=True, help="folder of scene folders (or one scene folder)")
    p.add_argument("--scenes", nargs="*", help="scene folder names (default: every scene in --data)")
    p.add_argument("--checkpoint", help="checkpoint (.ckpt/.pt), or with --backend onnxruntime an .onnx file "
                                        "from `dmvsnet export-onnx`; default: the weights shipped with "
                                        "dmvsnet (trained on synthetic scenes only)")
    p.add_argument("--backend", choices=PREDICT_BACKENDS, default="torch",
                   help="torch (default), or ONNX Runtime running an exported model (CPU; CUDA with "
                        "onnxruntime-gpu and --device cuda)")
    p.add_argument("--out", type=output_folder, required=True, help="output folder")
    p.add_argument("--preset", choices=sorted(PREDICT_PRESETS),
                   help="dtu: 5 views, 864x1152, 48/32/8 planes, inverse depth; tanks: 11 views, per-scene "
                        "size, 64/32/8 planes (default: dtu, with the depth sampling a checkpoint written by "
                        "`dmvsnet train` stores)")
    p.add_argument("--selection", choices=SELECTIONS, default="checkerboard",
                   help="final depth from the dual depths: the checkerboard (default) or the minimum "
                        "(paper Table 4)")
    p.add_argument("--num-views", type=int, help="reference + source views (preset: 5 dtu, 11 tanks)")
    p.add_argument("--max-h", type=int, help="maximum image height (preset)")
    p.add_argument("--max-w", type=int, help="maximum image width (preset)")
    p.add_argument("--overwrite", action="store_true", help="recompute views already written")
    p.add_argument("--precision", choices=PRECISIONS, default="fp32",
                   help="fp32 (default, exact); bf16: the convolutions in bfloat16 on CPUs with AMX, or "
                        "autocast on CUDA; fp16: autocast on CUDA. Reduced precision is faster and NOT exact")
    p.add_argument("--amp", action="store_true",
                   help="the older spelling of reduced precision: --precision fp16 on CUDA, bf16 on the "
                        "CPU (needs AMX)")
    p.add_argument("--no-fast", action="store_true", help="run the plain network (slower, same result)")
    add_adapt_args(p)
    add_device_arg(p)
    p.set_defaults(func=run)


def options_from_args(args):
    precision = args.precision
    if args.amp and precision == "fp32":
        precision = "fp16" if str(args.device).startswith("cuda") else "bf16"
    opts = PREDICT_PRESETS[args.preset or "dtu"](device=args.device, overwrite=args.overwrite,
                                                 precision=precision, fast=not args.no_fast,
                                                 adapt=adapt_from_args(args))
    opts = opts.with_(model=opts.model.with_(selection=args.selection))
    changes = {k: v for k, v in (("num_views", args.num_views), ("max_h", args.max_h), ("max_w", args.max_w))
               if v is not None}
    if changes:
        opts = opts.with_(per_scene_size=False, size_from_weights=False, **changes) \
            if {"max_h", "max_w"} & changes.keys() else opts.with_(**changes)
    return opts.check()


def onnx_model(args: argparse.Namespace, opts, device):
    """The exported model of ``--checkpoint`` and ``opts`` with its view count and digest."""
    from dmvsnet.inference.onnx_backend import OnnxRuntimeModel

    if not args.checkpoint or not str(args.checkpoint).endswith(".onnx"):
        raise DMVSNetError("--backend onnxruntime runs an .onnx file: give it as --checkpoint (write one "
                           "with `dmvsnet export-onnx --out model.onnx`)")
    model = OnnxRuntimeModel(args.checkpoint, str(device))
    return model, model.with_options(opts, args.num_views)


def run(args: argparse.Namespace) -> int:
    device = resolve_device(args)
    if args.backend == "onnxruntime" and (args.amp or args.precision != "fp32" or args.adapt):
        raise DMVSNetError("--precision, --amp and --adapt apply to the torch backend only (ONNX Runtime "
                           "runs the exported float32 model)")
    opts = options_from_args(args)
    env = join_job(args.device) if under_torchrun() else None  # (several processes: views split over them)
    try:
        return _predict(args, opts, device if env is None else env.device, env)
    finally:
        if env is not None:
            shutdown(env)


def _predict(args: argparse.Namespace, opts, device, env) -> int:
    onnx = onnx_model(args, opts, device) if args.backend == "onnxruntime" else None
    scenes = list_scenes(args.data, args.scenes)
    if onnx is not None:
        model, opts = onnx
    else:
        model, opts = build_estimator(args.checkpoint, opts, device, prefer_stored=args.preset is None)
    for scene in scenes:  # every scene's pair file, cams and images are checked before any is predicted
        open_scene(scene, opts)
    if env is not None:
        return _predict_sharded(args, model, opts, scenes, env)
    total_views, total_s = 0, 0.0
    for scene in scenes:
        r = predict_scene(model, scene, args.out, opts)
        total_views += r.predicted
        total_s += r.seconds
        _log_scene(r)
    print(f"predicted {total_views} views of {len(scenes)} scene(s) in {total_s:.1f} s -> {args.out}")
    return 0


def _log_scene(r) -> None:
    logger.info("%s: %d predicted, %d skipped, %.2f s/view at %dx%d", r.scene, r.predicted, r.skipped,
                r.seconds_per_view, r.size[1], r.size[0])


def _predict_sharded(args: argparse.Namespace, model, opts, scenes, env) -> int:
    r = predict_sharded(model, scenes, args.out, opts, env)
    if env.is_main:
        for scene in r.scenes:
            _log_scene(scene)
        logger.info("views predicted by rank: %s", ", ".join(f"{i}: {n}" for i, n in enumerate(r.per_rank)))
        print(f"predicted {sum(s.predicted for s in r.scenes)} views of {len(scenes)} scene(s) on "
              f"{env.world_size} ranks in {r.seconds:.1f} s -> {args.out}")
    return 0
