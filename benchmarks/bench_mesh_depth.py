"""Which Poisson depth suits a cloud of a given density: the demo's cloud and random shares of it,
meshed at several depths, each mesh scored with the DTU protocol beside its cloud.

    python benchmarks/bench_mesh_depth.py [--demo-out demo_out] [--keep-every 1 4 16 64]
        [--depth 7 8 9 10] [--threads 1]

For each ``--keep-every K``: a random 1/K of the points of ``DEMO_OUT/report/scan1.ply`` (``dmvsnet demo``'s
cloud, with its normals; the demo is run into ``--demo-out`` if it is not there), scored as a cloud;
then meshed at each ``--depth`` with ``MeshOptions``' other defaults and scored as ``bench_mesh.py``
scores a mesh (sampled at one point per 0.2 x 0.2 mm). Beside each depth: the points per occupied
finest cell (:func:`dmvsnet.mesh.depth_choice.cell_occupancy`), and the depth ``choose_depth`` takes
with ``MeshOptions``' ``cell_points`` and no cap.
"""
from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

from bench_mesh import _scores, sampled  # (benchmarks/ is on the path of a script run from it)

from dmvsnet.evaluation.dtu import evaluate_dtu_points
from dmvsnet.evaluation.dtu_assets import load_dtu_assets
from dmvsnet.io import read_ply
from dmvsnet.io.ply import PointCloud
from dmvsnet.mesh import MeshOptions, mesh_cloud
from dmvsnet.mesh.depth_choice import cell_occupancy, choose_depth
from dmvsnet.pipeline.demo import DemoOptions, run_demo

ROOT = Path(__file__).resolve().parents[1]


def thinned(cloud: PointCloud, keep_every: int, seed: int = 0) -> PointCloud:
    """A random 1/``keep_every`` of ``cloud``'s points (in their order), with their colours and normals."""
    if keep_every == 1:
        return cloud
    index = np.sort(np.random.default_rng(seed).permutation(len(cloud))[::keep_every])
    return PointCloud(cloud.points[index], None if cloud.colors is None else cloud.colors[index],
                      cloud.normals[index])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--demo-out", type=Path, default=ROOT / "demo_out", help="the demo's folder")
    p.add_argument("--keep-every", type=int, nargs="+", default=[1, 4, 16, 64], help="shares of the points")
    p.add_argument("--depth", type=int, nargs="+", default=[7, 8, 9, 10], help="Poisson depths")
    p.add_argument("--threads", type=int, default=1, help="threads for meshing (default 1)")
    args = p.parse_args()
    logging.basicConfig(level=logging.WARNING)
    demo = args.demo_out
    if not (demo / "report/scan1.ply").is_file():
        run_demo(demo, DemoOptions(), progress=False)
    assets = load_dtu_assets(demo / "data", 1)
    full = read_ply(demo / "report/scan1.ply")
    cell_points = MeshOptions().cell_points
    for keep in args.keep_every:
        cloud = thinned(full, keep)
        c = _scores(evaluate_dtu_points(cloud.points, assets))
        chosen = choose_depth(cloud.points, cell_points, 13)
        print(f"1/{keep}: {len(cloud):,} points, cloud overall {c['overall']:.3f} mm (accuracy "
              f"{c['accuracy']:.3f}, completeness {c['completeness']:.3f}); chosen depth {chosen}",
              flush=True)
        for depth in args.depth:
            t = time.perf_counter()
            mesh = mesh_cloud(cloud, MeshOptions(depth=depth, threads=args.threads))
            seconds = time.perf_counter() - t
            m = _scores(evaluate_dtu_points(sampled(mesh), assets))
            print(f"  depth {depth:>2}: {cell_occupancy(cloud.points, depth):6.2f} points per cell, "
                  f"{len(mesh.faces):>9,} faces, {seconds:6.1f} s, overall {m['overall']:.3f} mm "
                  f"({m['overall'] / c['overall']:.2f}x), accuracy {m['accuracy']:.3f}, completeness "
                  f"{m['completeness']:.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
