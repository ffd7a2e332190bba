"""``dmvsnet fuse``: fuse predicted depth maps into one point cloud per scene."""
from __future__ import annotations

import argparse
import glob
import logging
from pathlib import Path

from dmvsnet.device import DEVICE_CHOICES, torch_device
from dmvsnet.errors import DMVSNetError
from dmvsnet.fusion import FUSION_PRESETS, fuse_scene
from dmvsnet.fusion.fuse import check_scene
from dmvsnet.fusion.options import BACKENDS, METHODS
from dmvsnet.cli.argtypes import output_folder
from dmvsnet.io.atomic import check_name_length, temp_affixes

logger = logging.getLogger(__name__)


def register(sub) -> None:
    p = sub.add_parser("fuse", help="fuse depth maps into point clouds (PLY_DIR/SCENE.ply)")
    p.add_argument("--data", required=True, help="input scenes root (for each SCENE/pair.txt)")
    p.add_argument("--depths", required=True, help="output folder of `dmvsnet predict`")
    p.add_argument("--scenes", nargs="*", help="scene names (default: every predicted scene)")
    p.add_argument("--out", type=output_folder, required=True, help="folder for SCENE.ply")
    p.add_argument("--preset", choices=sorted(FUSION_PRESETS), default="dtu",
                   help="dtu: vanilla, conf 0.3, 5 views; dtu-dynamic; tanks: dynamic, per-scene conf")
    p.add_argument("--method", choices=METHODS, help="consistency check (preset)")
    p.add_argument("--conf", type=float, nargs="+", metavar="C",
                   help="confidence threshold, or three (stage 1, stage 2, final)")
    p.add_argument("--min-views", type=int, help="consistent source views needed (vanilla; preset: 5)")
    p.add_argument("--device", default="cpu", help=f"{DEVICE_CHOICES} for the torch backend (default: cpu)")
    p.add_argument("--backend", choices=list(BACKENDS), default="auto",
                   help="auto: the compiled loop on CPU, torch on other devices")
    p.set_defaults(func=run)


def _pair_path(data: Path, scene: str) -> Path:
    for candidate in (data / scene / "pair.txt", data / "pair.txt"):
        if candidate.exists():
            return candidate
    raise DMVSNetError(f"{data / scene}: no pair.txt for scene {scene}")


def run(args: argparse.Namespace) -> int:
    torch_device(args.device, "--device")  # a device this machine lacks is refused before any scene is read
    opts = FUSION_PRESETS[args.preset](device=args.device, backend=args.backend)
    if args.method:
        opts = opts.with_(method=args.method)
    if args.conf:
        if len(args.conf) not in (1, 3):
            raise DMVSNetError("--conf takes one threshold or three (stage 1, stage 2, final)")
        conf = (0.0, 0.0, args.conf[0]) if len(args.conf) == 1 else tuple(args.conf)
        opts = opts.with_(conf=conf, per_scene_conf=False)
    if args.min_views is not None:
        opts = opts.with_(min_views=args.min_views)
    data, depths, out = Path(args.data), Path(args.depths), Path(args.out)
    scenes = args.scenes or sorted(d.name for d in depths.iterdir() if (d / "depth_est").is_dir()) \
        if depths.is_dir() else []
    if not scenes:
        raise DMVSNetError(f"{depths}: no predicted scenes (folders with depth_est/)")
    pairs = {s: _pair_path(data, s) for s in scenes}  # validate every scene before writing anything
    for scene in scenes:
        check_name_length(out / f"{scene}.ply")
    checked = {s: check_scene(pairs[s], depths / s) for s in scenes}
    for scene in scenes:  # hidden temporaries of an interrupted run (atomic writes never finished)
        prefix, suffix = temp_affixes(out, scene, ".tmp.ply")  # as the writer names them
        for leftover in out.glob(f"{glob.escape(prefix)}*{suffix}") if out.is_dir() else []:
            leftover.unlink()
            logger.info("removed %s, left by an interrupted run", leftover)
    for scene in scenes:
        res = fuse_scene(pairs[scene], depths / scene, out / f"{scene}.ply", opts, pairs=checked[scene])
        print(f"{scene}: {len(res.cloud)} points -> {out / (scene + '.ply')}")
    return 0
