"""Speed and peak memory of one prediction (CPU or CUDA): this package vs the reference implementation.

    python benchmarks/bench_predict.py --reference /path/to/DMVSNet-release --checkpoint CKPT \
        [--height 512 --width 640 --views 5 --threads 2 --repeats 3] [--baseline-src OLD/src]

The reference is the authors' released code (a checkout outside this repository). Inputs are built
from the parity fixture's scene (cameras scaled to the size asked for, images upsampled), so both
networks see identical tensors; the report also gives their largest output difference.
``--baseline-src`` adds the fast path of another dmvsnet checkout (e.g. the commit before a change),
measured in the same run. ``--precision bf16`` adds the opt-in bfloat16 path and its accuracy: the
share of pixels whose depth differs from the exact path's by more than 0.1 %, and the demo scene
(a synthetic scan) reconstructed at both precisions, its fused cloud scored against the truth.
Each implementation runs in its own process; times are the best of ``--repeats`` runs, memory is the
peak resident set size minus the size before the first prediction (on CUDA: the allocator's peak).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "tests" / "fixtures" / "official-parity"


def build_inputs(path: Path, height: int, width: int, views: int) -> None:
    import cv2
    sys.path.insert(0, str(ROOT / "src"))
    from dmvsnet.data.mvs_folder import MVSFolderScene
    from dmvsnet.geometry.camera import resized_intrinsics
    scene = MVSFolderScene(FIXTURE / "data" / "scan1", num_views=min(views, 4), max_h=128, max_w=160)
    s = scene.load(scene.pairs[0])
    ids = list(range(s.images.shape[0]))
    ids = (ids * views)[:views]  # repeat views when more are asked than the fixture has
    imgs = np.stack([cv2.resize(s.images[i].transpose(1, 2, 0), (width, height)).transpose(2, 0, 1)
                     for i in ids])
    k = resized_intrinsics(s.intrinsics[ids], s.images.shape[-2:], (height, width))
    np.savez(path, images=imgs[None].astype(np.float32), intrinsics=k[None].astype(np.float32),
             extrinsics=s.extrinsics[ids][None], planes=s.planes[None])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reference", required=True, help="checkout of the released DMVSNet code")
    ap.add_argument("--checkpoint", default=str(FIXTURE / "checkpoint.ckpt"))
    ap.add_argument("--height", type=int, default=512)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--views", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--impls", nargs="+", default=["reference", "plain", "fast"])
    ap.add_argument("--baseline-src", help="src folder of another dmvsnet checkout: its fast path is "
                    "measured too, as 'baseline'")
    ap.add_argument("--precision", choices=["fp32", "bf16", "fp16"], default="fp32",
                    help="bf16 (fp16: CUDA only): also time and score that reduced-precision path")
    ap.add_argument("--device", default="cpu", help="cpu, or cuda for a GPU (memory: the allocator's peak)")
    ap.add_argument("--no-demo", action="store_true", help="skip the demo-scene accuracy of --precision")
    args = ap.parse_args()
    if args.precision == "fp16" and args.device == "cpu":
        raise SystemExit("--precision fp16 runs on CUDA only (--device cuda)")
    if args.precision != "fp32":
        args.impls = list(args.impls) + [args.precision]
    if args.baseline_src:
        args.impls = list(args.impls) + ["baseline"]
    tmp = Path(tempfile.mkdtemp(prefix="bench_predict_"))
    build_inputs(tmp / "inputs.npz", args.height, args.width, args.views)
    results = {}
    for impl in args.impls:
        cfg = {"impl": impl, "threads": args.threads, "device": args.device,
               "inputs": str(tmp / "inputs.npz"),
               "repeats": args.repeats, "checkpoint": args.checkpoint, "reference": args.reference,
               "output": str(tmp / f"{impl}.npy")}
        env_path = str(Path(args.baseline_src).resolve()) if impl == "baseline" else str(ROOT / "src")
        out = subprocess.run([sys.executable, str(Path(__file__).with_name("_predict_worker.py")),
                              json.dumps(cfg)],
                             capture_output=True, text=True,
                             env={**os.environ, "PYTHONPATH": env_path})
        if out.returncode != 0:
            raise SystemExit(f"{impl} failed:\n{out.stderr[-3000:]}")
        results[impl] = json.loads(out.stdout.strip().splitlines()[-1])
    ref = results.get("reference")
    ref_out = np.load(tmp / "reference.npy") if ref else None
    print(f"size {args.width}x{args.height}, {args.views} views, {args.device}, {args.threads} threads, "
          f"best of {args.repeats}")
    for impl, r in results.items():
        best = min(r["times"])
        mem = r["peak_rss_mb"] - r["rss_before_mb"]
        line = f"{impl:10s} {best:7.2f} s/view  peak +{mem:7.0f} MB"
        if ref and impl != "reference":
            o = np.load(tmp / f"{impl}.npy")
            rel = np.abs(o[0] - ref_out[0]) / np.abs(ref_out[0])
            line += (f"  time x{best / min(ref['times']):.2f}"
                     f"  memory x{mem / (ref['peak_rss_mb'] - ref['rss_before_mb']):.2f}"
                     f"  depth rel diff max {rel.max():.1e} (>1e-4: {(rel > 1e-4).mean() * 100:.3f}%)"
                     f"  conf abs diff max {np.abs(o[1] - ref_out[1]).max():.1e}")
        print(line)
    reduced = args.precision
    if reduced != "fp32" and reduced in results and "fast" in results:
        exact, low = np.load(tmp / "fast.npy")[0], np.load(tmp / f"{reduced}.npy")[0]
        rel = np.abs(low - exact) / np.abs(exact)
        speed = min(results[reduced]["times"]) / min(results["fast"]["times"])
        print(f"{reduced} against fp32 (fast): x{speed:.2f} time; depth off by more than 0.1 %: "
              f"{(rel > 1e-3).mean() * 100:.1f}% of pixels, more than 1 %: {(rel > 1e-2).mean() * 100:.1f}%; "
              f"median {np.median(rel):.1e}")
        if not args.no_demo:
            score_demo(args.threads, tmp, reduced, args.device)


def score_demo(threads: int, tmp: Path, reduced: str, device: str) -> None:
    """The demo scene (synthetic scan, shipped weights) reconstructed in fp32 and ``reduced``, one
    process each."""
    code = ("import json, sys, torch; torch.set_num_threads(%d); "
            "from dmvsnet.pipeline.demo import DemoOptions, run_demo; "
            "opts = DemoOptions(precision=sys.argv[2], device=sys.argv[3]); "
            "r = run_demo(sys.argv[1], opts, progress=False); "
            "print(json.dumps({**r.dtu, 'depth error (mm)': r.depth['depth error (mm)']}))" % threads)
    for precision in ("fp32", reduced):
        out = subprocess.run([sys.executable, "-c", code, str(tmp / f"demo_{precision}"), precision, device],
                             capture_output=True, text=True,
                             env={**os.environ, "PYTHONPATH": str(ROOT / "src")})
        if out.returncode != 0:
            raise SystemExit(f"demo at {precision} failed:\n{out.stderr[-3000:]}")
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"demo scene, {precision}: depth error {r['depth error (mm)']:.2f} mm, fused accuracy "
              f"{r['accuracy (mm)']:.3f} mm, completeness {r['completeness (mm)']:.3f} mm, overall "
              f"{r['overall (mm)']:.3f} mm")


if __name__ == "__main__":
    main()
