"""Peak memory and time of ``fuse_scene`` against the number of views (fusion in bounded memory).

    python benchmarks/bench_fuse_memory.py --threads 1 [--views 50 200 1000] [--workdir DIR] [--src SRC]

A synthetic scene in ``dmvsnet predict``'s layout (``depth_est``, ``confidence``, ``cams``, ``images``)
is written once for the largest view count: cameras of 640x512 on a path 2 units above a textured
plane, looking down and slightly forward, with the plane's exact depth times 0.1 % noise. A fraction
``--keep`` of each view's pixels (at random) has confidence 0.9, the others 0.1, so the fused cloud
grows with the views at a size that keeps the run short. The pair file of N views names views 0..N-1,
each with its ``--sources`` nearest neighbours on the path, so smaller counts reuse the same files.

Each count is fused in a fresh process by ``_fuse_worker.py`` (bench_fuse.py's measurement process:
vanilla check, confidence 0.3, ``--min-views``), writing the PLY; its peak resident memory is the
``ru_maxrss`` that ``wait4`` reports for that process alone. ``--src`` fuses with another checkout's
``src`` folder (an older version, to compare).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
WORKER = Path(__file__).with_name("_fuse_worker.py")
sys.path.insert(0, str(ROOT / "src"))

HEIGHT, WIDTH, FOCAL = 512, 640, 600.0
STEP = 0.15          # path spacing: 5 steps are a third of a view's footprint, so 10 neighbours overlap
ALTITUDE = 2.0
TILT = math.radians(15)


def camera_to_world(i: int) -> np.ndarray:
    """``(4, 4)`` pose of camera ``i``: on a gently winding path, looking down and tilted forward."""
    yaw = 0.3 * math.sin(i / 60)
    tilt = TILT + 0.05 * math.sin(i / 17)
    cy, sy, ct, st = math.cos(yaw), math.sin(yaw), math.cos(tilt), math.sin(tilt)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, ct, -st], [0, st, ct]])
    pose = np.eye(4)
    pose[:3, :3] = rz @ rx @ np.diag([1.0, -1.0, -1.0])  # camera x right, y down, z forward (down)
    pose[:3, 3] = (STEP * i, 0.5 * math.sin(i / 40), ALTITUDE + 0.2 * math.sin(i / 25))
    return pose


def intrinsic() -> np.ndarray:
    return np.array([[FOCAL, 0, WIDTH / 2], [0, FOCAL, HEIGHT / 2], [0, 0, 1]])


def plane_view(pose: np.ndarray, rays: np.ndarray):
    """Exact camera depth ``(H, W)`` of the plane z = 0 and the world (x, y) ``(2, H, W)`` it shows;
    ``rays``: ``(3, H*W)`` camera rays with z = 1, so the ray parameter is the depth."""
    world = pose[:3, :3] @ rays
    depth = -pose[2, 3] / world[2]
    xy = pose[:2, 3:4] + world[:2] * depth
    return depth.reshape(HEIGHT, WIDTH), xy.reshape(2, HEIGHT, WIDTH)


def texture(xy: np.ndarray) -> np.ndarray:
    """``(H, W, 3)`` uint8 colours of the plane at world ``xy`` (smooth stripes of three periods)."""
    x, y = xy
    channels = [np.sin(7 * x) * np.cos(5 * y), np.sin(3 * x + 11 * y), np.cos(13 * x - 2 * y)]
    return np.stack([(127.5 + 120 * c).astype(np.uint8) for c in channels], axis=-1)


def write_scene(scene: Path, views: int, keep: float) -> None:
    """Write ``views`` views of the plane into ``scene`` (prediction layout)."""
    from dmvsnet.io import write_pfm
    from dmvsnet.io.cams import CamFile, write_cam
    for sub in ("depth_est", "confidence", "cams", "images"):
        (scene / sub).mkdir(parents=True, exist_ok=True)
    k = intrinsic()
    v, u = np.mgrid[0:HEIGHT, 0:WIDTH]
    rays = np.linalg.inv(k) @ np.stack([u.ravel(), v.ravel(), np.ones(u.size)])
    rng = np.random.default_rng(0)
    for i in range(views):
        pose = camera_to_world(i)
        depth, xy = plane_view(pose, rays)
        noisy = depth * (1 + 0.001 * rng.standard_normal(depth.shape, dtype=np.float32))
        conf = np.where(rng.random(depth.shape, dtype=np.float32) < keep, 0.9, 0.1)
        write_pfm(scene / f"depth_est/{i:08d}.pfm", noisy.astype(np.float32))
        write_pfm(scene / f"confidence/{i:08d}.pfm", conf.astype(np.float32))
        cv2.imwrite(str(scene / f"images/{i:08d}.jpg"), texture(xy)[:, :, ::-1])
        write_cam(scene / f"cams/{i:08d}_cam.txt",
                  CamFile(np.linalg.inv(pose).astype(np.float32), k.astype(np.float32), 1.0, 0.01, 192))


def write_pairs(folder: Path, views: int, sources: int) -> None:
    """``folder/pair.txt``: each of views 0..views-1 with its ``sources`` nearest path neighbours."""
    from dmvsnet.io import ViewPair, write_pair
    pairs = []
    for i in range(views):
        near = sorted((j for j in range(views) if j != i), key=lambda j: (abs(j - i), j))[:sources]
        pairs.append(ViewPair(i, near, [1.0 / abs(j - i) for j in near]))
    folder.mkdir(parents=True, exist_ok=True)
    write_pair(folder / "pair.txt", pairs)


def ply_vertices(path: Path) -> int:
    """The vertex count in a PLY's header (the file may be too large to read whole here)."""
    with open(path, "rb") as f:
        for line in f:
            if line.startswith(b"element vertex"):
                return int(line.split()[2])
    raise SystemExit(f"{path}: no vertex element")


def measure(cfg: dict) -> dict:
    """Run one worker; -> its seconds (fusion call), wall seconds and peak RSS (MB) of that process."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen([sys.executable, str(WORKER), json.dumps(cfg)], stdout=out, stderr=err,
                                text=True)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        if proc.returncode != 0:
            raise SystemExit(f"fusion of {cfg['pair_dir']} failed:\n{err.read()[-3000:]}")
        seconds = json.loads(out.read().strip().splitlines()[-1])["seconds"]
    return {"seconds": seconds, "wall": wall, "peak_mb": usage.ru_maxrss / 1024}  # Linux: KiB


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--views", type=int, nargs="+", default=[50, 200, 1000])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--sources", type=int, default=10)
    ap.add_argument("--keep", type=float, default=0.1, help="share of pixels with high confidence")
    ap.add_argument("--min-views", type=int, default=3)
    ap.add_argument("--workdir", type=Path, help="write the scene here and keep it; reused when present")
    ap.add_argument("--src", type=Path, default=ROOT / "src", help="the package source to fuse with")
    args = ap.parse_args()
    work = args.workdir or Path(tempfile.mkdtemp(prefix="bench_fuse_memory_"))
    scene, most = work / "scene", max(args.views)
    stamp = work / f"views-{most}-keep-{args.keep}.done"
    if not stamp.exists():
        t0 = time.perf_counter()
        shutil.rmtree(scene, ignore_errors=True)
        write_scene(scene, most, args.keep)
        stamp.touch()
        print(f"wrote {most} views of {WIDTH}x{HEIGHT} in {time.perf_counter() - t0:.1f} s")
    rows = []
    for n in args.views:
        pair_dir = work / f"pairs-{n}"
        write_pairs(pair_dir, n, args.sources)
        cfg = {"impl": "dmvsnet", "threads": args.threads, "pair_dir": str(pair_dir), "scene": str(scene),
               "out": str(work / f"fused-{n}.ply"), "min_views": args.min_views, "method": "vanilla",
               "src": str(args.src)}
        row = measure(cfg) | {"views": n, "points": ply_vertices(Path(cfg["out"]))}
        os.remove(cfg["out"])
        rows.append(row)
        print(f"{n:5d} views  {row['points']:11,d} points  fuse {row['seconds']:7.1f} s  "
              f"(process {row['wall']:7.1f} s)  peak RSS {row['peak_mb']:7.0f} MB", flush=True)
    if len(rows) > 1:
        first, last = rows[0], rows[-1]
        print(f"peak({last['views']}) / peak({first['views']}) = {last['peak_mb'] / first['peak_mb']:.2f}; "
              f"time per view {first['seconds'] / first['views']:.3f} -> "
              f"{last['seconds'] / last['views']:.3f} s")
    if not args.workdir:
        shutil.rmtree(work)


if __name__ == "__main__":
    main()
