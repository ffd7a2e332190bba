"""Fusion time: ``dmvsnet.fusion`` (vanilla) vs the reference 'pcd' fusion on the same depth maps.

    python benchmarks/bench_fuse.py --reference /path/to/DMVSNet-release [--scale 4 --threads 2]

Depth maps, confidences, cameras and images are the parity fixture's fusion input, upsampled by
``--scale`` (cameras scaled to match), so both run on identical files. Each implementation runs in
its own process; the point counts of both outputs are reported beside the times.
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

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT.parent / "shared" / "fixtures" / "official-parity"
sys.path.insert(0, str(ROOT / "src"))


def build_scene(dst: Path, scale: int) -> None:
    from dmvsnet.io import read_cam, read_pfm, write_cam, write_pfm
    src = FIXTURE / "fusion" / "input"
    for sub in ("depth_est", "confidence", "cams", "images"):
        (dst / sub).mkdir(parents=True)
    for v in range(4):
        d = read_pfm(src / f"depth_est/{v:08d}.pfm")
        c = read_pfm(src / f"confidence/{v:08d}.pfm")
        h, w = d.shape
        write_pfm(dst / f"depth_est/{v:08d}.pfm", cv2.resize(d, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST))
        write_pfm(dst / f"confidence/{v:08d}.pfm", cv2.resize(c, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST))
        img = cv2.imread(str(src / f"images/{v:08d}.jpg"))
        cv2.imwrite(str(dst / f"images/{v:08d}.jpg"), cv2.resize(img, (w * scale, h * scale)))
        cam = read_cam(src / f"cams/{v:08d}_cam.txt")
        cam.intrinsic[:2] *= scale
        write_cam(dst / f"cams/{v:08d}_cam.txt", cam)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reference", required=True)
    ap.add_argument("--scale", type=int, default=4)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--min-views", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3, help="alternating runs of each; the best is kept")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_fuse_"))
    build_scene(tmp / "scene", args.scale)
    shutil.copy(FIXTURE / "data/scan1/pair.txt", tmp / "pair.txt")
    res = {}
    for impl in ("reference", "dmvsnet") * args.repeats:
        cfg = {"impl": impl, "reference": args.reference, "threads": args.threads, "pair_dir": str(tmp),
               "scene": str(tmp / "scene"), "out": str(tmp / f"{impl}.ply"), "min_views": args.min_views,
               "src": str(ROOT / "src")}
        out = subprocess.run([sys.executable, str(Path(__file__).with_name("_fuse_worker.py")), json.dumps(cfg)],
                             capture_output=True, text=True)
        if out.returncode != 0:
            raise SystemExit(f"{impl} failed:\n{out.stderr[-3000:]}")
        t = json.loads(out.stdout.strip().splitlines()[-1])["seconds"]
        res[impl] = min(t, res.get(impl, float("inf")))
    from dmvsnet.io import read_ply
    n_ref, n_ours = len(read_ply(tmp / "reference.ply")), len(read_ply(tmp / "dmvsnet.ply"))
    h, w = 128 * args.scale, 160 * args.scale
    print(f"4 views at {w}x{h}, {args.threads} threads, best of {args.repeats}")
    print(f"reference pcd  {res['reference']:7.2f} s  {n_ref} points")
    print(f"dmvsnet fuse   {res['dmvsnet']:7.2f} s  {n_ours} points  time x{res['dmvsnet'] / res['reference']:.3f}")
    shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
