"""``dmvsnet demo``: see DMVSNet work in one command (synthetic scene -> depth -> cloud -> mesh ->
report)."""
from __future__ import annotations

import argparse

from dmvsnet.cli.common import add_device_arg, resolve_device
from dmvsnet.cli.argtypes import output_folder
from dmvsnet.inference.precision import PRECISIONS


def register(sub) -> None:
    p = sub.add_parser("demo",
                       help="render a synthetic scene, reconstruct it, evaluate, write an HTML report")
    p.add_argument("--out", type=output_folder, default="demo_out", help="output folder (default: demo_out)")
    p.add_argument("--overwrite", action="store_true",
                   help="write into an --out that holds other files, leaving them as they are (without it "
                        "such a folder is refused); the demo replaces only files it wrote itself")
    p.add_argument("--checkpoint", help="weights (default: the shipped synthetic-trained weights)")
    p.add_argument("--views", type=int, default=16, help="views of the scene (default 16)")
    p.add_argument("--height", type=int, default=256, help="image height, a multiple of 32 (default 256)")
    p.add_argument("--width", type=int, default=320, help="image width, a multiple of 32 (default 320)")
    p.add_argument("--seed", type=int, default=7, help="scene seed (default 7)")
    p.add_argument("--precision", choices=PRECISIONS, default="fp32",
                   help="of the prediction: fp32 (default, exact) or bf16/fp16 (NOT exact; see predict)")
    p.add_argument("--no-mesh", action="store_true",
                   help="stop at the fused cloud (by default its surface is meshed, report/scan1_mesh.ply "
                        "and report/scan1.glb, and shown in the report)")
    add_device_arg(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dmvsnet.mesh import MeshOptions
    from dmvsnet.pipeline.demo import DEMO_MESH_DEPTH, DemoOptions, run_demo  # heavy: only when run

    resolve_device(args)
    mesh = None if args.no_mesh else MeshOptions.from_points(max_depth=DEMO_MESH_DEPTH, threads=args.threads)
    opts = DemoOptions(views=args.views, height=args.height, width=args.width, seed=args.seed,
                       checkpoint=args.checkpoint, device=args.device, precision=args.precision, mesh=mesh)
    print_summary(run_demo(args.out, opts, overwrite=args.overwrite))
    return 0


def print_summary(res) -> None:
    """The demo's result on the terminal (a :class:`dmvsnet.pipeline.demo.DemoResult`)."""
    total = sum(res.seconds.values())
    print("dmvsnet demo finished in {:.0f} s ({})".format(
        total, ", ".join(f"{k} {v:.0f} s" for k, v in res.seconds.items())))
    print(f"  depth error {res.depth['depth error (mm)']:.2f} mm, "
          f"{100 * res.depth['< 2 mm']:.1f}% under 2 mm, "
          f"saddle-cell ratio {res.depth['saddle-cell ratio']:.3f} "
          f"(one-sided {res.depth['one-sided ratio']:.3f})")
    print(f"  fused {res.points} points: accuracy {res.dtu['accuracy (mm)']:.3f} mm, completeness "
          f"{res.dtu['completeness (mm)']:.3f} mm, overall {res.dtu['overall (mm)']:.3f} mm")
    print(f"  report: {res.report}")
    print(f"  cloud:  {res.ply}")
    if res.mesh_files is not None:
        print(f"  mesh:   {res.mesh_files.glb} ({res.faces} faces; also {res.mesh_files.ply.name})")
