"""``dmvsnet experiment {depth-geometry,interpolation}``: the paper's depth-geometry study (Table 1) and
the expected interpolation errors of Appendix A."""
from __future__ import annotations

from pathlib import Path

from dmvsnet.errors import DMVSNetError
from dmvsnet.cli.results import add_output_args, emit


def run_depth_geometry(args) -> int:
    from dmvsnet.evaluation.dtu import scan_id_from_name
    from dmvsnet.evaluation.dtu_assets import load_dtu_assets
    from dmvsnet.experiments.depth_geometry import (DepthGeometryOptions, ErrorModel, load_geometry_scene,
                                                    plot_depth_geometry, run_depth_geometry)
    from dmvsnet.fusion import FUSION_PRESETS
    if (args.pred is None) == (args.sigma is None):
        raise DMVSNetError("give either --pred (estimated depth maps) or --sigma (synthetic error model)")
    scan = args.scan if args.scan is not None else scan_id_from_name(args.scene)
    if scan is None:
        raise DMVSNetError(f"{args.scene}: cannot tell the DTU scan number from the folder name; pass --scan")
    assets = load_dtu_assets(args.gt_root, scan)
    pred = args.pred / args.scene.name if args.pred is not None and (args.pred / args.scene.name).is_dir() \
        else args.pred
    scene = load_geometry_scene(args.scene, args.depth_root, pred)
    model = ErrorModel(args.model, args.sigma, args.seed) if args.sigma is not None else None
    if args.preset not in FUSION_PRESETS:
        raise DMVSNetError(f"unknown fusion preset {args.preset!r}; "
                           f"choose from {', '.join(sorted(FUSION_PRESETS))}")
    fusion = FUSION_PRESETS[args.preset]()
    if args.min_views is not None:
        fusion = fusion.with_(min_views=args.min_views)
    options = DepthGeometryOptions(fusion=fusion, saddle_phase=args.saddle_phase)
    results = run_depth_geometry(scene, assets, options, model, args.clouds)
    if args.plot:
        plot_depth_geometry(args.plot, results)
    emit(args, [r.row() for r in results], extra={"scene": scene.name, "scan": scan,
                                             "error_model": vars(model) if model else "estimates"})
    return 0


def run_interpolation(args) -> int:
    from dmvsnet.experiments.interpolation import interpolation_experiment
    extra = {"custom": args.corners} if args.corners else None
    emit(args, [r.row() for r in interpolation_experiment(extra, args.samples)])
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("experiment", help="the paper's depth-geometry experiments",
                                   description=__doc__)
    sub = parser.add_subparsers(dest="experiment", metavar="EXPERIMENT", required=True)

    geo = sub.add_parser("depth-geometry",
                         help="Table 1: as given / one-sided / saddle with equal depth error")
    geo.add_argument("--scene", required=True, type=Path, help="scene folder (cams/, pair.txt, images/)")
    geo.add_argument("--gt-root", required=True, type=Path, help="DTU evaluation root of the scene")
    geo.add_argument("--scan", type=int, help="DTU scan number (default: from the scene name)")
    geo.add_argument("--depth-root", type=Path,
                     help="ground-truth depth root (default: the scene's parent, SCENE/depth_gt)")
    geo.add_argument("--pred", type=Path, help="predicted depth maps (OUT or OUT/SCENE with depth_est/)")
    geo.add_argument("--sigma", type=float, help="synthetic error magnitude instead of --pred (scene units)")
    geo.add_argument("--model", choices=["gaussian", "constant"], default="gaussian",
                     help="synthetic error: |N(0, sigma)| or constant sigma, random signs")
    geo.add_argument("--seed", type=int, default=0, help="seed of the sampled scenes (default 0)")
    geo.add_argument("--saddle-phase", type=int, choices=[-1, 1], default=-1,
                     help="sign of the saddle error where x%%2 == y%%2 (-1: below the truth, as eq. 6)")
    geo.add_argument("--preset", default="dtu", help="fusion preset used for all three maps")
    geo.add_argument("--min-views", type=int, help="consistent source views a pixel needs (preset: 5)")
    geo.add_argument("--clouds", type=Path, metavar="DIR", help="write the three fused clouds")
    geo.add_argument("--plot", type=Path, help="PNG bar chart of accuracy, completeness and overall")
    add_output_args(geo)
    geo.set_defaults(func=run_depth_geometry)

    interp = sub.add_parser("interpolation", help="Appendix A: expected |bilinear interpolation error|")
    interp.add_argument("--corners", type=float, nargs=4, metavar="E",
                        help="also evaluate a cell with these errors at (x,y) (x+1,y) (x,y+1) (x+1,y+1)")
    interp.add_argument("--samples", type=int, default=1000, help="integration points per axis")
    add_output_args(interp)
    interp.set_defaults(func=run_interpolation)
