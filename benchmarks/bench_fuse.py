"""Fusion time: ``dmvsnet.fusion`` vs the reference fusion ('pcd', or 'dypcd' with ``--method dynamic``)
on the same depth maps.

    python benchmarks/bench_fuse.py --reference /path/to/DMVSNet-release [--scale 4 --threads 2]
    python benchmarks/bench_fuse.py --reference ... --synthetic 49 --height 864 --width 1152 --workdir DIR

Default input: the parity fixture's fusion input (4 views, 3 sources each) upsampled by ``--scale``
(cameras scaled to match). With ``--synthetic V``: a V-view synthetic DTU-like scene at the given
size whose depth maps are the exact depth with 0.2% multiplicative noise (confidence 1 where valid)
and whose pair file lists 10 sources per view, like a DTU scan. Both implementations read identical
files, each in its own process; the point counts of both outputs are reported beside the times.
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT / "tests" / "fixtures" / "official-parity"
sys.path.insert(0, str(ROOT / "src"))


def build_scene(dst: Path, scale: int) -> None:
    from dmvsnet.geometry.camera import scaled_intrinsics
    from dmvsnet.io import read_cam, read_pfm, write_cam, write_pfm
    src = FIXTURE / "fusion" / "input"
    for sub in ("depth_est", "confidence", "cams", "images"):
        (dst / sub).mkdir(parents=True)
    for v in range(4):
        d = read_pfm(src / f"depth_est/{v:08d}.pfm")
        c = read_pfm(src / f"confidence/{v:08d}.pfm")
        h, w = d.shape
        write_pfm(dst / f"depth_est/{v:08d}.pfm",
                  cv2.resize(d, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST))
        write_pfm(dst / f"confidence/{v:08d}.pfm",
                  cv2.resize(c, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST))
        img = cv2.imread(str(src / f"images/{v:08d}.jpg"))
        cv2.imwrite(str(dst / f"images/{v:08d}.jpg"), cv2.resize(img, (w * scale, h * scale)))
        cam = read_cam(src / f"cams/{v:08d}_cam.txt")
        cam.intrinsic = scaled_intrinsics(cam.intrinsic, scale)
        write_cam(dst / f"cams/{v:08d}_cam.txt", cam)


def build_synthetic(dst: Path, views: int, height: int, width: int) -> Path:
    """A synthetic scene's exact depth with 0.2% noise in the prediction layout; returns its pair file."""
    from dmvsnet.synthetic import SynthOptions, write_dtu_test_scene
    from dmvsnet.io import read_cam, read_pfm, write_cam, write_pfm
    scan = write_dtu_test_scene(dst / "data", SynthOptions.dtu(height=height, width=width, num_views=views,
                                                                eval_assets=False), seed=5)
    rng = np.random.default_rng(0)
    for sub in ("depth_est", "confidence", "cams", "images"):
        (dst / "scene" / sub).mkdir(parents=True)
    for v in range(views):
        gt = read_pfm(scan / f"depth_gt/{v:08d}.pfm")
        noisy = (gt * (1 + 0.002 * rng.standard_normal(gt.shape))).astype(np.float32)
        write_pfm(dst / f"scene/depth_est/{v:08d}.pfm", np.where(gt > 0, noisy, 0).astype(np.float32))
        write_pfm(dst / f"scene/confidence/{v:08d}.pfm", (gt > 0).astype(np.float32))
        write_cam(dst / f"scene/cams/{v:08d}_cam.txt", read_cam(scan / f"cams/{v:08d}_cam.txt"))
        shutil.copy(scan / f"images/{v:08d}.jpg", dst / f"scene/images/{v:08d}.jpg")
    return scan / "pair.txt"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reference", required=True)
    ap.add_argument("--scale", type=int, default=4)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--min-views", type=int, default=2)
    ap.add_argument("--method", choices=["vanilla", "dynamic"], default="vanilla",
                    help="vanilla: against the reference's 'pcd'; dynamic: against its 'dypcd'")
    ap.add_argument("--repeats", type=int, default=3, help="alternating runs of each; the best is kept")
    ap.add_argument("--synthetic", type=int, default=0, metavar="V", help="use a V-view synthetic scene")
    ap.add_argument("--height", type=int, default=512)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--workdir", type=Path, help="build the scene here and keep it; reused when it exists")
    args = ap.parse_args()
    tmp = args.workdir or Path(tempfile.mkdtemp(prefix="bench_fuse_"))
    if args.workdir and (tmp / "pair.txt").exists():
        views = sum(p.stem.isdigit() for p in (tmp / "scene/depth_est").glob("*.pfm"))
        h, w = args.height, args.width
    elif args.synthetic:
        tmp.mkdir(parents=True, exist_ok=True)
        shutil.copy(build_synthetic(tmp, args.synthetic, args.height, args.width), tmp / "pair.txt")
        views, (h, w) = args.synthetic, (args.height, args.width)
    else:
        build_scene(tmp / "scene", args.scale)
        shutil.copy(FIXTURE / "data/scan1/pair.txt", tmp / "pair.txt")
        views, (h, w) = 4, (128 * args.scale, 160 * args.scale)
    res = {}
    for impl in ("reference", "dmvsnet") * args.repeats:
        cfg = {"impl": impl, "reference": args.reference, "threads": args.threads, "pair_dir": str(tmp),
               "scene": str(tmp / "scene"), "out": str(tmp / f"{impl}.ply"), "min_views": args.min_views,
               "method": args.method, "src": str(ROOT / "src")}
        out = subprocess.run([sys.executable, str(Path(__file__).with_name("_fuse_worker.py")),
                              json.dumps(cfg)],
                             capture_output=True, text=True)
        if out.returncode != 0:
            raise SystemExit(f"{impl} failed:\n{out.stderr[-3000:]}")
        t = json.loads(out.stdout.strip().splitlines()[-1])["seconds"]
        res[impl] = min(t, res.get(impl, float("inf")))
    from dmvsnet.io import read_ply
    n_ref, n_ours = len(read_ply(tmp / "reference.ply")), len(read_ply(tmp / "dmvsnet.ply"))
    print(f"{views} views at {w}x{h}, {args.threads} threads, best of {args.repeats}")
    ref_name = "pcd  " if args.method == "vanilla" else "dypcd"
    print(f"reference {ref_name}{res['reference']:7.2f} s  {n_ref} points")
    print(f"dmvsnet fuse   {res['dmvsnet']:7.2f} s  {n_ours} points  "
          f"time x{res['dmvsnet'] / res['reference']:.3f}")
    if not args.workdir:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
