"""Held-out check of weights trained on synthetic scenes: depth error against the untrained network,
and the saddle-cell ratio of the dual-depth model against the single-depth variant.

    PYTHONPATH=src python benchmarks/eval_synthetic_weights.py --out /tmp/heldout \\
        --model full=src/dmvsnet/weights/dmvsnet_synthetic.pt --model single-depth=RUN/last.ckpt \\
        [--min-selection full] [--scenes 4] [--views 16] [--height 128] [--width 160] [--seed 9000]

Renders held-out dtu-test scenes with a seed no training set used, adds an untrained full network
(seed 0), predicts every view of every scene with each model (5 views, the synthetic preset), scores
them with ``dmvsnet.evaluation.depth_eval`` (mean absolute error, shares under 2/4/8 mm, saddle-shaped
and one-sided cell ratios over all valid pixels and cells pooled), prints a table and writes
``OUT/results.json``.
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--model", action="append", default=[], metavar="NAME=CHECKPOINT",
                    help="a model to evaluate (repeatable)")
    ap.add_argument("--min-selection", action="append", default=[], metavar="NAME",
                    help="also evaluate model NAME with min selection instead of the checkerboard")
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--views", type=int, default=16)
    ap.add_argument("--height", type=int, default=128)
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--seed", type=int, default=9000, help="scene seed (training used others)")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")

    import torch

    from dmvsnet.synthetic import SynthOptions, write_dataset
    from dmvsnet.evaluation.depth_eval import evaluate_depth_maps
    from dmvsnet.inference import PredictOptions, predict_scene
    from dmvsnet.inference.model import build_estimator
    from dmvsnet.model import DMVSNet, ModelOptions, save_checkpoint

    torch.set_num_threads(args.threads)
    data = args.out / "data"
    if not data.exists():
        synth = SynthOptions.dtu(height=args.height, width=args.width, num_views=args.views,
                                 eval_assets=False)
        write_dataset(data, synth, "dtu-test", num_scenes=args.scenes, seed=args.seed)
    scans = sorted(p for p in data.iterdir() if (p / "pair.txt").is_file())
    untrained = args.out / "untrained.ckpt"
    torch.manual_seed(0)
    save_checkpoint(untrained, DMVSNet(ModelOptions.synthetic()), epoch=-1)

    runs = [("untrained", str(untrained), "checkerboard")]
    for item in args.model:
        name, _, path = item.partition("=")
        runs.append((name, path, "checkerboard"))
        if name in args.min_selection:
            runs.append((f"{name} (min selection)", path, "min"))
    device = torch.device("cpu")
    rows = []
    for name, path, selection in runs:
        start = time.perf_counter()
        popts = PredictOptions.synthetic(num_views=5, max_h=args.height, max_w=args.width,
                                         size_from_weights=False,
                                         model=ModelOptions.synthetic().with_(selection=selection))
        estimator, popts = build_estimator(path, popts, device)
        pred = args.out / "pred" / name.replace(" ", "_").replace("(", "").replace(")", "")
        for scan in scans:
            predict_scene(estimator, scan, pred, popts.with_(overwrite=True), progress=False)
        total = evaluate_depth_maps(pred, data).total
        rows.append({"model": name, "checkpoint": path, "variant": popts.model.variant,
                     "selection": selection, "seconds": time.perf_counter() - start, **total.row()})
    (args.out / "results.json").write_text(json.dumps(
        {"scenes": [s.name for s in scans], "views": args.views, "size": [args.height, args.width],
         "seed": args.seed, "rows": rows}, indent=2))
    print(f"{len(scans)} held-out scenes x {args.views} views at {args.width}x{args.height} "
          f"(seed {args.seed})")
    print(f"{'model':<28} {'abs err mm':>10} {'<2mm':>6} {'<4mm':>6} {'<8mm':>6} {'saddle':>7} "
          f"{'1-sided':>7}")
    for r in rows:
        print(f"{r['model']:<28} {r['abs_error']:>10.2f} {r['under_2']:>6.3f} {r['under_4']:>6.3f} "
              f"{r['under_8']:>6.3f} {r['saddle_ratio']:>7.3f} {r['one_sided_ratio']:>7.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
