"""``dmvsnet evaluate {dtu,tanks,depth}``: point clouds with the DTU or Tanks and Temples protocol, and
depth maps against ground truth. Prints a table; ``--csv`` / ``--json`` save it."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from dmvsnet.cli.results import add_output_args, emit
from dmvsnet.report.tables import format_table, write_csv, write_json


def run_dtu(args) -> int:
    from dmvsnet.evaluation.dtu import DTUEvalOptions, evaluate_dtu, find_dtu_clouds, mean_result
    from dmvsnet.evaluation.reference_index import default_cache_dir
    options = DTUEvalOptions.dtu()
    if args.seed is not None:
        options = options.with_(seed=None if args.seed < 0 else args.seed)
    clouds = find_dtu_clouds(args.ply, args.scans)
    cache = None if args.no_cache else (args.cache or default_cache_dir())
    results = evaluate_dtu(clouds, args.gt_root, options, args.error_clouds, cache)
    rows = [r.row() for r in results]
    if len(rows) > 1:
        rows.append(mean_result(results))
    emit(args, rows, ["scan", "accuracy", "completeness", "overall", "num_points", "num_reduced"],
          {"protocol": "dtu", "options": vars(options)})
    return 0


def run_tanks(args) -> int:
    from dmvsnet.report.plots import plot_curves
    from dmvsnet.evaluation.tanks import CropVolume, TanksOptions, evaluate_tanks, read_alignment
    from dmvsnet.io.ply import read_ply
    options = TanksOptions(args.tau, args.voxel).check()
    crop = CropVolume.from_json(args.crop) if args.crop else None
    align = read_alignment(args.align) if args.align else None
    result = evaluate_tanks(read_ply(args.ply).points, read_ply(args.gt).points, options, crop, align,
                            sources=(args.ply, args.gt))
    taus = np.linspace(0, options.plot_stretch * options.tau, 201)
    p, r, f = result.curves(taus)
    if args.plot:
        plot_curves(args.plot, taus, {"precision": p, "recall": r, "F-score": f}, "distance threshold tau",
                    "share", f"{Path(args.ply).name}: F = {result.fscore:.4f} at tau = {options.tau:g}",
                    marker_x=options.tau)
    emit(args, [result.row()], extra={"curves": {"tau": taus.tolist(), "precision": p.tolist(),
                                                  "recall": r.tolist(), "fscore": f.tolist()}})
    return 0


def run_depth(args) -> int:
    from dmvsnet.evaluation.depth_eval import DepthEvalOptions, evaluate_depth_maps
    options = DepthEvalOptions(tuple(args.thresholds), args.min_confidence).check()
    result = evaluate_depth_maps(args.pred, args.gt, options, args.scenes, args.pictures)
    if args.per_view:
        print(format_table(result.view_rows()))
        print()
    rows = result.scene_rows()
    print(format_table(rows))
    if args.csv:
        write_csv(args.csv, [{"level": "view", **r} for r in result.view_rows()] +
                  [{"level": "scene", **r} for r in rows])
    if args.json:
        write_json(args.json, {"thresholds": list(options.thresholds), "views": result.view_rows(),
                               "scenes": rows})
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "evaluate", help="evaluate point clouds (DTU, Tanks and Temples) or depth maps", description=__doc__)
    sub = parser.add_subparsers(dest="protocol", metavar="PROTOCOL", required=True)

    dtu = sub.add_parser("dtu", help="the official DTU protocol (accuracy, completeness, overall in mm)")
    dtu.add_argument("--ply", required=True, type=Path,
                     help="a cloud, or a folder of clouds named mvsnet{scan:03d}_l3.ply or scan{N}.ply")
    dtu.add_argument("--scans", type=int, nargs="+", help="scan numbers (default: from the file names)")
    dtu.add_argument("--gt-root", required=True, type=Path,
                     help="DTU evaluation root holding Points/stl and ObsMask")
    dtu.add_argument("--error-clouds", type=Path, metavar="DIR",
                     help="write coloured error clouds (white->red: 0->10 mm; blue/green: not used)")
    dtu.add_argument("--seed", type=int,
                     help="visiting order of the 0.2 mm reduction (default 0; -1: file order)")
    dtu.add_argument("--cache", type=Path, metavar="DIR",
                     help="where each scan's STL search structures are kept between evaluations, about 1.3x "
                          "the STL file each (default $DMVSNET_CACHE/dtu, else ~/.cache/dmvsnet/dtu)")
    dtu.add_argument("--no-cache", action="store_true", help="build the STL's structures every time")
    add_output_args(dtu)
    dtu.set_defaults(func=run_dtu)

    tanks = sub.add_parser("tanks", help="Tanks and Temples precision, recall and F-score")
    tanks.add_argument("--ply", required=True, type=Path, help="reconstruction")
    tanks.add_argument("--gt", required=True, type=Path, help="ground-truth cloud")
    tanks.add_argument("--crop", type=Path, help="crop volume JSON (SelectionPolygonVolume)")
    tanks.add_argument("--align", type=Path, help="4x4 transform of the reconstruction into the GT frame")
    tanks.add_argument("--tau", required=True, type=float, help="distance threshold (scene units)")
    tanks.add_argument("--voxel", type=float, help="voxel size of the downsampling (default tau / 2)")
    tanks.add_argument("--plot", type=Path, help="PNG with precision/recall/F-score over tau")
    add_output_args(tanks)
    tanks.set_defaults(func=run_tanks)

    depth = sub.add_parser("depth", help="depth-map errors and saddle-shaped / one-sided cell ratios")
    depth.add_argument("--pred", required=True, type=Path, help="prediction folder OUT (OUT/SCENE/depth_est)")
    depth.add_argument("--gt", required=True, type=Path,
                       help="ground truth: ROOT/SCENE/depth_gt/*.pfm or "
                            "ROOT/Depths_raw/SCENE/depth_map_*.pfm")
    depth.add_argument("--scenes", nargs="+", help="scenes to evaluate (default: all predicted)")
    depth.add_argument("--thresholds", type=float, nargs="+", default=[2.0, 4.0, 8.0],
                       help="error thresholds in scene units (default 2 4 8 mm)")
    depth.add_argument("--min-confidence", type=float, default=0.0,
                       help="ignore pixels with confidence below this")
    depth.add_argument("--pictures", type=Path, metavar="DIR",
                       help="write depth, confidence, error and geometry PNGs per view")
    depth.add_argument("--per-view", action="store_true", help="also print the per-view table")
    add_output_args(depth)
    depth.set_defaults(func=run_depth)
