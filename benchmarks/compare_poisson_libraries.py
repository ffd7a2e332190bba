"""Open3D's and PyMeshLab's screened Poisson on the same oriented cloud: time, and the DTU scores of
each mesh trimmed alike (why dmvsnet.mesh uses Open3D: src/dmvsnet/mesh/poisson.py).

    pip install pymeshlab   # GPL-3: for this comparison only, never a dependency of dmvsnet
    python benchmarks/compare_poisson_libraries.py demo_out [--depth 9] [--threads 2]

The cloud is the demo's, fused again (with normals); both solves get the same depth, screening
(point weight 2, Open3D's default) and threads; both meshes are trimmed 2 mm from the points and
sampled and scored as benchmarks/bench_mesh.py does.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_mesh import sampled  # noqa: E402
from dmvsnet.evaluation.dtu import evaluate_dtu_points  # noqa: E402
from dmvsnet.evaluation.dtu_assets import load_dtu_assets  # noqa: E402
from dmvsnet.fusion import fuse_scene  # noqa: E402
from dmvsnet.mesh import Mesh, MeshOptions  # noqa: E402
from dmvsnet.mesh.poisson import poisson_surface  # noqa: E402
from dmvsnet.mesh.support import keep_faces  # noqa: E402
from dmvsnet.pipeline.demo import DemoOptions  # noqa: E402

POINT_WEIGHT, TRIM_MM = 2.0, 2.0


def pymeshlab_surface(points, normals, depth, threads):
    import pymeshlab

    meshes = pymeshlab.MeshSet()
    meshes.add_mesh(pymeshlab.Mesh(vertex_matrix=points, v_normals_matrix=normals))
    meshes.generate_surface_reconstruction_screened_poisson(depth=depth, pointweight=POINT_WEIGHT,
                                                            threads=threads)
    return meshes.current_mesh().vertex_matrix(), meshes.current_mesh().face_matrix()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("demo_out", type=Path, help="a `dmvsnet demo` output folder")
    parser.add_argument("--depth", type=int, default=9, help="Poisson depth (default 9)")
    parser.add_argument("--threads", type=int, default=2, help="threads (default 2)")
    args = parser.parse_args()
    from scipy.spatial import cKDTree

    demo = args.demo_out
    cloud = fuse_scene(demo / "data/scan1/pair.txt", demo / "depths/scan1", None, DemoOptions().fusion,
                       progress=False).cloud
    assets, tree = load_dtu_assets(demo / "data", 1), cKDTree(cloud.points)
    options = MeshOptions(depth=args.depth, point_weight=POINT_WEIGHT, threads=args.threads)

    def open3d_surface():
        surface = poisson_surface(cloud.points, cloud.normals, options)
        return surface.vertices, surface.faces

    solvers = {"open3d": open3d_surface,
               "pymeshlab": lambda: pymeshlab_surface(cloud.points, cloud.normals, args.depth, args.threads)}
    for name, solve in solvers.items():
        t = time.perf_counter()
        vertices, faces = solve()
        seconds = time.perf_counter() - t
        distance = tree.query(vertices, workers=args.threads)[0]
        trimmed = Mesh(*keep_faces(vertices, np.asarray(faces, np.int64), distance <= TRIM_MM))
        r = evaluate_dtu_points(sampled(trimmed), assets)
        print(f"{name:9s} depth {args.depth}: {len(cloud)} points in {seconds:.1f} s, {len(faces)} faces; "
              f"trimmed at {TRIM_MM:g} mm: accuracy {r.accuracy:.3f} completeness {r.completeness:.3f} "
              f"overall {r.overall:.3f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
