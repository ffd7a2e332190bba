"""``dmvsnet mesh``: a fused point cloud -> a trimmed, coloured surface mesh (PLY, glb)."""
from __future__ import annotations

import argparse
import logging

from dmvsnet.cli.argtypes import non_negative_int, positive_int

logger = logging.getLogger(__name__)

# MeshOptions' defaults, spelled out so that --help loads neither it nor Open3D (a test compares them)
DEFAULTS = {"depth": 9, "point_weight": 100.0, "trim_cells": 4.0, "density_quantile": 0.0}


def register(sub) -> None:
    p = sub.add_parser(
        "mesh", help="a fused cloud -> a trimmed, coloured surface mesh (screened Poisson; PLY, glb)",
        description="Screened Poisson surface reconstruction of a PLY point cloud (Open3D), trimmed where "
                    "no point supports the surface, optionally decimated, vertex colours from the nearest "
                    "point. Clouds from `dmvsnet fuse` carry normals facing their cameras; a cloud without "
                    "normals gets them estimated (oriented consistently, the side guessed). docs/mesh.md")
    p.add_argument("cloud", metavar="CLOUD.ply", help="point cloud (PLY with a vertex element)")
    p.add_argument("--out", action="append", required=True, metavar="MESH",
                   help="mesh file, .ply or .glb (binary glTF: browsers and Blender open it); repeat for "
                        "both")
    p.add_argument("--faces", type=positive_int, metavar="N",
                   help="decimate to at most N faces (default: keep all)")
    p.add_argument("--depth", type=positive_int, default=DEFAULTS["depth"],
                   help=f"Poisson octree depth: at most 2^depth cells along the cloud's extent "
                        f"(default {DEFAULTS['depth']}; each step up about 3x the time)")
    p.add_argument("--point-weight", type=float, default=DEFAULTS["point_weight"],
                   help=f"screening: how strongly the surface keeps to the points (default "
                        f"{DEFAULTS['point_weight']:g}; 0: plain Poisson)")
    p.add_argument("--trim-cells", type=float, default=DEFAULTS["trim_cells"],
                   help=f"remove faces farther than this many octree cells from every point (default "
                        f"{DEFAULTS['trim_cells']:g}; 0: off)")
    p.add_argument("--density-quantile", type=float, default=DEFAULTS["density_quantile"],
                   help="also remove vertices whose Poisson density is below this quantile, e.g. 0.05 "
                        "(default 0: off)")
    p.add_argument("--threads", type=non_negative_int, default=0, help="CPU threads (default 0: all cores)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dmvsnet.mesh import MeshOptions, mesh_file

    options = MeshOptions(depth=args.depth, point_weight=args.point_weight, trim_cells=args.trim_cells,
                          density_quantile=args.density_quantile, faces=args.faces, threads=args.threads)
    mesh = mesh_file(args.cloud, args.out, options)
    print(f"{args.cloud}: {len(mesh.faces)} faces, {len(mesh.vertices)} vertices -> {', '.join(args.out)}")
    return 0
