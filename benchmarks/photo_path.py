"""Where the photo path loses: ``reconstruct`` on rendered photo sets (JPEG photos, cameras withheld)
beside the same network and fusion given the true cameras, each scored against the exact truth.

    python benchmarks/photo_path.py [--scenes 3 --seed 5150] [--size 768 1024] [--views 8]
        [--baseline 0.02 0.05] [--variant NAME ...] [--same-cameras] [--threads 2] [--keep DIR]

Each scene is a photographic synthetic scene (``dmvsnet synth --preset photo``'s generator, the
``forward`` layout: a hand-held sweep, its camera centres in a disc of ``--baseline`` times the
distance to what they look at), rendered at ``--size`` and written as photos ``000.jpg ...`` with no
cameras. Variants (``--variant``, default all):

- ``true``: the scene with its true cameras, predicted and fused as ``reconstruct`` would;
- ``sfm``: ``reconstruct`` itself (SfM, prediction, fusion);
- ``sgbm``: the classical reference the photo path is held to: OpenCV's StereoSGBM on each view and
  its pair file's first source, rectified with the true cameras, at the photos' full size
  (:func:`~dmvsnet.evaluation.rectified_sgbm.sgbm_view_depth`); depth columns only (it makes no cloud);
  ``sgbm+best`` takes for each view the source whose depth scores best against the truth;
- names with ``@WxH`` predict at most that size instead of ``reconstruct``'s 1024x768
  (``@320x256``: the size the shipped weights declare); names with
  ``+disp`` fuse with the depth check set from each pair's parallax (``FusionOptions.disparity_px``);
  ``+dyn`` with the dynamic check (D2HC-RMVSNet's, as the release fuses Tanks and Temples) instead;
  a variant that differs from one already run on the scene only in these two fuses that one's maps again;
  ``+adapt`` keeps ``reconstruct``'s default adaptation, the others run without it (``--adapt 0``);
  ``+noflow`` skips the refinement of the cameras on dense correspondences (``SfmOptions.flow_refinement``);
  ``+exif`` gives the photos the EXIF tag a phone writes, the 35 mm equivalent focal length (the true
  one, rounded to a whole millimetre as cameras store it), which COLMAP takes as its prior.

With ``--same-cameras`` every ``sfm`` variant of a scene after the first takes the first one's SfM
cameras (SfM runs differ, COLMAP's threads), so that sizes or settings are compared on one set of
cameras: ``--size 1216 1600 --same-cameras --variant sfm+disp+adapt sfm@320x256+disp+adapt ...``
gives within 2 % against the depth maps' size.

Per scene and variant: what the cameras allow (``cams<2%``: the true correspondences of the first view
with each other view triangulated with the scene's cameras, within 2 % after median scaling, the mean
over the other views; 1 for the true cameras), the first view's depth within 2 % of the truth after
scaling by its median (``first<2%``; a hole is a miss), the same over all views (``all<2%``), the share
of depth-map pixels kept in the cloud (``kept``), the depth maps' width (``width``), and the cloud
against the truth (the true depth maps lifted to points) after mapping it into the truth's frame with
the similarity of its cameras (:func:`~dmvsnet.evaluation.alignment.similarity_from_cameras`; F-score
``F(cams)``), then with that similarity refined on the surface by ICP
(:func:`~dmvsnet.evaluation.alignment.refine_similarity`, as Tanks and Temples refines its alignment):
precision, recall and F-score at tau = 0.5 % of the median true depth, the Tanks and Temples measure.
Then the mean over scenes.
"""
from __future__ import annotations

import argparse
import logging
import re
import shutil
import tempfile
import time
from pathlib import Path
from typing import Dict, Optional

import numpy as np
import torch

from dmvsnet.adaptation import AdaptOptions
from dmvsnet.evaluation.alignment import refine_similarity, similarity_from_cameras
from dmvsnet.evaluation.camera_bound import camera_limited_depth
from dmvsnet.evaluation.depth_metrics import depth_stats
from dmvsnet.evaluation.tanks import TanksOptions, evaluate_tanks
from dmvsnet.fusion import FusionOptions, fuse_scene
from dmvsnet.fusion.options import PHOTO_DISPARITY_PX
from dmvsnet.geometry.backproject import depth_to_world
from dmvsnet.inference import PredictOptions, predict_scene
from dmvsnet.inference.options import PHOTO_SIZE
from dmvsnet.inference.model import build_estimator
from dmvsnet.geometry.camera import resized_intrinsics
from dmvsnet.evaluation.rectified_sgbm import sgbm_view_depth
from dmvsnet.io import read_cam, read_image, read_pair, read_pfm, write_pfm
from dmvsnet.io.images import read_image_uint8
from dmvsnet.io.image_names import view_names
from dmvsnet.io.ply import read_ply
from dmvsnet.pipeline.reconstruct import ReconstructOptions, reconstruct
from dmvsnet.sfm.mapping import SfmOptions
from dmvsnet.synthetic.photo.dataset import scene_name, write_photo_dataset
from dmvsnet.synthetic.photo.options import PhotoOptions

VARIANTS = ("sgbm", "true", "sfm", "true@320x256", "sfm@320x256", "true+disp", "sfm+disp")
TAU = 0.005  # of the median true depth


def parse_variant(name: str) -> dict:
    flags = ("disp", "dyn", "adapt", "pinhole", "pp", "raw", "noflow", "best", "exif")
    m = re.fullmatch(r"(true|sfm|sgbm)(?:@(\d+)x(\d+))?((?:\+(?:" + "|".join(flags) + "))*)", name)
    if not m:
        raise SystemExit(f"unknown variant {name!r}: (true|sfm|sgbm)[@WxH]"
                         + "".join(f"[+{f}]" for f in flags))
    return {"cameras": m.group(1), "size": (int(m.group(3)), int(m.group(2))) if m.group(2) else None,
            **{flag: f"+{flag}" in m.group(4) for flag in flags}}


def options_for(variant: dict, disparity_px: float) -> ReconstructOptions:
    h, w = variant["size"] or PHOTO_SIZE
    predict = PredictOptions.photos(max_h=h, max_w=w,
                                    adapt=AdaptOptions.photos() if variant["adapt"] else AdaptOptions.off())
    if variant["dyn"] and variant["disp"]:
        raise SystemExit("+dyn and +disp are two depth checks: give one")
    fusion = (FusionOptions.dtu_dynamic(min_views=3) if variant["dyn"] else
              FusionOptions.dtu(min_views=3, **({"disparity_px": disparity_px} if variant["disp"] else {})))
    raw = {"principal_point_max_offset": 0.0, "distortion_min_gain": 0.0} if variant["raw"] else {}
    sfm = SfmOptions(camera_model="SIMPLE_PINHOLE" if variant["pinhole"] else SfmOptions.camera_model,
                     refine_principal_point=variant["pp"], flow_refinement=not variant["noflow"], **raw)
    return ReconstructOptions(sfm=sfm, predict=predict, fusion=fusion, mesh=None)  # (the cloud is scored)


def with_focal_exif(jpeg: bytes, focal_35mm: int) -> bytes:
    """The JPEG with an EXIF block holding ``FocalLengthIn35mmFilm``, its image data untouched (an APP1
    segment inserted after the JFIF header, so nothing is encoded again)."""
    from PIL import Image

    exif = Image.Exif()
    exif.get_ifd(0x8769)[0xA405] = focal_35mm  # Exif IFD, FocalLengthIn35mmFilm
    payload = exif.tobytes()  # starts with b"Exif\0\0"
    at = 2 + (2 + int.from_bytes(jpeg[4:6], "big") if jpeg[2:4] == b"\xff\xe0" else 0)
    return jpeg[:at] + b"\xff\xe1" + (len(payload) + 2).to_bytes(2, "big") + payload + jpeg[at:]


def write_photos(truth: Path, photos: Path, exif: bool) -> None:
    """The rendered views as photos ``000.jpg ...`` without cameras (with ``exif``: and the tag above)."""
    photos.mkdir(parents=True)
    for jpg in sorted((truth / "blended_images").glob("*.jpg")):
        data = jpg.read_bytes()
        if exif:
            k = read_cam(truth / "cams" / f"{int(jpg.stem):08d}_cam.txt").intrinsic
            h, w = read_image_uint8(jpg).shape[:2]
            # the 35 mm equivalent is defined on the frame's diagonal (36 x 24 mm), as COLMAP reads it
            data = with_focal_exif(data, round(float(k[0, 0]) * np.hypot(36.0, 24.0) / np.hypot(w, h)))
        (photos / f"{int(jpg.stem):03d}.jpg").write_bytes(data)


def true_scene(truth: Path, folder: Path) -> Path:
    """The rendered scene as an MVSNet test scene with its true cameras."""
    (folder / "images").mkdir(parents=True)
    shutil.copytree(truth / "cams", folder / "cams")
    shutil.move(str(folder / "cams" / "pair.txt"), folder / "pair.txt")
    for jpg in sorted((truth / "blended_images").glob("*.jpg")):
        shutil.copy(jpg, folder / "images" / jpg.name)
    return folder


def same_depth_maps(runs: Path, name: str) -> Optional[Path]:
    """A finished run of another variant in ``runs`` whose depth maps ``name`` would make the same (the
    two differ only in the fusion's depth check), or None."""
    def maps(n: str) -> str:
        return n.replace("+disp", "").replace("+dyn", "")

    done = [d for d in sorted(runs.iterdir()) if d.name != name and maps(d.name) == maps(name)
            and (d / "scene.ply").is_file()] if runs.is_dir() else []
    return done[0] if done else None


def refuse(done: Path, out: Path, opts: ReconstructOptions) -> Dict[str, float]:
    """Another variant's scene and depth maps fused again with ``opts.fusion``."""
    for sub in ("scene", "depths"):
        shutil.copytree(done / sub, out / sub)
    t = time.perf_counter()
    fuse_scene(out / "scene" / "pair.txt", out / "depths" / "scene", out / "scene.ply", opts.fusion,
               progress=False)
    return {"fuse": time.perf_counter() - t}


def run_true(truth: Path, out: Path, opts: ReconstructOptions) -> Dict[str, float]:
    """Prediction and fusion of the scene with its true cameras, as ``reconstruct`` runs them."""
    out.mkdir(parents=True)
    scene = true_scene(truth, out / "scene")
    t = time.perf_counter()
    estimator, popts = build_estimator(None, opts.predict, torch.device("cpu"), prefer_stored=True)
    predict_scene(estimator, scene, out / "depths", popts, progress=False)
    seconds = {"predict": time.perf_counter() - t}
    t = time.perf_counter()
    fuse_scene(scene / "pair.txt", out / "depths" / "scene", out / "scene.ply", opts.fusion, progress=False)
    seconds["fuse"] = time.perf_counter() - t
    return seconds


def run_sgbm(truth: Path, out: Path, best: bool) -> Dict[str, float]:
    """StereoSGBM's depth of every view with the true cameras, from its first source, or (``best``)
    from the source whose depth scores best against the truth (an oracle's choice: SGBM at its best)."""
    out.mkdir(parents=True)
    scene = true_scene(truth, out / "scene")
    (out / "depths" / "scene" / "depth_est").mkdir(parents=True)
    t = time.perf_counter()

    def view(v: int):
        return (read_cam(scene / "cams" / f"{v:08d}_cam.txt"),
                read_image_uint8(next((scene / "images").glob(f"{v:08d}.*"))))

    for pair in read_pair(scene / "pair.txt"):
        (ref, image), candidates = view(pair.ref), []
        far = ref.depth_max or ref.depth_min + ref.depth_interval * (ref.num_depth or 192)
        for s in pair.srcs if best else pair.srcs[:1]:
            src, src_image = view(s)
            candidates.append(sgbm_view_depth(image, src_image, (ref.intrinsic, ref.extrinsic),
                                              (src.intrinsic, src.extrinsic), (ref.depth_min, far)))
        gt = read_pfm(truth / "rendered_depth_maps" / f"{truth_view(out, pair.ref):08d}.pfm")
        depth = max(candidates, key=lambda d: scaled_share(d, gt))
        write_pfm(out / "depths" / "scene" / "depth_est" / f"{pair.ref:08d}.pfm", depth)
    return {"sgbm": time.perf_counter() - t}


def run_sfm(photos: Path, out: Path, opts: ReconstructOptions, cameras_of: Optional[Path] = None
            ) -> Dict[str, float]:
    """``reconstruct`` on the photos; with ``cameras_of`` (another variant's output), from that
    variant's SfM scene, which ``reconstruct`` reuses as it is."""
    out.mkdir(parents=True)
    if cameras_of is not None:
        shutil.copytree(cameras_of / "scene", out / "scene")
    res = reconstruct(photos, out, opts, progress=False)
    shutil.copy(res.ply, out / "scene.ply")
    return res.seconds


def truth_view(out: Path, view: int) -> int:
    """The rendered view a scene view was made from (photos are named by it; true scenes keep ids)."""
    name = view_names(out / "scene").get(view)
    return int(Path(name).stem) if name else view


def scaled_share(est: np.ndarray, gt: np.ndarray) -> float:
    """Share of the true depth's pixels within 2 % of ``est`` scaled by its median ratio to the truth
    (a hole is a miss)."""
    valid = gt > 0
    ok = valid & (est > 0) & np.isfinite(est)
    scale = float(np.median(gt[ok] / est[ok])) if ok.any() else 1.0
    stats = depth_stats(est * scale, gt, valid, thresholds=(0.02,), relative=True, estimated=ok)
    return stats.share_under(0.02)


def depth_scores(truth: Path, out: Path) -> Dict[str, float]:
    import cv2

    shares, width = [], 0
    for path in sorted((out / "depths" / "scene" / "depth_est").glob("*.pfm")):
        view = int(path.stem)
        gt = read_pfm(truth / "rendered_depth_maps" / f"{truth_view(out, view):08d}.pfm")
        est = read_pfm(path)
        width = max(width, est.shape[1])
        est = cv2.resize(est, (gt.shape[1], gt.shape[0]), interpolation=cv2.INTER_LINEAR)
        shares.append((view, scaled_share(est, gt)))
    shares.sort()
    return {"first<2%": shares[0][1], "all<2%": float(np.mean([s for _, s in shares])), "width": width}


def camera_scores(truth: Path, out: Path) -> Dict[str, float]:
    """``cams<2%``: the first view's depth a perfect matcher would give with the scene's cameras (the
    true correspondences with each other view triangulated with them), within 2 % after median scaling,
    the mean over the other views: what the cameras allow any depth network."""
    views = sorted(int(p.stem.split("_")[0]) for p in (out / "scene" / "cams").glob("*_cam.txt"))
    first = truth_view(out, views[0])
    gt = read_pfm(truth / "rendered_depth_maps" / f"{first:08d}.pfm")

    def cams(folder: Path, view: int):
        cam = read_cam(folder / "cams" / f"{view:08d}_cam.txt")
        return cam.intrinsic, cam.extrinsic

    def own(view: int):  # (the scene's images may be smaller than the rendered ones)
        k, e = cams(out / "scene", view)
        size = read_image(sorted((out / "scene" / "images").glob(f"{view:08d}.*"))[0]).shape[:2]
        return resized_intrinsics(k, size, gt.shape), e

    shares = [scaled_share(camera_limited_depth(gt, cams(truth, first), cams(truth, truth_view(out, v)),
                                                own(views[0]), own(v)), gt) for v in views[1:]]
    return {"cams<2%": float(np.mean(shares))}


def cloud_scores(truth: Path, out: Path) -> Dict[str, float]:
    views = sorted(int(p.stem.split("_")[0]) for p in (out / "scene" / "cams").glob("*_cam.txt"))
    true_cams = {v: read_cam(truth / "cams" / f"{v:08d}_cam.txt") for v in range(len(views) + 64)
                 if (truth / "cams" / f"{v:08d}_cam.txt").exists()}
    own = [read_cam(out / "scene" / "cams" / f"{v:08d}_cam.txt").extrinsic for v in views]
    align = similarity_from_cameras(own, [true_cams[truth_view(out, v)].extrinsic for v in views])
    gt_points, medians = [], []
    for v, cam in true_cams.items():
        depth = read_pfm(truth / "rendered_depth_maps" / f"{v:08d}.pfm")
        medians.append(float(np.median(depth[depth > 0])))
        gt_points.append(depth_to_world(depth, cam.intrinsic, cam.extrinsic, stride=2))
    tau = TAU * float(np.median(medians))
    cloud = np.asarray(read_ply(out / "scene.ply").points)
    truth_points = np.concatenate(gt_points)
    by_cameras = evaluate_tanks(cloud, truth_points, TanksOptions(tau), alignment=align)
    # then refined on the surface, as Tanks and Temples' evaluation refines its alignment
    refined = refine_similarity(cloud, truth_points, align, max_distance=10 * tau)
    r = evaluate_tanks(cloud, truth_points, TanksOptions(tau), alignment=refined)
    return {"F(cams)": by_cameras.fscore, "precision": r.precision, "recall": r.recall, "F": r.fscore,
            "points": len(cloud)}


def kept_share(out: Path) -> float:
    """Share of the depth maps' pixels that became points: the cloud's size over the maps' pixels."""
    maps = sorted((out / "depths" / "scene" / "depth_est").glob("*.pfm"))
    pixels = sum(read_pfm(m).size for m in maps)
    return len(read_ply(out / "scene.ply").points) / max(1, pixels)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenes", type=int, default=3)
    p.add_argument("--seed", type=int, default=5150)
    p.add_argument("--size", type=int, nargs=2, default=(768, 1024), metavar=("H", "W"))
    p.add_argument("--views", type=int, default=8)
    p.add_argument("--baseline", type=float, nargs=2, default=(0.02, 0.05))
    p.add_argument("--variant", nargs="+", default=list(VARIANTS))
    p.add_argument("--disparity-px", type=float, default=PHOTO_DISPARITY_PX,
                   help=f"+disp's matching error in depth-map pixels (default {PHOTO_DISPARITY_PX:g}: "
                        "reconstruct's)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--keep", help="keep the rendered scenes and outputs here")
    p.add_argument("--same-cameras", action="store_true",
                   help="the sfm variants of a scene after the first predict with its SfM cameras (so "
                        "that sizes or settings are compared on the same cameras)")
    args = p.parse_args()
    logging.basicConfig(level=logging.WARNING)
    torch.set_num_threads(args.threads)
    variants = [(name, parse_variant(name)) for name in args.variant]
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="photo_path."))
    photo = PhotoOptions(height=args.size[0], width=args.size[1], views=(args.views, args.views),
                         layouts=("forward",), layout_weights=(1.0,), baseline=tuple(args.baseline))
    data = write_photo_dataset(work / "truth", photo, args.scenes, args.seed, progress=True)
    rows = []
    for i in range(args.scenes):
        truth = data / scene_name(i)
        first_sfm = None
        for name, variant in variants:
            photos = work / ("photos+exif" if variant["exif"] else "photos") / scene_name(i)
            if not photos.is_dir():
                write_photos(truth, photos, variant["exif"])
            out = work / "runs" / scene_name(i) / name
            shutil.rmtree(out, ignore_errors=True)
            opts = options_for(variant, args.disparity_px)
            same_maps = same_depth_maps(work / "runs" / scene_name(i), name)
            t = time.perf_counter()
            try:
                if same_maps is not None:  # only the fusion differs
                    stages = refuse(same_maps, out, opts)
                elif variant["cameras"] == "sgbm":
                    stages = run_sgbm(truth, out, variant["best"])
                elif variant["cameras"] == "true":
                    stages = run_true(truth, out, opts)
                else:
                    stages = run_sfm(photos, out, opts, first_sfm)
                    first_sfm = first_sfm or (out if args.same_cameras else None)
            except Exception as e:  # a failed SfM is a result of the photo path, not of the benchmark
                print(f"{scene_name(i)} {name}: failed: {e}")
                continue
            cloud = ({} if variant["cameras"] == "sgbm"
                     else {"kept": kept_share(out), **cloud_scores(truth, out)})
            row = {"scene": scene_name(i), "variant": name, **camera_scores(truth, out),
                   **depth_scores(truth, out), **cloud, "seconds": time.perf_counter() - t,
                   **{f"{k} (s)": v for k, v in stages.items()}}
            rows.append(row)
            print(" ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()),
                  flush=True)
    print(f"\nmeans over {args.scenes} scenes ({args.size[1]}x{args.size[0]}, {args.views} photos, baseline "
          f"{args.baseline[0]}-{args.baseline[1]} of the distance), data in {work}")
    keys = ("cams<2%", "first<2%", "all<2%", "kept", "F(cams)", "precision", "recall", "F", "points",
            "width", "seconds")
    print(f"{'variant':<24}" + "".join(f"{k:>11}" for k in keys))
    for name, _ in variants:
        mine = [r for r in rows if r["variant"] == name]
        if mine:
            print(f"{name:<24}" + "".join(f"{np.mean([r.get(k, np.nan) for r in mine]):>11.3f}" for k in keys)
                  + ("" if len(mine) == args.scenes else f"  ({len(mine)} of {args.scenes} scenes)"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
