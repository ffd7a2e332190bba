"""``dmvsnet reconstruct``: photos (or a video's frames) -> camera poses (SfM) -> depth maps -> fused
cloud -> surface mesh -> report."""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Set

import torch

from dmvsnet.sfm.mapping import SfmOptions, run_sfm
from dmvsnet.options import Options
from dmvsnet.errors import DMVSNetError
from dmvsnet.fusion import FusionOptions, fuse_scene
from dmvsnet.inference import PredictOptions, predict_scene
from dmvsnet.inference.model import build_estimator
from dmvsnet.io import read_pfm
from dmvsnet.io.image_names import view_names
from dmvsnet.mesh import MeshOptions
from dmvsnet.pipeline.mesh_step import MeshFiles, file_links, mesh_or_none
from dmvsnet.pipeline.out_folder import OutFolder, claim_out_folder
from dmvsnet.pipeline.video_input import IMAGES, VideoFrames, plan_frames, put_frames
from dmvsnet.sfm.video_frames import FrameOptions
from dmvsnet.sfm.baselines import baseline_summary
from dmvsnet.report.pages import cloud_section, view_section
from dmvsnet.report import HtmlReport
from dmvsnet.report.cloud_viewer import scene_cameras

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class ReconstructOptions(Options):
    """The settings of each step; ``checkpoint``: weights (None: the shipped ones). By default the photo
    presets: :meth:`PredictOptions.photos` (the network adapted to the photos first: the shipped
    weights saw synthetic scenes only, docs/adaptation.md) and
    :meth:`FusionOptions.photos` (3 consistent views, a depth check that follows each pair's
    parallax); ``mesh``: the surface made of the cloud (None: no mesh); ``frames``: how a video's
    frames are chosen (``reconstruct(video=...)``)."""

    PREFIX = "reconstruct"

    sfm: SfmOptions = field(default_factory=SfmOptions.photos)
    predict: PredictOptions = field(default_factory=PredictOptions.photos)
    fusion: FusionOptions = field(default_factory=FusionOptions.photos)
    checkpoint: Optional[str] = None
    mesh: Optional[MeshOptions] = field(default_factory=MeshOptions.from_points)
    frames: FrameOptions = field(default_factory=FrameOptions)

    def check(self) -> "ReconstructOptions":
        """That each step's options are the right kind, and the prediction's are valid (before SfM)."""
        for name, kind in (("sfm", SfmOptions), ("predict", PredictOptions), ("fusion", FusionOptions),
                           ("frames", FrameOptions)):
            if not isinstance(getattr(self, name), kind):
                raise DMVSNetError(f"reconstruct: {name} must be a {kind.__name__}, "
                                   f"got {type(getattr(self, name)).__name__}")
        self.require_type("mesh", (MeshOptions, type(None)))
        self.predict.check()
        return self


@dataclass
class ReconstructResult:
    """What a run made; ``mesh_files`` is None without a mesh (``--no-mesh``, or a cloud that could not
    be meshed), ``frames`` the names of a video's frames used (empty for photos)."""

    scene: Path
    ply: Path
    report: Path
    points: int
    registered: int
    photos: int
    seconds: Dict[str, float]
    mesh_files: Optional[MeshFiles] = None
    faces: int = 0
    frames: List[str] = field(default_factory=list)


def reconstruct(images: Optional[Path], out: Path, options: ReconstructOptions,
                progress: bool = True, video: Optional[Path] = None) -> ReconstructResult:
    """Run the whole chain on the photos in ``images``, or on the frames chosen from ``video``;
    every step's output is kept, and a rerun skips the steps already done.

    ``out`` is locked for the whole run (a second run into it is refused). Redoing the poses
    (``options.sfm.import_options.overwrite``, or frames chosen anew) replaces ``scene/`` and
    ``depths/scene/``, and is refused where they hold files this command did not write
    (:mod:`~dmvsnet.pipeline.out_folder`); so are files of others where the frames (``images/``) and
    the mesh go. A bad video is refused before anything is written.
    """
    out = Path(out)
    frames = plan_frames(video, out, options.frames, progress) if video is not None else None
    if frames is not None:
        images = out / IMAGES
        if options.sfm.matcher == "auto":  # frames in time order: each matched with the next ones
            options = options.with_(sfm=options.sfm.with_(matcher="sequential"))
        if frames.stale and (out / "scene" / "pair.txt").exists():  # poses of other frames
            options = options.with_(sfm=options.sfm.with_(
                import_options=options.sfm.import_options.with_(overwrite=True)))
    redo = options.sfm.import_options.overwrite
    # other files in the folder are left as they are; a reused scene/ may be one `dmvsnet sfm` wrote
    protected = ["scene", "depths/scene"] if redo else []
    if options.mesh is not None:
        protected += [p.as_posix() for p in MeshFiles.for_cloud(Path("report/scene.ply")).all()]
    subtrees = ("scene", "depths", "report") + ((IMAGES,) if frames is not None else ())
    if frames is not None:
        protected.append(IMAGES)
    with claim_out_folder(out, "reconstruct", subtrees, protected=protected, tolerate=True) as folder:
        if frames is not None:
            put_frames(frames, folder, options.frames, progress)
        return _reconstruct(folder, Path(images), options, progress, frames)


def _reconstruct(folder: OutFolder, images: Path, options: ReconstructOptions,
                 progress: bool, frames: Optional[VideoFrames]) -> ReconstructResult:
    out = folder.root
    scene = out / "scene"
    seconds: Dict[str, float] = {}
    t = time.perf_counter()
    redo = options.sfm.import_options.overwrite
    if redo:  # depth maps of the old poses must not be reused; the claim made sure they are this command's
        folder.remove_owned("depths/scene")
    if (scene / "pair.txt").exists() and not redo:
        logger.info("1/5 camera poses: reusing %s", scene)
        photos = registered = len(list((scene / "images").iterdir()))
        unregistered: List[str] = []
        skipped: List[str] = []
        cameras = f"Cameras: the poses {scene} holds (reused)."
    else:
        logger.info("1/5 camera poses from %s (SfM)", images)
        sfm = run_sfm(images, scene, options.sfm)
        photos, registered = len(sfm.photos), len(sfm.photos) - len(sfm.unregistered)
        unregistered = list(sfm.unregistered)
        skipped = [f"{name} ({why})" for name, why in sfm.skipped]
        cameras = sfm.cameras_text()
        logger.info("%s", cameras)
        if sfm.unregistered:
            logger.warning("%d photo(s) did not register: %s", len(sfm.unregistered),
                           ", ".join(sfm.unregistered[:10]))
        folder.record()  # after each long stage: a run killed later still finds these files its own
    seconds["sfm"] = time.perf_counter() - t

    t = time.perf_counter()
    logger.info("2/5 depth maps")
    device = torch.device(options.predict.device)
    estimator, popts = build_estimator(options.checkpoint, options.predict, device, prefer_stored=True)
    predict_scene(estimator, scene, out / "depths", popts, progress=progress)
    folder.record()
    seconds["predict"] = time.perf_counter() - t

    t = time.perf_counter()
    logger.info("3/5 fusion")
    report_dir = out / "report"
    ply = report_dir / "scene.ply"
    fusion = options.fusion
    if fusion.min_views > registered - 1:  # e.g. a stereo pair: each view has one source
        logger.info("%d photos: a fused point needs %d consistent view(s) instead of %d", registered,
                    max(1, registered - 1), fusion.min_views)
        fusion = fusion.with_(min_views=max(1, registered - 1))
    fused = fuse_scene(scene / "pair.txt", out / "depths" / "scene", ply, fusion, progress=progress)
    seconds["fuse"] = time.perf_counter() - t

    meshed = mesh_or_none(fused.cloud, MeshFiles.for_cloud(ply), options.mesh, seconds, "4/5")

    t = time.perf_counter()
    logger.info("5/5 report")
    r = HtmlReport("dmvsnet reconstruction")
    r.text(f"{registered} of {photos} photos registered; {len(fused.cloud)} fused points "
           f"({fusion.method} check, confidence > {fusion.conf[2]}, at least "
           f"{fusion.min_views} consistent views).")
    if unregistered:
        r.text(f"Not registered ({len(unregistered)}): {', '.join(unregistered)}. COLMAP could not place "
               "them: too few feature matches with the others, or too little parallax (photos taken from "
               "the same spot); see the README on taking photos.", note=True)
    if skipped:
        r.text(f"Not read as photos ({len(skipped)}): {'; '.join(skipped)}.", note=True)
    if frames is not None:
        frames_section(r, frames, set(view_names(scene).values()))
    r.text(cameras)
    depths = out / "depths" / "scene"
    spacing = baseline_summary(scene, _depth_width(depths), depths / "depth_est")
    if spacing is not None:
        r.text(f"Spacing of the photos: neighbouring photos see the scene under a median angle of "
               f"{spacing.angle_deg:.1f} degrees ({spacing.min_angle_deg:.1f}-{spacing.max_angle_deg:.1f}); "
               f"at the depth maps' {spacing.width} px width a point moves {spacing.parallax_px:.0f} px per "
               f"unit of log depth between them.")
        if spacing.advice():
            logger.warning("%s", spacing.advice())
            r.text(spacing.advice(), note=True)
    r.heading("Depth maps")
    adapt = options.predict.adapt
    if adapt.enabled:
        r.text(f"Predicted by a copy of the network first fine-tuned on these photos for {adapt.steps} "
               "steps, without ground truth (each photo warped through the predicted depth should look "
               "like its neighbours; --adapt 0 turns this off).")
    else:
        r.text("Predicted by the network as trained, on synthetic scenes only (--adapt 0); adapting it to "
               "the photos (the default) is more accurate on real photos.", note=True)
    n = len(list((out / "depths" / "scene" / "depth_est").glob("*.pfm")))
    names = view_names(scene)
    view_section(r, out / "depths" / "scene", sorted({0, n // 2, n - 1}), names=names,
                 unit="SfM units (median depth 600)")
    r.heading("Fused point cloud" + (" and surface mesh" if meshed is not None else ""))
    if meshed is not None:
        r.text(f"Surface mesh: {meshed.describe()}")
    elif options.mesh is not None:
        r.text("No surface mesh: the cloud could not be meshed (see the log).", note=True)
    cloud_section(r, fused.cloud, scene_cameras(scene, names), mesh=meshed.mesh if meshed else None)
    mesh_files = [meshed.files.ply, meshed.files.glb] if meshed is not None else []
    r.raw(f"<p>Files: {file_links([ply] + mesh_files)}.</p>")
    labels = {"photo": "confident (share of pixels)", "geo": "consistent in enough views (share)",
              "final": "kept in the cloud (share)"}
    r.table([{"view": names.get(v, str(v)), **{labels.get(k, k): x for k, x in shares.items()}}
             for v, shares in sorted(fused.views.items())])
    seconds["report"] = time.perf_counter() - t
    r.heading("Time")
    r.table([{f"{k} (s)": v for k, v in seconds.items()}], digits=1)
    r.write(report_dir / "index.html")
    return ReconstructResult(scene, ply, report_dir / "index.html", len(fused.cloud), registered, photos,
                             seconds, meshed.files if meshed else None,
                             len(meshed.mesh.faces) if meshed else 0,
                             [c.name for c in frames.selection.chosen] if frames is not None else [])


def frames_section(r: HtmlReport, frames: VideoFrames, placed: Set[str]) -> None:
    """Which of the video's frames were used, when, how sharp, and whether SfM placed them (``placed``:
    the names of the scene's views)."""
    sel = frames.selection
    r.text(f"Frames: {sel.describe()}")
    r.table([{"frame": c.name, "time (s)": c.time, "video frame": c.index,
              "sharpness (x its neighbours')": round(c.sharpness, 2),
              "camera placed": "yes" if c.name in placed else "no"} for c in sel.chosen])


def _depth_width(depth_scene: Path) -> Optional[int]:
    """Width of a scene's predicted depth maps (None when there are none)."""
    first = next(iter(sorted((depth_scene / "depth_est").glob("*.pfm"))), None)
    return None if first is None else int(read_pfm(first).shape[1])


__all__ = ["ReconstructOptions", "ReconstructResult", "reconstruct"]
