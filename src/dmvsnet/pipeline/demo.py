"""``dmvsnet demo``: a seeded synthetic scene, predicted with the shipped weights, fused, evaluated
against its exact ground truth, meshed, and a self-contained HTML report."""
from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

import torch

from dmvsnet.synthetic import SynthOptions, write_dtu_test_scene
from dmvsnet.evaluation.depth_metrics import DepthStats, depth_stats
from dmvsnet.evaluation.dtu import evaluate_dtu_points
from dmvsnet.evaluation.dtu_assets import load_dtu_assets, obs_mask_path, plane_path, stl_path
from dmvsnet.fusion import FusionOptions, fuse_scene
from dmvsnet.inference import PredictOptions, predict_scene
from dmvsnet.inference.manifest import check_current, settings_of
from dmvsnet.inference.precision import check_precision
from dmvsnet.inference.runner import open_scene
from dmvsnet.inference.model import build_estimator
from dmvsnet.io import read_pfm
from dmvsnet.mesh import MeshOptions
from dmvsnet.options import Options
from dmvsnet.pipeline.mesh_step import MeshFiles, file_links, mesh_or_none
from dmvsnet.pipeline.out_folder import OutFolder, claim_out_folder
from dmvsnet.report.pages import ORANGE_BLUE_LEGEND, cloud_section, view_section
from dmvsnet.report import HtmlReport
from dmvsnet.report.cloud_viewer import scene_cameras

logger = logging.getLogger(__name__)


DEMO_MESH_DEPTH = 8


@dataclass(frozen=True)
class DemoOptions(Options):
    """views/height/width: the synthetic scene; num_views: views per prediction; precision: of the
    prediction (``fp32``, or an opt-in reduced one, see :mod:`dmvsnet.inference.precision`); mesh:
    the cloud's surface (None: none), at the octree depth chosen from the cloud but at most 8: a few
    seconds of the demo's time where ``dmvsnet mesh``'s depth 9 takes several times as long (measured
    in docs/mesh.md)."""

    PREFIX = "demo"

    views: int = 16
    height: int = 256
    width: int = 320
    seed: int = 7
    num_views: int = 5
    checkpoint: Optional[str] = None
    device: str = "cpu"
    precision: str = "fp32"
    fusion: FusionOptions = field(default_factory=lambda: FusionOptions.dtu(min_views=3))
    stl_spacing: float = 0.5
    mesh: Optional[MeshOptions] = field(
        default_factory=lambda: MeshOptions.from_points(max_depth=DEMO_MESH_DEPTH))

    def check(self) -> "DemoOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting and what it allows; return self."""
        if self.views < 2 or self.num_views < 2:
            self.fail(f"views ({self.views}) and num_views ({self.num_views}) must be at least 2")
        for name in ("height", "width"):
            value = getattr(self, name)
            if value < 64 or value % 32:
                self.fail(f"{name} must be a multiple of 32 of at least 64 (the network's scales), "
                          f"got {value}")
        self.require_positive("stl_spacing")
        self.require_device()
        check_precision(self.precision, self.device, fast=True)  # before the scene is rendered
        self.require_type("fusion", FusionOptions)
        self.require_type("mesh", (MeshOptions, type(None)))
        return self

    @classmethod
    def quick(cls, **kw) -> "DemoOptions":
        """A smaller scene for tests."""
        base = dict(views=8, height=128, width=160, stl_spacing=1.0)
        base.update(kw)
        return cls(**base)


@dataclass
class DemoResult:
    report: Path
    ply: Path
    depth: Dict[str, float]
    dtu: Dict[str, float]
    seconds: Dict[str, float]
    points: int
    mesh_files: Optional[MeshFiles] = None
    faces: int = 0


def _depth_stats(depth_scene: Path, gt_dir: Path) -> DepthStats:
    total = None
    for p in sorted((depth_scene / "depth_est").glob("*.pfm")):
        est, gt = read_pfm(p), read_pfm(gt_dir / p.name)
        s = depth_stats(est, gt, gt > 0)
        total = s if total is None else total.merge(s)
    return total


STAMP = "demo_scene.json"  # in data/: the options the scene was rendered with


def demo_paths() -> List[str]:
    """What the demo writes or deletes in its ``--out`` (relative paths): files there that are not its
    own are refused, with or without ``--overwrite``."""
    data = Path("data")
    cloud = Path("report/scan1.ply")
    return [p.as_posix() for p in (data / "scan1", data / STAMP, stl_path(data, 1), obs_mask_path(data, 1),
                                   plane_path(data, 1), Path("depths/scan1"), Path("report/index.html"),
                                   cloud, *MeshFiles.for_cloud(cloud).all())]


def _stamped(stamp: Path) -> Optional[Dict]:
    try:
        return json.loads(stamp.read_text())
    except (OSError, ValueError):
        return None  # missing or unreadable: the scene is rendered again


def run_demo(out: Path, options: DemoOptions, progress: bool = True, overwrite: bool = False) -> DemoResult:
    """Render, predict, fuse, evaluate and report into ``out``, holding its lock throughout.

    A rerun reuses (or, with other options, replaces) the files an earlier demo wrote there, and
    nothing else: a folder that holds other files is refused before any work unless ``overwrite``,
    and with it those files are left as they are (:mod:`~dmvsnet.pipeline.out_folder`).
    """
    out = Path(out)
    with claim_out_folder(out, "demo", ("data", "depths", "report"), protected=demo_paths(),
                          tolerate=overwrite) as folder:
        return _run(folder, options, progress)


def _run(folder: OutFolder, options: DemoOptions, progress: bool) -> DemoResult:
    out = folder.root
    data, depths, report_dir = out / "data", out / "depths", out / "report"
    seconds: Dict[str, float] = {}

    t = time.perf_counter()
    logger.info("1/6 rendering a synthetic scene (%d views, %dx%d, seed %d)", options.views, options.width,
                options.height, options.seed)
    synth = SynthOptions.dtu(height=options.height, width=options.width, num_views=options.views,
                             stl_spacing=options.stl_spacing)
    # a scene rendered with other options is rendered again (its depth maps with it)
    key = {"views": options.views, "height": options.height, "width": options.width, "seed": options.seed,
           "stl_spacing": options.stl_spacing}
    stamp = data / STAMP
    if not (data / "scan1").exists() or _stamped(stamp) != key:
        # the claim refused others' files where the scene goes: what is removed is the demo's own
        removed = folder.remove_owned("data") + folder.remove_owned("depths")
        if removed:
            logger.info("%s: removed the %d files of the scene rendered before", out, removed)
        write_dtu_test_scene(data, synth, seed=options.seed)
        stamp.write_text(json.dumps(key))
    scan_dir = data / "scan1"
    folder.record()  # after each long stage: a run killed later still finds these files its own
    seconds["render"] = time.perf_counter() - t

    t = time.perf_counter()
    logger.info("2/6 predicting depth maps")
    device = torch.device(options.device)
    # the scene's size is the user's choice, and its depth is judged at that size
    popts = PredictOptions.synthetic(num_views=options.num_views, max_h=options.height, max_w=options.width,
                                     size_from_weights=False, device=options.device,
                                     precision=options.precision).check()
    estimator, popts = build_estimator(options.checkpoint, popts, device, prefer_stored=True)
    # depth maps of other weights or settings are redone, not reported
    current = check_current(depths / "scan1", settings_of(popts, open_scene(scan_dir, popts).size),
                            overwrite=True)
    predict_scene(estimator, scan_dir, depths, popts.with_(overwrite=not current), progress=progress)
    folder.record()
    seconds["predict"] = time.perf_counter() - t

    t = time.perf_counter()
    logger.info("3/6 fusing")
    ply = report_dir / "scan1.ply"
    fused = fuse_scene(scan_dir / "pair.txt", depths / "scan1", ply, options.fusion, progress=progress)
    seconds["fuse"] = time.perf_counter() - t

    t = time.perf_counter()
    logger.info("4/6 evaluating against the ground truth")
    stats = _depth_stats(depths / "scan1", scan_dir / "depth_gt")
    dtu = evaluate_dtu_points(fused.cloud.points, load_dtu_assets(data, 1), source=ply)
    seconds["evaluate"] = time.perf_counter() - t

    meshed = mesh_or_none(fused.cloud, MeshFiles.for_cloud(ply), options.mesh, seconds, "5/6")

    t = time.perf_counter()
    logger.info("6/6 writing the report")
    depth_row = {"depth error (mm)": stats.mean_abs_error, "< 2 mm": stats.share_under(2.0),
                 "< 4 mm": stats.share_under(4.0), "< 8 mm": stats.share_under(8.0),
                 "saddle-cell ratio": stats.saddle_ratio, "one-sided ratio": stats.one_sided_ratio}
    dtu_row = {"accuracy (mm)": dtu.accuracy, "completeness (mm)": dtu.completeness,
               "overall (mm)": dtu.overall, "points": len(fused.cloud),
               "after 0.2 mm reduction": dtu.num_reduced}
    _write_report(report_dir, depths / "scan1", scan_dir, fused.cloud, depth_row, dtu_row, options, seconds,
                  meshed)
    seconds["report"] = time.perf_counter() - t
    return DemoResult(report_dir / "index.html", ply, depth_row, dtu_row, seconds, len(fused.cloud),
                      meshed.files if meshed else None, len(meshed.mesh.faces) if meshed else 0)


def _write_report(report_dir: Path, depth_scene: Path, scan_dir: Path, cloud, depth_row, dtu_row,
                  options: DemoOptions, seconds, meshed) -> None:
    r = HtmlReport("DMVSNet demo: dual depths with saddle-shaped cells")
    r.text("A synthetic scene with exact ground truth, rendered by dmvsnet synth, reconstructed with the "
           "network: two depths per pixel, combined by the checkerboard selection (minimum where x%2 == y%2, "
           "maximum elsewhere) so that the depth map oscillates around the surface, then fused into a point "
           "cloud and evaluated with the DTU protocol.")
    weights = options.checkpoint or "the weights shipped with dmvsnet (trained on synthetic scenes only)"
    r.text(f"{options.views} views of {options.width}x{options.height}, {options.num_views} views per "
           f"prediction, weights: {weights}; fusion: {options.fusion.method}, confidence > "
           f"{options.fusion.conf[2]}, at least {options.fusion.min_views} consistent views.", note=True)
    r.heading("Depth maps")
    r.raw(ORANGE_BLUE_LEGEND)
    n = len(list((depth_scene / "depth_est").glob("*.pfm")))
    view_section(r, depth_scene, sorted({0, n // 2, n - 1}), scan_dir / "depth_gt", unit="mm")
    r.heading("Depth-map numbers (all views)")
    r.table([depth_row])
    r.text("The saddle-cell ratio is the share of 2x2 pixel cells whose errors alternate in sign like a "
           "checkerboard; one-sided cells have all four errors on one side of the surface. Bilinear "
           "interpolation inside a saddle cell has a quarter of the expected error of a one-sided cell "
           "(paper Appendix A), which is what fusion profits from.", note=True)
    r.heading("Fused point cloud (DTU protocol)" + (" and surface mesh" if meshed is not None else ""))
    r.table([dtu_row])
    if meshed is not None:
        r.text(f"Surface mesh: {meshed.describe()} `dmvsnet mesh` meshes at depth 9 by default: finer, "
               "about four times the time (docs/mesh.md).")
    cloud_section(r, cloud, scene_cameras(scan_dir), mesh=meshed.mesh if meshed is not None else None)
    files = "" if meshed is None else f"; the surface: {file_links([meshed.files.ply, meshed.files.glb])}"
    r.raw(f'<p>The cloud itself: <a href="scan1.ply">scan1.ply</a> (binary PLY with colours){files}.</p>')
    r.heading("Time")
    r.table([{f"{k} (s)": v for k, v in seconds.items()}], digits=1)
    r.write(report_dir / "index.html")


__all__ = ["DemoOptions", "DemoResult", "run_demo"]
