"""``dmvsnet mesh`` on the demo's synthetic scene: the mesh scored with the DTU protocol beside the
cloud it came from, its topology, and the time to mesh a million points.

    python benchmarks/bench_mesh.py [--demo-out demo_out] [--depth 9 10] [--threads 2] [--json out.json]

1. The demo's scene (``dmvsnet demo``; run here into ``--demo-out`` unless it is already there) is
   fused again with the demo's settings, so the cloud carries this version's normals.
2. Normals: the median angle between the fused normals and those of the exact depth maps at the
   same pixels (:mod:`dmvsnet.fusion.normals` computed on ``depth_gt``, 1 px apart: exact depth).
3. For each ``--depth``: the cloud is meshed with ``MeshOptions`` defaults otherwise, the mesh
   sampled uniformly at one point per 0.2 x 0.2 mm (the protocol's reduction spacing, so sampling
   adds nothing the reduction would remove) and scored like the cloud; topology of the untrimmed
   Poisson surface and of the trimmed mesh.
4. A million points: the demo's depth maps fused with at least 1 consistent view and no confidence
   threshold (1.00 M points, noisier than the demo's cloud), meshed with the defaults, timed.

Targets (issue "From a phone to a mesh"): mesh overall at most 1.1x the cloud's, completeness below
the cloud's, a million points meshed in under 60 s on 2 cores. Run it on an idle machine.
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from dmvsnet.evaluation.dtu import evaluate_dtu_points  # noqa: E402
from dmvsnet.evaluation.dtu_assets import load_dtu_assets  # noqa: E402
from dmvsnet.fusion import FusionOptions, fuse_scene  # noqa: E402
from dmvsnet.mesh import MeshOptions, mesh_cloud  # noqa: E402
from dmvsnet.mesh.poisson import poisson_surface  # noqa: E402
from dmvsnet.mesh.topology import topology  # noqa: E402
from dmvsnet.pipeline.demo import DemoOptions, run_demo  # noqa: E402

SAMPLE_SPACING = 0.2  # mm, the protocol's reduction spacing


def _scores(result) -> dict:
    return {"accuracy": result.accuracy, "completeness": result.completeness, "overall": result.overall}


def normal_errors(demo: Path, fusion: FusionOptions) -> dict:
    """Angles (degrees) between fused normals and the exact depth maps' normals, over all views."""
    import torch

    from dmvsnet.fusion.round_trip import lift_pixels
    from dmvsnet.fusion.fuse import check_scene, fuse_reference, normal_depth
    from dmvsnet.fusion.normals import depth_normals
    from dmvsnet.fusion.views import ViewStore
    from dmvsnet.io import read_pfm

    store = ViewStore(demo / "depths/scan1")
    angles = []
    for pair in check_scene(demo / "data/scan1/pair.txt", demo / "depths/scan1"):
        ref = store[pair.ref]
        with torch.no_grad():
            fused = fuse_reference(ref, [store[s] for s in pair.srcs[:fusion.max_src_views or None]], fusion)
        c2w = np.linalg.inv(np.asarray(ref.extrinsic, np.float64))
        m = np.c_[c2w[:3, :3] @ np.linalg.inv(np.asarray(ref.intrinsic, np.float64)), c2w[:3, 3]]
        points = lift_pixels(fused.kept, ref.depth.shape[1], fused.depth[fused.geo], m)
        gt = read_pfm(demo / f"data/scan1/depth_gt/{pair.ref:08d}.pfm")
        exact = depth_normals(fused.kept, gt, m, c2w[:3, 3], points, step=1)
        ours = depth_normals(fused.kept, normal_depth(ref, fused), m, c2w[:3, 3], points)
        seen = gt.reshape(-1)[fused.kept] > 0
        angles.append(np.degrees(np.arccos(np.clip((ours * exact).sum(1), -1, 1)))[seen])
    a = np.concatenate(angles)
    return {"median_deg": float(np.median(a)), "mean_deg": float(a.mean()),
            "within_30deg": float((a < 30).mean())}


def sampled(mesh, seed: int = 0) -> np.ndarray:
    """Points on the mesh, uniform by area, one per SAMPLE_SPACING squared."""
    import trimesh

    surface = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    count = int(np.ceil(surface.area / SAMPLE_SPACING ** 2))
    return trimesh.sample.sample_surface(surface, count, seed=seed)[0]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--demo-out", type=Path, default=ROOT / "demo_out", help="the demo's folder")
    parser.add_argument("--depth", type=int, nargs="+", default=[MeshOptions.depth], help="Poisson depths")
    parser.add_argument("--threads", type=int, default=2, help="threads for meshing (default 2)")
    parser.add_argument("--json", type=Path, help="write the figures here")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    demo, out = args.demo_out, {}
    if not (demo / "depths/scan1/depth_est").is_dir():
        run_demo(demo, DemoOptions(), progress=False)
    demo_fusion = DemoOptions().fusion
    assets = load_dtu_assets(demo / "data", 1)
    scene = (demo / "data/scan1/pair.txt", demo / "depths/scan1")
    cloud = fuse_scene(*scene, None, demo_fusion, progress=False).cloud
    out["cloud"] = {"points": len(cloud), **_scores(evaluate_dtu_points(cloud.points, assets))}
    out["normals"] = normal_errors(demo, demo_fusion)
    out["meshes"] = []
    for depth in args.depth:
        options = MeshOptions(depth=depth, threads=args.threads)
        t = time.perf_counter()
        mesh = mesh_cloud(cloud, options)
        seconds = time.perf_counter() - t
        samples = sampled(mesh)
        closed = poisson_surface(cloud.points, cloud.normals, options)
        out["meshes"].append({"depth": depth, "seconds": seconds, "faces": len(mesh.faces),
                              "samples": len(samples), **_scores(evaluate_dtu_points(samples, assets)),
                              "untrimmed": topology(closed.vertices, closed.faces),
                              "trimmed": topology(mesh.vertices, mesh.faces)})
    big = fuse_scene(*scene, None, FusionOptions.dtu(min_views=1, conf=(0.0, 0.0, 0.0)), progress=False).cloud
    t = time.perf_counter()
    mesh = mesh_cloud(big, MeshOptions(threads=args.threads))
    out["million"] = {"points": len(big), "seconds": time.perf_counter() - t, "faces": len(mesh.faces),
                      "poisson_s": mesh.stats["poisson_s"]}

    c = out["cloud"]
    print(f"normals: median {out['normals']['median_deg']:.1f} deg, mean {out['normals']['mean_deg']:.1f}, "
          f"{100 * out['normals']['within_30deg']:.1f} % within 30 deg of the exact depth maps' normals")
    print(f"cloud      {c['points']:>9} points  acc {c['accuracy']:.3f}  comp {c['completeness']:.3f}  "
          f"overall {c['overall']:.3f} mm")
    for m in out["meshes"]:
        print(f"mesh d{m['depth']:<2}  {m['faces']:>9} faces   acc {m['accuracy']:.3f}  "
              f"comp {m['completeness']:.3f}  "
              f"overall {m['overall']:.3f} mm  ({m['overall'] / c['overall']:.2f}x; target <= 1.10x, "
              f"completeness {'better' if m['completeness'] < c['completeness'] else 'NOT better'}), "
              f"{m['seconds']:.1f} s; untrimmed {m['untrimmed']}, trimmed {m['trimmed']}")
    b = out["million"]
    print(f"{b['points']} points meshed in {b['seconds']:.1f} s ({b['poisson_s']:.1f} s Poisson) on "
          f"{args.threads} threads: {b['faces']} faces (target < 60 s)")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
