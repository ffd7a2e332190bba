"""Gain and time of the test-time adaptation against steps, per lever, on held-out photographic scenes.

    python benchmarks/adapt_levers.py --data DIR [--levers NAME ...] [--eval-at 4 8 16] [--views 3]
        [--set KEY=VALUE ...] [--threads 1] [--checkpoint W.pt] [--scenes N --seed S --size H W]

Reads ``--data`` (a ``dmvsnet synth --preset photo`` folder, rendered with a seed no training set
uses) or renders ``--scenes`` scenes of ``--size`` with ``--seed``. For each lever (a named setting of
:class:`~dmvsnet.adaptation.AdaptOptions`, :data:`LEVERS`; ``--set`` changes a field in all of them)
it adapts a copy of the network to each scene's views, rescaled to a median depth of 600 as the other
held-out benchmarks do, and, after each step count of ``--eval-at``, predicts every view at the data's
size with the fast path and judges it against the true depth: mean absolute error, the share within
2 %, the saddle-cell and one-sided ratios, the share of pixels whose dual-depth interval holds the
truth (``covered``). Times are per scene: the steps' wall and CPU seconds (prediction excluded) and
their ratio to the plain prediction of all the scene's views. A lever that stops early (``patience``)
is judged where it stopped at every later count (``steps`` says how many it took).

Choose settings here, never on the real pair of ``eval_real_pair.py``, which is a check.
"""
from __future__ import annotations

import argparse
import ast
import copy
import logging
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

from eval_photo_heldout import pixel_interval  # noqa: E402
from dmvsnet.adaptation import AdaptOptions, adapt_to_views  # noqa: E402
from dmvsnet.data.blendedmvs import BlendedMVSDataset  # noqa: E402
from dmvsnet.data.mvs_folder import ViewSample  # noqa: E402
from dmvsnet.evaluation.depth_metrics import DepthStats, depth_stats  # noqa: E402
from dmvsnet.inference import PredictOptions  # noqa: E402
from dmvsnet.inference.model import build_model  # noqa: E402
from dmvsnet.model.inference_rewrite import prepare_for_inference  # noqa: E402
from dmvsnet.synthetic.photo.dataset import write_photo_dataset  # noqa: E402
from dmvsnet.synthetic.photo.options import PhotoOptions  # noqa: E402

CROP = dict(crop_h=256, crop_w=320)  # the shipped weights' size
LEVERS: Dict[str, dict] = {
    "none": {},
    "whole-all": dict(),  # the setting before the levers: every parameter, whole views
    "crop-all": dict(CROP),
    "crop-bn": dict(CROP, params="batchnorm", lr=1e-3),
    "crop-bn-lr3": dict(CROP, params="batchnorm", lr=3e-3),
    "crop-bn-stop": dict(CROP, params="batchnorm", lr=1e-3, patience=4, min_delta=0.01),
    "crop-bn-consistency": dict(CROP, params="batchnorm", lr=1e-3, consistency_weight=1.0),
    "crop-bn-bracket": dict(CROP, params="batchnorm", lr=1e-3, bracket_weight=1e-3),
    "crop-bn-centre": dict(CROP, params="batchnorm", lr=1e-3, photometric_depth="centre"),
    "crop-all-centre": dict(CROP, photometric_depth="centre"),
    "whole-bn": dict(params="batchnorm", lr=1e-3),
    "crop-last": dict(CROP, params="last-stage", lr=1e-4),
    "crop-last-lr3": dict(CROP, params="last-stage", lr=3e-4),
    "crop-all-stop": dict(CROP, patience=4, min_delta=0.01),
    "crop-all-consistency": dict(CROP, consistency_weight=1.0),
    "crop-all-bracket": dict(CROP, bracket_weight=1e-3),
    "crop-last-bracket": dict(CROP, params="last-stage", lr=1e-4, bracket_weight=1e-3),
    "photos": None,  # AdaptOptions.photos(): the default of reconstruct and predict --adapt
}


def _stats() -> DepthStats:
    return DepthStats((0.005, 0.02), relative=True)


@dataclass
class Row:
    """One lever at one step count, summed over the scenes."""

    stats: DepthStats
    covered: int = 0
    steps: List[int] = field(default_factory=list)
    wall: List[float] = field(default_factory=list)
    cpu: List[float] = field(default_factory=list)
    plain: List[float] = field(default_factory=list)


def scene_samples(data: BlendedMVSDataset) -> Dict[str, List[int]]:
    scenes: Dict[str, List[int]] = {}
    for i, (scene, _, _) in enumerate(data.metas):
        scenes.setdefault(scene, []).append(i)
    return scenes


def view_sample(data: BlendedMVSDataset, index: int) -> ViewSample:
    """Sample ``index`` as the adaptation loop takes it, with its view ids (for the cross-view term)."""
    s = data[index]
    _, ref, srcs = data.metas[index]
    ids = [ref] + list(srcs[:s["images"].shape[0] - 1])
    return ViewSample(ref, ids, s["images"], s["intrinsics"], s["extrinsics"], s["planes"], None)


def judge(model, data: BlendedMVSDataset, indices: List[int], stats: DepthStats):
    """(stats with these samples added, pixels whose interval holds the truth, seconds)."""
    covered, start = 0, time.perf_counter()
    for i in indices:
        s = data[i]
        t = {k: torch.from_numpy(np.ascontiguousarray(s[k]))[None]
             for k in ("images", "intrinsics", "extrinsics", "planes")}
        with torch.no_grad():
            out = model(t["images"], t["intrinsics"], t["extrinsics"], t["planes"])
        depth, truth, valid = out.depth[0].numpy(), s["depth"][2], s["mask"][2] > 0
        finite = np.isfinite(depth)
        stats = stats.merge(depth_stats(depth, truth, valid, (0.005, 0.02), relative=True, estimated=finite))
        interval = pixel_interval(out.stages[-1])
        if interval is not None:
            inside = valid & finite
            lo, hi, z = interval[0][inside], interval[1][inside], truth[inside]
            covered += int(((lo <= z) & (z <= hi)).sum())
    return stats, covered, time.perf_counter() - start


def run_lever(model, data, options: AdaptOptions, eval_at: List[int]) -> Dict[int, Row]:
    rows = {n: Row(_stats()) for n in eval_at}
    for indices in scene_samples(data).values():
        samples = [view_sample(data, i) for i in indices]
        _, _, plain = judge(prepare_for_inference(model), data, indices, _stats())
        own = copy.deepcopy(model)
        cpu = {"spent": 0.0, "since": time.process_time()}
        judged = {}

        def record(done: int, adapted) -> None:
            cpu["spent"] += time.process_time() - cpu["since"]
            if done in rows:
                judged[done] = (adapted, cpu["spent"])
                row = rows[done]
                row.stats, covered, _ = judge(prepare_for_inference(adapted), data, indices, row.stats)
                row.covered += covered
            cpu["since"] = time.process_time()

        result = adapt_to_views(own, samples, options.with_(steps=max(eval_at)), torch.device("cpu"),
                                progress=False, callback=record)
        taken = len(result.losses)
        final_cpu = cpu["spent"] + time.process_time() - cpu["since"]
        for n, row in rows.items():
            if n not in judged:  # stopped early (or skipped steps): judged where it ended
                row.stats, covered, _ = judge(prepare_for_inference(own), data, indices, row.stats)
                row.covered += covered
            k = min(n, taken)
            row.steps.append(k)
            row.wall.append(result.step_seconds[k - 1] if k else 0.0)
            row.cpu.append(judged[n][1] if n in judged else final_cpu)
            row.plain.append(plain)
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", help="a photo dataset (default: render one)")
    p.add_argument("--scenes", type=int, default=3)
    p.add_argument("--seed", type=int, default=777)
    p.add_argument("--size", type=int, nargs=2, default=(384, 512), metavar=("H", "W"))
    p.add_argument("--views", type=int, default=3)
    p.add_argument("--levers", nargs="+", default=["none", "crop-all", "crop-last"], choices=list(LEVERS))
    p.add_argument("--eval-at", type=int, nargs="+", default=[4, 8, 16])
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="AdaptOptions fields for every lever (Python literals), e.g. lr=1e-4")
    p.add_argument("--checkpoint", default=None)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()
    overrides = {k: ast.literal_eval(v) for k, v in (s.split("=", 1) for s in args.set)}
    logging.basicConfig(level=logging.WARNING)
    torch.set_num_threads(args.threads)
    eval_at = sorted(set(args.eval_at))
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.data) if args.data else write_photo_dataset(
            Path(tmp) / "heldout", PhotoOptions.train(height=args.size[0], width=args.size[1]), args.scenes,
            args.seed, progress=True)
        model, opts = build_model(args.checkpoint, PredictOptions(adapt=AdaptOptions(steps=1)),
                                  torch.device("cpu"), prefer_stored=True)
        mo = opts.model
        data = BlendedMVSDataset(root, "all", args.views, mo.num_depth, mo.interval_scale, min_views=2,
                                 median_depth=600.0, inverse_depth=mo.inverse_depth)
        print(f"held-out photo scenes {root}: {len(scene_samples(data))} scenes, {len(data)} views, up to "
              f"{args.views} views per prediction, {args.threads} thread(s); times per scene")
        print(f"{'lever':<22} {'steps':>5} {'abs err':>8} {'<2%':>6} {'saddle':>7} {'one-sd':>7} "
              f"{'covered':>7} {'wall s':>7} {'cpu s':>7} {'x plain':>7}")
        for name in args.levers:
            if name == "none":
                stats, covered = _stats(), 0
                for indices in scene_samples(data).values():
                    stats, c, _ = judge(prepare_for_inference(model), data, indices, stats)
                    covered += c
                _print(name, 0, stats, covered, 0.0, 0.0, 0.0)
                continue
            options = (AdaptOptions.photos() if LEVERS[name] is None else AdaptOptions(**LEVERS[name]))
            rows = run_lever(model, data, options.with_(**overrides), eval_at)
            for n, row in rows.items():
                ratio = float(np.mean(np.array(row.wall) / np.array(row.plain)))
                _print(name, f"{np.mean(row.steps):.0f}", row.stats, row.covered, float(np.mean(row.wall)),
                       float(np.mean(row.cpu)), ratio)
            sys.stdout.flush()
    return 0


def _print(name, steps, stats: DepthStats, covered: int, wall: float, cpu: float, ratio: float) -> None:
    print(f"{name:<22} {steps:>5} {stats.mean_abs_error:>8.2f} {stats.share_under(0.02):>6.3f} "
          f"{stats.saddle_ratio:>7.3f} {stats.one_sided_ratio:>7.3f} {covered / max(stats.pixels, 1):>7.3f} "
          f"{wall:>7.1f} {cpu:>7.1f} {ratio:>7.1f}", flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
