"""ONNX Runtime (the ``export-onnx`` file, fed as COLMAP feeds it) against the torch fast path, on the
same views, in one run.

    python benchmarks/bench_onnx.py [--sizes 256x320 512x640] [--views 5] [--threads 2] [--repeats 3]

The scene is the plane scene of :mod:`dmvsnet.synthetic.plane_scene` at each size; both backends predict
the same reference view with the shipped weights (or ``--checkpoint``). Times are the best of
``--repeats`` after one warm-up; the report also gives the share of pixels whose depth agrees within
1e-4 relative. Run it on an idle machine.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def best_time(fn, repeats: int):
    out = fn()  # warm-up: numba compilation, ONNX Runtime's first-run allocations
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", help="weights (default: the shipped ones)")
    ap.add_argument("--sizes", nargs="+", default=["256x320", "512x640"], help="HxW")
    ap.add_argument("--views", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    import torch

    from dmvsnet.cli.main import main as cli
    from dmvsnet.data.mvs_folder import MVSFolderScene
    from dmvsnet.synthetic.plane_scene import write_plane_scene
    from dmvsnet.inference.model import build_estimator
    from dmvsnet.inference.onnx_backend import OnnxRuntimeModel
    from dmvsnet.inference.options import PredictOptions

    torch.set_num_threads(args.threads)
    tmp = Path(tempfile.mkdtemp(prefix="bench_onnx_"))
    onnx_path = tmp / "dmvsnet.onnx"
    start = time.perf_counter()
    if cli(["-q", "export-onnx", "--num-views", str(args.views), "--out", str(onnx_path)]
           + (["--checkpoint", args.checkpoint] if args.checkpoint else [])) != 0:
        raise SystemExit("export-onnx failed")
    export_s = time.perf_counter() - start
    ort_model = OnnxRuntimeModel(onnx_path, threads=args.threads)
    report = {"views": args.views, "threads": args.threads, "export_s": round(export_s, 1), "sizes": {}}
    for size in args.sizes:
        h, w = (int(v) for v in size.split("x"))
        folder = write_plane_scene(tmp / f"plane_{size}", (h, w), views=args.views)
        popts = PredictOptions(num_views=args.views, max_h=h, max_w=w, size_from_weights=False)
        estimator, opts = build_estimator(args.checkpoint, popts, "cpu", prefer_stored=True)
        mo = opts.model
        scene = MVSFolderScene(folder, args.views, h, w, mo.num_depth, mo.interval_scale, mo.inverse_depth)
        sample = scene.load(scene.pairs[0])
        t_torch, (d_torch, _) = best_time(lambda: estimator.estimate(sample), args.repeats)
        t_ort, (d_ort, _) = best_time(lambda: ort_model.estimate(sample), args.repeats)
        close = float((np.abs(d_ort - d_torch) <= 1e-4 * np.abs(d_torch)).mean())
        report["sizes"][size] = {"torch_fast_s": round(t_torch, 3), "onnxruntime_s": round(t_ort, 3),
                                 "onnxruntime_vs_torch": round(t_ort / t_torch, 2),
                                 "share_within_1e-4": round(close, 5)}
        print(f"{size}: torch fast {t_torch:.2f} s, onnxruntime {t_ort:.2f} s ({t_ort / t_torch:.2f}x), "
              f"{100 * close:.2f}% of pixels within 1e-4", flush=True)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
