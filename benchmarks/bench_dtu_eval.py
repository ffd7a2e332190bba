"""The whole ``dmvsnet evaluate dtu`` command against the community port DTUeval-python, on clouds like
fused MVS clouds (noise, a missing slab, floaters), in one run.

    python benchmarks/bench_dtu_eval.py [--port /path/to/DTUeval-python] [--port-python PYTHON]
        [--points 1000000 5000000] [--outliers 0 0.01 0.05] [--repeats 1] [--json out.json]

The scan is synthetic and written in DTU's layout:
- STL: a wavy 240 x 240 mm surface with a bump, at 0.2 mm spacing.
- ObsMask: 2 mm voxels around the surface.
- Plane: below everything.

Each cloud has ``--points`` points:
- points of the surface with 0.35 mm noise;
- no points in a 30 mm slab of it, for missing parts;
- the given share of outliers, spread over the box and up to 100 mm around it.

Each cloud is evaluated by the ``dmvsnet evaluate dtu`` command in a fresh process (the time includes
reading the files, the 0.2 mm reduction, both distance queries and the means), once with the STL's
search structures in a warm cache (``dmvsnet_s``, what every evaluation of a scan after its first
costs) and once with ``--no-cache`` (``dmvsnet_no_cache_s``, a scan's first evaluation less the
cache write), and by ``eval.py`` of
DTUeval-python in ``pcd`` mode, with a plyfile stand-in for its open3d reads. The port needs
scikit-learn. The two protocols differ on purpose in two ways, so their numbers agree only to about
1e-3:
- **Reduction.** The port reduces in a random order; dmvsnet reduces in the official script's seeded order.
- **Mask.** The port rounds the mask voxel with numpy; dmvsnet rounds as MATLAB does.

Run it on an idle machine.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from dmvsnet.evaluation.dtu_assets import write_dtu_assets  # noqa: E402
from dmvsnet.io.ply import write_ply  # noqa: E402

SIDE, SPACING, SCAN = 240.0, 0.2, 1

# an open3d stand-in for the port: its reads through plyfile, its writes (visualisation) skipped
OPEN3D_SHIM = '''
import numpy as np
from plyfile import PlyData


class _Cloud:
    def __init__(self, points=None):
        self.points = points


def read_point_cloud(path):
    v = PlyData.read(path)["vertex"]
    return _Cloud(np.stack([v["x"], v["y"], v["z"]], 1).astype(np.float64))


class geometry:
    PointCloud = _Cloud


class utility:
    Vector3dVector = staticmethod(lambda a: a)


class io:
    read_point_cloud = staticmethod(read_point_cloud)
    write_point_cloud = staticmethod(lambda *a, **k: True)


def write_point_cloud(*a, **k):
    return True
'''


def surface(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    r2 = (x - 120) ** 2 + (y - 120) ** 2
    return 10 * np.sin(x / 23) * np.cos(y / 31) + 40 * np.exp(-r2 / 1800) + 500


def write_scan(root: Path) -> np.ndarray:
    n = int(SIDE / SPACING)
    x, y = np.meshgrid(np.arange(n) * SPACING, np.arange(n) * SPACING, indexing="ij")
    stl = np.stack([x.ravel(), y.ravel(), surface(x, y).ravel()], 1)
    res = 2.0
    bb = np.array([stl.min(0) - 5, stl.max(0) + 5])
    shape = np.ceil((bb[1] - bb[0]) / res).astype(int) + 1
    mask = np.zeros(shape, dtype=bool)
    vox = np.round((stl - bb[0]) / res).astype(int)
    for dz in range(-3, 4):  # the voxels within 6 mm of the surface along z
        v = vox + [0, 0, dz]
        ok = (v[:, 2] >= 0) & (v[:, 2] < shape[2])
        mask[v[ok, 0], v[ok, 1], v[ok, 2]] = True
    write_dtu_assets(root, SCAN, stl, mask, bb, res, np.array([0, 0, 1.0, -100.0]))
    return bb


def write_cloud(path: Path, points: int, outliers: float, bb: np.ndarray, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_out = int(points * outliers)
    n_in = points - n_out
    x, y = rng.uniform(0, SIDE, n_in * 2), rng.uniform(0, SIDE, n_in * 2)
    keep = ~((x > 150) & (x < 180))  # a missing slab
    x, y = x[keep][:n_in], y[keep][:n_in]
    pts = np.stack([x, y, surface(x, y)], 1) + rng.normal(0, 0.35, (len(x), 3))
    floaters = rng.uniform(bb[0] - 100, bb[1] + 100, (n_out, 3))
    write_ply(path, np.concatenate([pts, floaters]).astype(np.float32))


def run_dmvsnet(cloud: Path, gt: Path, src: Path = ROOT / "src", cache: Path = None) -> tuple:
    """One ``evaluate dtu`` process: with ``cache``, the STL's structures kept there (a warm cache after
    the first run); without, the command's own default (``--no-cache`` where the checkout has it)."""
    result = cloud.with_suffix(".json")
    cmd = [sys.executable, "-m", "dmvsnet", "-q", "evaluate", "dtu", "--ply", str(cloud),
           "--gt-root", str(gt), "--scans", str(SCAN), "--json", str(result)]
    if cache is not None:
        cmd += ["--cache", str(cache)]
    elif "--no-cache" in (src / "dmvsnet" / "cli" / "evaluate.py").read_text():
        cmd += ["--no-cache"]
    start = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env={**os.environ, "PYTHONPATH": str(src)})
    seconds = time.perf_counter() - start
    row = json.loads(result.read_text())["rows"][0]
    return seconds, row["accuracy"], row["completeness"]


def run_port(port: Path, cloud: Path, gt: Path, shim: Path, python: str) -> tuple:
    cmd = [python, str(port / "eval.py"), "--data", str(cloud), "--scan", str(SCAN), "--mode", "pcd",
           "--dataset_dir", str(gt), "--vis_out_dir", str(shim)]
    start = time.perf_counter()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(shim)}).stdout
    seconds = time.perf_counter() - start
    numbers = [float(v) for v in re.findall(r"[-+]?\d*\.\d+(?:e[-+]?\d+)?", out.strip().splitlines()[-1])]
    return seconds, numbers[0], numbers[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--port", help="checkout of DTUeval-python (github jzhangbs/DTUeval-python)")
    ap.add_argument("--points", type=int, nargs="+", default=[1_000_000, 5_000_000])
    ap.add_argument("--outliers", type=float, nargs="+", default=[0.0, 0.01, 0.05])
    ap.add_argument("--port-python", default=sys.executable,
                    help="the Python that runs the port (it needs numpy, scipy, scikit-learn, plyfile, tqdm)")
    ap.add_argument("--baseline-src", help="the src folder of another dmvsnet checkout (e.g. an older "
                    "commit): also timed, and its accuracy and completeness compared with this one's")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--json", help="also write the results here")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_dtu_eval_"))
    gt = tmp / "gt"
    bb = write_scan(gt)
    shim = tmp / "shim"
    shim.mkdir()
    (shim / "open3d.py").write_text(OPEN3D_SHIM)
    rows = []
    for points in args.points:
        for share in args.outliers:
            cloud = tmp / f"cloud_{points}_{share}.ply"
            write_cloud(cloud, points, share, bb, seed=points + int(share * 1000))
            cache = tmp / "cache"
            if not cache.exists():
                run_dmvsnet(cloud, gt, cache=cache)  # fills the cache (and numba's): not timed
            ours = min((run_dmvsnet(cloud, gt, cache=cache) for _ in range(args.repeats)), key=lambda r: r[0])
            cold = min((run_dmvsnet(cloud, gt) for _ in range(args.repeats)), key=lambda r: r[0])
            row = {"points": points, "outliers": share, "dmvsnet_s": round(ours[0], 2),
                   "dmvsnet_no_cache_s": round(cold[0], 2), "no_cache_difference":
                   max(abs(cold[1] - ours[1]), abs(cold[2] - ours[2])),
                   "dmvsnet_accuracy": ours[1], "dmvsnet_completeness": ours[2]}
            if args.baseline_src:
                base = min((run_dmvsnet(cloud, gt, Path(args.baseline_src)) for _ in range(args.repeats)),
                           key=lambda r: r[0])
                row.update({"baseline_s": round(base[0], 2),
                            "baseline_max_difference": max(abs(base[1] - ours[1]), abs(base[2] - ours[2]))})
            if args.port:
                port = min((run_port(Path(args.port), cloud, gt, shim, args.port_python)
                            for _ in range(args.repeats)),
                           key=lambda r: r[0])
                row.update({"port_s": round(port[0], 2), "port_accuracy": port[1],
                            "port_completeness": port[2], "dmvsnet_vs_port": round(ours[0] / port[0], 3),
                            "no_cache_vs_port": round(cold[0] / port[0], 3)})
            rows.append(row)
            print(json.dumps(row), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
