"""Does the checkerboard selection pay off in the fused cloud? Paper Table 4 at our scale, judged by the
DTU protocol on held-out synthetic scans.

    python benchmarks/selection_cloud.py --out /tmp/selection \\
        [--weights shipped=src/dmvsnet/weights/dmvsnet_synthetic.pt --weights cand=RUN/step_0000500.ckpt] \\
        [--scans 8] [--seed 70001] [--views 16] [--height 256] [--width 320] [--threads 2]

Renders ``--scans`` object scenes (the demo's kind, DTU layout with evaluation assets) from a seed no
training set used, predicts every view with each weights file twice, with the checkerboard selection
(eq. 6) and with the one-sided min selection, fuses each as the demo does (dynamic check, at least 3
consistent views) and scores the clouds with the DTU protocol. Prints, per weights file, the mean over
scans of overall(checkerboard) - overall(min) with its standard deviation and standard error (the pair is
the same scene and the same network: the spread is scene-to-scene), the saddle and one-sided cell
ratios and the depth error of each selection; writes ``OUT/results.json``. The scenes are rendered once
and kept under ``OUT/data``; a rerun predicts again.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from pathlib import Path
from typing import Dict, List

log = logging.getLogger("selection_cloud")
SELECTIONS = ("checkerboard", "min")


def _scan_ids(data: Path) -> List[int]:
    return sorted(int(p.name[4:]) for p in data.glob("scan*") if (p / "pair.txt").is_file())


def _render(data: Path, args) -> None:
    from dmvsnet.synthetic import SynthOptions, write_dataset

    if data.exists():
        return
    synth = SynthOptions.dtu(height=args.height, width=args.width, num_views=args.views, stl_spacing=0.5)
    write_dataset(data, synth, "dtu-test", num_scenes=args.scans, seed=args.seed, progress=True)


def _one(weights: str, selection: str, data: Path, pred: Path, args) -> Dict:
    """Predict, fuse and score every scan with one weights file and one selection."""
    import torch

    from dmvsnet.evaluation.depth_eval import evaluate_depth_maps
    from dmvsnet.evaluation.dtu import evaluate_dtu
    from dmvsnet.fusion import FusionOptions, fuse_scene
    from dmvsnet.inference import PredictOptions, predict_scene
    from dmvsnet.inference.model import build_estimator

    device = torch.device("cpu")
    base = PredictOptions.synthetic(num_views=5, max_h=args.height, max_w=args.width, size_from_weights=False,
                                    overwrite=True)
    base = base.with_(model=base.model.with_(selection=selection))
    estimator, popts = build_estimator(weights, base, device, prefer_stored=True)  # (as the demo loads them)
    start = time.perf_counter()
    clouds = {}
    for scan in _scan_ids(data):
        scan_dir = data / f"scan{scan}"
        predict_scene(estimator, scan_dir, pred, popts, progress=False)
        ply = pred / f"scan{scan}.ply"
        fuse_scene(scan_dir / "pair.txt", pred / f"scan{scan}", ply, FusionOptions.dtu(min_views=3),
                   progress=False)
        clouds[scan] = ply
    dtu = evaluate_dtu(clouds, data, cache_dir=data / "cache")
    depth = evaluate_depth_maps(pred, data)
    return {"overall": [r.overall for r in dtu], "accuracy": [r.accuracy for r in dtu],
            "completeness": [r.completeness for r in dtu],
            "depth": {s: st.row() for s, st in depth.scenes.items()}, "total": depth.total.row(),
            "seconds": time.perf_counter() - start}


def _mean_sd(values: List[float]):
    n = len(values)
    mean = sum(values) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1)) if n > 1 else float("nan")
    return mean, sd, sd / math.sqrt(n)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--weights", action="append", default=[], metavar="NAME=FILE",
                    help="weights to judge (repeatable; default: the shipped file)")
    ap.add_argument("--scans", type=int, default=8)
    ap.add_argument("--seed", type=int, default=70001, help="first scan's seed (no training set uses it)")
    ap.add_argument("--views", type=int, default=16)
    ap.add_argument("--height", type=int, default=256)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    import torch

    from dmvsnet.weights import SHIPPED_WEIGHTS

    torch.set_num_threads(args.threads)
    weights = [w.partition("=")[::2] for w in args.weights] or [("shipped", str(SHIPPED_WEIGHTS))]
    data = args.out / "data"
    _render(data, args)
    results = {}
    for name, path in weights:
        results[name] = {sel: _one(path, sel, data, args.out / "pred" / name / sel, args)
                         for sel in SELECTIONS}
    (args.out / "results.json").write_text(json.dumps(
        {"scans": _scan_ids(data), "seed": args.seed, "views": args.views, "size": [args.height, args.width],
         "weights": dict(weights), "results": results}, indent=2))

    print(f"{len(_scan_ids(data))} held-out scans x {args.views} views at {args.width}x{args.height} "
          f"(seed {args.seed}); DTU protocol on clouds fused with at least 3 consistent views")
    print(f"{'weights':<14} {'selection':<13} {'overall':>8} {'acc':>7} {'comp':>7} {'abs err':>8} "
          f"{'saddle':>7} {'1-sided':>7}")
    for name, by_sel in results.items():
        for sel, r in by_sel.items():
            t = r["total"]
            means = [_mean_sd(r[key])[0] for key in ("overall", "accuracy", "completeness")]
            print(f"{name:<14} {sel:<13} {means[0]:>8.4f} {means[1]:>7.4f} "
                  f"{means[2]:>7.4f} {t['abs_error']:>8.3f} {t['saddle_ratio']:>7.3f} "
                  f"{t['one_sided_ratio']:>7.3f}")
        diff = [c - m for c, m in zip(by_sel["checkerboard"]["overall"], by_sel["min"]["overall"])]
        mean, sd, se = _mean_sd(diff)
        wins = sum(d < 0 for d in diff)
        print(f"{name:<14} overall(checkerboard) - overall(min): {mean:+.4f} mm (sd {sd:.4f}, se {se:.4f}; "
              f"checkerboard lower on {wins} of {len(diff)} scans)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
