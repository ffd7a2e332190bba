"""Speed of the DTU protocol's greedy 0.2 mm reduction: dmvsnet's compiled reduction vs per-point
Python loops.

    python benchmarks/bench_dtu_downsample.py [--points 2000000] [--side 200] [--repeats 3]
        [--loops optimised matlab] [--json results.json]

The cloud imitates a fused DTU cloud: ``--points`` points spread uniformly over a wavy surface of
``--side`` x ``--side`` mm (10 mm amplitude) with 0.05 mm noise along z; 2 M points on 200 mm give
about 50 points per mm^2, a reduction factor near 3.7.

Implementations (all give the identical mask, which is checked):

* ``reduce_points``: :func:`dmvsnet.evaluation.downsample.reduce_points` (best of ``--repeats`` runs,
  so the one-off load of its compiled code is not counted; it uses every core numba is given);
* ``optimised`` loop: :func:`~dmvsnet.evaluation.downsample.reduce_points_loop`, one KD-tree ball query
  per point that is still kept when visited (the fastest plain loop);
* ``matlab`` loop: a line-by-line port of the official ``reducePts_haa`` (ball queries for every point
  in one call, then the per-point loop).

Every time includes building the KD-tree or grid. The loops run once each, over the whole cloud. Both
wall and CPU time of this process are reported: the loops are single-threaded, reduce_points is not,
so the wall ratio is what a user waits for and the CPU ratio is the work saved.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from dmvsnet.evaluation.downsample import reduce_points, reduce_points_loop, visiting_order  # noqa: E402

RADIUS = 0.2


def make_cloud(points: int, side: float, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    xy = rng.random((points, 2)) * side
    z = 10 * np.sin(xy[:, 0] / 20) * np.cos(xy[:, 1] / 30) + rng.normal(0, 0.05, points)
    return np.c_[xy, z]


def matlab_port(points: np.ndarray, order: np.ndarray) -> np.ndarray:
    """``reducePts_haa`` as written: range search for all points (in visiting order), then the loop."""
    keep = np.ones(len(points), dtype=bool)
    neighbours = cKDTree(points).query_ball_point(points[order], RADIUS)
    for i, point in enumerate(order):
        if keep[point]:
            keep[neighbours[i]] = False
            keep[point] = True
    return keep


def timed(fn, *args):
    """``((wall, cpu) seconds, result)``."""
    t, c = time.perf_counter(), time.process_time()
    out = fn(*args)
    return (time.perf_counter() - t, time.process_time() - c), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=2_000_000)
    ap.add_argument("--side", type=float, default=200.0, help="surface side in mm (density)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--loops", nargs="*", default=["optimised", "matlab"], choices=["optimised", "matlab"])
    ap.add_argument("--json", type=Path, help="also write the results here")
    args = ap.parse_args()
    points = make_cloud(args.points, args.side)
    order = visiting_order(len(points), 0)
    times = []
    for _ in range(args.repeats):
        t, fast = timed(reduce_points, points, RADIUS, order)
        times.append(t)
    wall, cpu = min(t[0] for t in times), min(t[1] for t in times)
    results = {"points": args.points, "side_mm": args.side, "kept": int(fast.sum()),
               "reduce_points_wall_s": wall, "reduce_points_cpu_s": cpu, "reduce_points_runs": times}
    factor = args.points / fast.sum()
    print(f"{args.points} points on {args.side:g} mm: kept {fast.sum()} (factor {factor:.2f})")
    print(f"reduce_points   wall {wall:7.2f} s  cpu {cpu:7.2f} s  (best of {args.repeats})", flush=True)
    loops = {"optimised": reduce_points_loop, "matlab": matlab_port}
    for name in args.loops:
        fn = loops[name]
        (t, c), mask = timed(fn, points, RADIUS, order) if name == "optimised" else timed(fn, points, order)
        same = bool(np.array_equal(mask, fast))
        results.update({f"{name}_loop_wall_s": t, f"{name}_loop_cpu_s": c, f"{name}_loop_identical": same})
        print(f"{name + ' loop':15s} wall {t:7.2f} s  cpu {c:7.2f} s  identical mask: {same}  "
              f"ratio wall x{t / wall:.1f}, cpu x{c / cpu:.1f}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
