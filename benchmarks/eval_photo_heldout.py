"""Depth accuracy on held-out photographic synthetic scenes (paper Table 3 style), per checkpoint.

    python benchmarks/eval_photo_heldout.py --checkpoint A.pt [B.pt ...] [--scenes 20 --seed 999]
        [--views 5] [--size 128 160] [--threads 2] [--data DIR] [--infer-scale 0.5] [--adapt STEPS]

Renders ``--scenes`` scenes of ``dmvsnet synth --preset photo`` with a seed no training set uses (or
reads ``--data``), rescales each sample to a median depth of 600 (as training and the SfM import do),
predicts every reference view with up to ``--views`` views, and reports per checkpoint: mean absolute
depth error, the shares within 0.5 % and 2 % of the true depth, and the saddle-cell and one-sided
ratios of the error (the cell geometry the paper is about).

For dual-depth variants it also reports why the cells look as they do: the share of pixels whose true
depth lies inside the pixel's dual-depth interval of the last pass (``covered``; the checkerboard
selection makes saddle cells only where it does), and the median ratio of that interval's width to
the selected depth's absolute error (``int/err``). ``no depth``: the share of pixels with a
non-finite depth (a miss in the shares, left out of the mean error).

``--infer-scale S`` predicts from the images resized by S (as ``predict`` resizes them) and
compares the depth, resized back to the data's grid (bilinear), with the truth there: which inference
size gives a network its best full-size depth. The cell ratios of a resized map describe the
resizing more than the network.

``--adapt STEPS`` first fine-tunes a copy of the network on each scene's own views, without their
depth (:mod:`dmvsnet.adaptation`, as ``predict --adapt`` does), then predicts that scene.
"""
from __future__ import annotations

import argparse
import copy
import logging
import tempfile
from pathlib import Path

import cv2
import numpy as np
import torch

from dmvsnet.adaptation import AdaptOptions, adapt_to_views
from dmvsnet.data.blendedmvs import BlendedMVSDataset
from dmvsnet.data.mvs_folder import ViewSample
from dmvsnet.data.preprocess import resize_view
from dmvsnet.synthetic.photo.dataset import write_photo_dataset
from dmvsnet.synthetic.photo.options import PhotoOptions
from dmvsnet.evaluation.depth_metrics import DepthStats, depth_stats
from dmvsnet.model.dual_depth import branch_interval
from dmvsnet.inference import PredictOptions
from dmvsnet.inference.model import build_model
from dmvsnet.model.inference_rewrite import prepare_for_inference

THRESHOLDS = (0.005, 0.02)  # shares within 0.5 % and 2 % of the true depth


def pixel_interval(stage) -> "tuple | None":
    """(lo, hi) ``(H, W)`` of each pixel's dual depths in the last pass, from the branch the final
    depth takes, or None for single-depth networks."""
    pair = stage.dual_refined if stage.dual_refined is not None else stage.dual
    if pair.shape[1] < 2:
        return None
    lo, hi = branch_interval(pair) if pair.shape[1] == 4 else (pair.min(1)[0], pair.max(1)[0])
    return lo[0].numpy(), hi[0].numpy()


def rescaled_inputs(sample: dict, scale: float) -> dict:
    """The network inputs of ``sample`` at ``scale`` times its size, made as ``predict`` makes them
    (:func:`~dmvsnet.data.preprocess.resize_view`: bilinear, intrinsics' rows scaled)."""
    h, w = sample["images"].shape[-2:]
    new_h, new_w = int(round(h * scale)), int(round(w * scale))
    if new_h % 32 or new_w % 32:
        raise SystemExit(f"--infer-scale {scale} gives {new_h}x{new_w}, not a multiple of 32")
    views = [resize_view(im.transpose(1, 2, 0), k, new_h, new_w)
             for im, k in zip(sample["images"], sample["intrinsics"])]
    return {"images": np.stack([im.transpose(2, 0, 1) for im, _ in views]),
            "intrinsics": np.stack([k for _, k in views]), "extrinsics": sample["extrinsics"],
            "planes": sample["planes"]}


def to_grid(depth: np.ndarray, shape) -> np.ndarray:
    """``depth`` sampled bilinearly at the pixels of a ``shape`` grid, in the coordinates the scaled
    intrinsics give (full-size pixel x at x * new_w / w)."""
    h, w = shape
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    return cv2.remap(depth, xs * (depth.shape[1] / w), ys * (depth.shape[0] / h), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)


def as_view_sample(index: int, inputs: dict) -> ViewSample:
    """The network inputs of a sample as the adaptation loop takes them."""
    return ViewSample(index, [], inputs["images"], inputs["intrinsics"], inputs["extrinsics"],
                      inputs["planes"], None)


def scene_models(model, data: BlendedMVSDataset, infer_scale: float, adapt: AdaptOptions):
    """(model, sample indices): without adaptation ``model`` for all samples; with it, per scene, a copy
    of the plain ``model`` adapted to the scene's views (at the inference size) and prepared for fast
    inference."""
    if not adapt.enabled:
        yield model, range(len(data))
        return
    scenes: dict = {}
    for i, (scene, _, _) in enumerate(data.metas):
        scenes.setdefault(scene, []).append(i)
    for indices in scenes.values():
        samples = [data[i] for i in indices]
        views = [as_view_sample(i, s if infer_scale == 1.0 else rescaled_inputs(s, infer_scale))
                 for i, s in zip(indices, samples)]
        adapted = copy.deepcopy(model)
        adapt_to_views(adapted, views, adapt, torch.device("cpu"), progress=False)
        yield prepare_for_inference(adapted), indices


def evaluate(model, data: BlendedMVSDataset, infer_scale: float = 1.0,
             adapt: AdaptOptions = AdaptOptions.off()) -> dict:
    stats = DepthStats(THRESHOLDS, relative=True)
    covered, ratios = 0, []
    for model_i, indices in scene_models(model, data, infer_scale, adapt):
        for i in indices:
            s = data[i]
            inputs = s if infer_scale == 1.0 else rescaled_inputs(s, infer_scale)
            t = {k: torch.from_numpy(np.ascontiguousarray(inputs[k]))[None]
                 for k in ("images", "intrinsics", "extrinsics", "planes")}
            with torch.no_grad():
                out = model_i(t["images"], t["intrinsics"], t["extrinsics"], t["planes"])
            depth = out.depth[0].numpy()
            truth, valid = s["depth"][2], s["mask"][2] > 0
            if depth.shape != truth.shape:
                depth = to_grid(depth, truth.shape)
            # a non-finite depth (an unstable checkpoint) is a miss, kept out of the mean error
            finite = np.isfinite(depth)
            stats = stats.merge(depth_stats(depth, truth, valid, THRESHOLDS, relative=True, estimated=finite))
            interval = pixel_interval(out.stages[-1]) if infer_scale == 1.0 else None
            if interval is not None:
                valid = valid & finite
                lo, hi = interval[0][valid], interval[1][valid]
                error = np.abs(depth[valid].astype(np.float64) - truth[valid])
                covered += int(((lo <= truth[valid]) & (truth[valid] <= hi)).sum())
                ratios.append((hi - lo) / np.maximum(error, 1e-6))
    has_interval = bool(ratios)
    return {"abs_error": stats.mean_abs_error, "non_finite": stats.missing_share,
            "within_0.5%": stats.share_under(0.005), "within_2%": stats.share_under(0.02),
            "saddle": stats.saddle_ratio, "one_sided": stats.one_sided_ratio, "samples": len(data),
            "covered": covered / stats.pixels if has_interval else float("nan"),
            "interval_over_error": float(np.median(np.concatenate(ratios))) if has_interval else float("nan")}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", nargs="+", required=True)
    p.add_argument("--scenes", type=int, default=20)
    p.add_argument("--seed", type=int, default=999)
    p.add_argument("--views", type=int, default=5)
    p.add_argument("--size", type=int, nargs=2, default=(128, 160), metavar=("H", "W"))
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--data", help="an existing photo dataset to evaluate on instead")
    p.add_argument("--infer-scale", type=float, default=1.0,
                   help="predict from images resized by this factor, judged at the data's size")
    p.add_argument("--adapt", type=int, default=0, metavar="STEPS",
                   help="adapt the network to each scene's views first (self-supervised, see "
                        "dmvsnet.adaptation) for this many steps")
    p.add_argument("--adapt-lr", type=float, default=AdaptOptions.lr)
    args = p.parse_args()
    adapt = AdaptOptions(steps=args.adapt, lr=args.adapt_lr).check()
    logging.basicConfig(level=logging.WARNING)
    torch.set_num_threads(args.threads)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.data) if args.data else write_photo_dataset(
            Path(tmp) / "heldout", PhotoOptions.train(height=args.size[0], width=args.size[1]), args.scenes,
            args.seed, progress=True)
        made = "" if args.data else f", {args.scenes} scenes rendered with seed {args.seed}"
        scenes = len([d for d in Path(root).iterdir() if d.is_dir()])
        scaled = "" if args.infer_scale == 1.0 else f", predicted at {args.infer_scale}x the size"
        print(f"held-out photo scenes: {root} ({scenes} scene folders{made}), up to {args.views} "
              f"views{scaled}")
        print(f"{'checkpoint':<40} {'variant':<13} {'abs err':>8} {'<0.5%':>7} {'<2%':>7} {'saddle':>7} "
              f"{'one-sided':>9} {'covered':>8} {'int/err':>8} {'no depth':>8}")
        for ckpt in args.checkpoint:
            model, opts = build_model(ckpt, PredictOptions(fast=not adapt.enabled), torch.device("cpu"),
                                      prefer_stored=True)
            mo = opts.model
            data = BlendedMVSDataset(root, "all", args.views, mo.num_depth, mo.interval_scale, min_views=2,
                                     median_depth=600.0, inverse_depth=mo.inverse_depth)
            r = evaluate(model, data, args.infer_scale, adapt)
            print(f"{Path(ckpt).name:<40} {mo.variant:<13} {r['abs_error']:>8.3f} {r['within_0.5%']:>7.3f} "
                  f"{r['within_2%']:>7.3f} {r['saddle']:>7.3f} {r['one_sided']:>9.3f} {r['covered']:>8.3f} "
                  f"{r['interval_over_error']:>8.3f} {r['non_finite']:>8.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
