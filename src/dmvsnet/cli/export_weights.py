"""``dmvsnet export-weights``: a training checkpoint's weights (or the average of several of one run)
as a weights file for inference (:func:`dmvsnet.weights.export_weights`)."""
from __future__ import annotations

import argparse
import os

from dmvsnet.cli.argtypes import positive_int
from dmvsnet.errors import DMVSNetError


def register(subparsers) -> None:
    from dmvsnet.training.config import PRESETS

    e = subparsers.add_parser("export-weights", help="write a training checkpoint's weights for inference",
                              description="Keep the model weights (fp16 by default), options and variant "
                                          "of a training checkpoint; drop the optimizer state. Given "
                                          "several checkpoints of one run, write the average of their "
                                          "weights (stochastic weight averaging).")
    e.add_argument("checkpoint", nargs="+", help="training checkpoint(s) (e.g. RUN/last.ckpt)")
    e.add_argument("--out", required=True, help="weights file to write")
    e.add_argument("--fp32", action="store_true", help="keep float32 weights")
    e.add_argument("--training", help="JSON file describing how the weights were made (stored with them)")
    e.add_argument("--recompute-bn", metavar="DATA",
                   help="recompute the BatchNorm running statistics over training samples of this data "
                        "folder (weights unchanged); with batch 1 the stored ones follow the last samples")
    e.add_argument("--bn-samples", type=positive_int, default=200, help="samples for --recompute-bn")
    e.add_argument("--bn-seed", type=int, default=0, help="seed drawing those samples")
    e.add_argument("--bn-preset", choices=sorted(PRESETS),
                   help="training settings for --recompute-bn when the checkpoint stores none "
                        "(default: the last checkpoint's)")
    e.add_argument("--inference-size", type=positive_int, nargs=2, metavar=("H", "W"),
                   help="the largest images these weights are meant for: predict and reconstruct shrink "
                        "their default size to it (networks trained on small images lose accuracy on much "
                        "larger ones)")
    e.add_argument("--threads", type=positive_int, help="CPU threads (torch.set_num_threads)")
    e.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json

    from dmvsnet.errors import FormatError
    from dmvsnet.weights import export_weights

    training = {}
    if args.training:
        try:
            with open(args.training) as f:
                training = json.load(f)
        except (OSError, ValueError) as e:
            raise FormatError(args.training, f"not a readable JSON file: {e}") from None
    if args.threads:
        import torch
        torch.set_num_threads(args.threads)
    sources = args.checkpoint[0] if len(args.checkpoint) == 1 else args.checkpoint
    batchnorm = _batchnorm_recompute(args) if args.recompute_bn else None
    state = export_weights(sources, args.out, half=not args.fp32, training=training, batchnorm=batchnorm,
                           inference_size=args.inference_size)
    print(f"wrote {args.out}: variant {state['variant']}, {len(state['model'])} tensors, "
          f"{os.path.getsize(args.out) / 1e6:.1f} MB")
    return 0


def _batchnorm_recompute(args: argparse.Namespace):
    """The ``batchnorm`` step of :func:`~dmvsnet.weights.export_weights` for ``--recompute-bn``, with
    its settings and data checked before any work."""
    from dmvsnet.model.checkpoint import read_checkpoint
    from dmvsnet.training.batchnorm_stats import recompute_from_training_data
    from dmvsnet.training.config import PRESETS, TrainConfig
    from dmvsnet.training.datasets import build_dataset

    last = args.checkpoint[-1]
    stored = read_checkpoint(last).get("config")
    if isinstance(stored, dict):
        config = TrainConfig.from_dict(stored)
    elif args.bn_preset:
        config = PRESETS[args.bn_preset]()
    else:
        raise DMVSNetError(f"{last}: stores no training settings to read --recompute-bn's data with; "
                           "give --bn-preset")
    # built here, so that unreadable data fails before the checkpoints are averaged
    data = build_dataset(config.with_(data=args.recompute_bn, augment=False), "train")
    data_name = os.path.basename(os.path.normpath(args.recompute_bn))

    def recompute(model) -> str:
        used = recompute_from_training_data(model, data, args.bn_samples, args.bn_seed)
        return (f"running statistics recomputed over {used} training samples of {data_name} "
                f"(cumulative average, weights unchanged)")
    return recompute
