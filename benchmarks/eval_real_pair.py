"""Depth on a real stereo pair: DMVSNet weights against OpenCV's StereoSGBM, same pair, same grid.

    python benchmarks/eval_real_pair.py [--checkpoint W.pt ...] [--max-h 512 --max-w 768] [--threads 2]
        [--adapt [STEPS] [--adapt-lr LR] [--adapt-set KEY=VALUE ...]]

Builds Middlebury 2014's motorcycle pair (scikit-image's copy, true disparity) as a 2-view scene,
predicts the left view's depth with each checkpoint (default: the shipped weights) at the inference
size, runs SGBM (block 5, HH mode) on the pair resized to that grid and on the pair at its full
resolution (its depth then sampled onto the grid, as a user of OpenCV would run it), and prints for
each: the share of pixels with true depth within 2 % (a hole is a miss), the median relative error,
coverage, and the saddle-cell and one-sided ratios of the error against the truth.

``--adapt`` first fine-tunes each network on the pair itself, without its disparity, as
``predict --adapt`` does (:func:`~dmvsnet.inference.adapted.adapted_model`): alone, with what
``reconstruct`` does by default (:meth:`AdaptOptions.photos`); with a number, that many steps of it;
``--adapt-set`` changes its fields (Python literals, e.g. ``bracket_weight=0``). The adapted row's
time is adaptation and prediction; beside it the plain network's prediction of the same view, its
time, and the time's ratio. ``peak MB``: the process's largest resident size by the end of the row's
work; the adaptation's own peak (the process's largest size by its end, before the adapted network
predicts at full size) and time are printed after the table. Run ``--adapt`` in a process of its
own to read that peak: the adaptation runs first, so it is not raised by earlier rows. This pair is a check of
the setting chosen on synthetic scenes (docs/adaptation.md), not where to tune it.
"""
from __future__ import annotations

import argparse
import ast
import logging
import resource
import tempfile
import time
from pathlib import Path

import cv2
import torch

from dmvsnet.adaptation import AdaptOptions
from dmvsnet.data.mvs_folder import MVSFolderScene
from dmvsnet.evaluation.stereo_pair import (MOTORCYCLE, motorcycle, pair_metrics, scaled, sgbm_depth,
                                            write_pair_scene)
from dmvsnet.inference import PredictOptions
from dmvsnet.inference.estimator import NetworkEstimator
from dmvsnet.inference.model import build_estimator, prepared_for
from dmvsnet.weights import SHIPPED_WEIGHTS


def peak_mb() -> float:
    """The process's largest resident size so far (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def adapt_options(args) -> AdaptOptions:
    """``--adapt`` (alone: :meth:`AdaptOptions.photos`; N: its N steps; 0: off), ``--adapt-lr``,
    ``--adapt-set``."""
    changes = {k: ast.literal_eval(v) for k, v in (s.split("=", 1) for s in args.adapt_set)}
    if args.adapt_lr is not None:
        changes["lr"] = args.adapt_lr
    if args.adapt is not None:
        changes["steps"] = args.adapt
    return AdaptOptions.photos(**changes)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", nargs="+", default=None, help="weights to judge (default: shipped)")
    p.add_argument("--max-h", type=int, default=512)
    p.add_argument("--max-w", type=int, default=768)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--adapt", type=int, nargs="?", const=None, default=0, metavar="STEPS",
                   help="adapt each network to the pair first (self-supervised, as predict --adapt)")
    p.add_argument("--adapt-lr", type=float, default=None)
    p.add_argument("--adapt-set", nargs="*", default=[], metavar="KEY=VALUE")
    args = p.parse_args()
    adapt = adapt_options(args)
    logging.basicConfig(level=logging.WARNING)
    torch.set_num_threads(args.threads)
    left, right, truth = motorcycle()
    z = truth[truth > 0]
    depth_range = (0.8 * float(z.min()), 1.2 * float(z.max()))
    rows, adapt_peaks = [], []
    device = torch.device("cpu")
    with tempfile.TemporaryDirectory() as tmp:
        folder = write_pair_scene(Path(tmp) / "motorcycle", left, right, MOTORCYCLE, depth_range)
        for ckpt in args.checkpoint or [SHIPPED_WEIGHTS]:
            estimator, opts = build_estimator(ckpt, PredictOptions(num_views=2, max_h=args.max_h,
                                                                   max_w=args.max_w, adapt=adapt),
                                              device, prefer_stored=True)
            mo = opts.model
            scene = MVSFolderScene(folder, 2, args.max_h, args.max_w, mo.num_depth, mo.interval_scale,
                                   mo.inverse_depth)
            sample = scene.load(scene.pairs[0])
            name = f"DMVSNet {Path(ckpt).name}"
            if adapt.enabled:
                start, before = time.perf_counter(), peak_mb()
                adapted = estimator.adapted_to(scene, opts)
                adapt_peaks.append((name, before, peak_mb(), time.perf_counter() - start))
                depth, _ = adapted.estimate(sample)
                rows.append((f"{name}, adapted {adapt.steps} steps", depth, time.perf_counter() - start,
                             peak_mb()))
                del adapted
                # the plain network, which build_estimator leaves unprepared when the options adapt
                estimator = NetworkEstimator(prepared_for(estimator.network, opts, device), device,
                                             opts.precision)
            start = time.perf_counter()
            depth, _ = estimator.estimate(sample)
            rows.append((name, depth, time.perf_counter() - start, peak_mb()))
        h, w = scene.size
        sx, sy = w / left.shape[1], h / left.shape[0]
        grey = [cv2.cvtColor(cv2.resize(im, (w, h)), cv2.COLOR_RGB2GRAY) for im in (left, right)]
        start = time.perf_counter()
        sgbm = sgbm_depth(grey[0], grey[1], scaled(MOTORCYCLE, sx, sy))
        rows.append(("OpenCV StereoSGBM (block 5, HH)", sgbm, time.perf_counter() - start, peak_mb()))
        full = [cv2.cvtColor(im, cv2.COLOR_RGB2GRAY) for im in (left, right)]
        start = time.perf_counter()
        sgbm_full = cv2.resize(sgbm_depth(full[0], full[1], MOTORCYCLE), (w, h),
                               interpolation=cv2.INTER_NEAREST)  # (as the truth is put on the grid)
        rows.append(("StereoSGBM at full resolution, sampled", sgbm_full, time.perf_counter() - start,
                     peak_mb()))
    truth_grid = cv2.resize(truth, (w, h), interpolation=cv2.INTER_NEAREST)
    print(f"motorcycle pair at {w}x{h}, depth range {depth_range[0]:.0f}-{depth_range[1]:.0f} mm, "
          f"{int((truth_grid > 0).sum())} pixels with true depth, {args.threads} thread(s)")
    if adapt.enabled:
        print(f"adaptation: {adapt}")
    print(f"{'method':<48} {'within 2%':>9} {'median rel':>10} {'coverage':>8} {'saddle':>7} "
          f"{'one-sided':>9} {'time s':>7} {'peak MB':>8}")
    for name, depth, seconds, peak in rows:
        m = pair_metrics(depth, truth_grid)
        print(f"{name:<48} {m['within']:>9.3f} {m['median_rel']:>10.4f} {m['coverage']:>8.3f} "
              f"{m['saddle_ratio']:>7.3f} {m['one_sided_ratio']:>9.3f} {seconds:>7.2f} {peak:>8.0f}")
    for name, before, after, seconds in adapt_peaks:
        print(f"{name}: adaptation alone {seconds:.1f} s, the process's peak {after:.0f} MB by its end "
              f"({before:.0f} MB before it)")
    if adapt.enabled:
        plain = {name: seconds for name, _, seconds, _ in rows}
        for name, _, seconds, _ in rows:
            if ", adapted" in name:
                print(f"{name}: {seconds / plain[name.split(', adapted')[0]]:.1f} times the plain prediction")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
