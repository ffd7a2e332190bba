"""``reconstruct --video`` on a rendered clip, beside ``reconstruct --images`` on as many rendered photos
of the same scene, both scored against the scene's exact depth.

    python benchmarks/video_path.py [--seed 5150 --scene 0] [--size 384 512] [--seconds 10 --fps 10]
        [--max-frames 24] [--blurred 0.15] [--threads 1] [--keep DIR]

1. A photographic synthetic scene (``dmvsnet synth --preset photo``'s generator, its ``orbit`` layout)
   gives a room of textured objects and eight cameras on an arc around them. The clip's camera path
   runs through those eight centres (a Catmull-Rom curve, at constant speed) looking at the point
   their optical axes pass closest to, with a small hand-held wobble; ``--seconds`` x ``--fps``
   frames are rendered at ``--size``, with one camera's exposure and white balance for all of them
   and a horizontal motion blur on a share ``--blurred`` of them (a hand-held camera's), and written
   with OpenCV (mp4v) as ``clip.mp4``.
2. ``dmvsnet reconstruct --video clip.mp4 --max-frames N`` (``--adapt 0 --no-mesh``: the depth maps
   are what is compared).
3. The photos: as many frames as the video run used, evenly spaced in time along the same path,
   without the blur, as JPEGs (quality 95), reconstructed with ``--images``.

Per run: frames used and cameras placed; the camera centres against the true ones after the
similarity that maps one set onto the other (RMS, as a share of the path's length); and the depth
maps against the rendered depth at the same poses, after scaling each by its median ratio to the
truth (SfM knows no scale): the share of pixels within 2 % (a hole is a miss) and the mean relative
error where both have a depth. Times are of the whole run. Keep the runs small on a shared machine.
"""
from __future__ import annotations

import argparse
import json
import logging
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from dmvsnet.evaluation.alignment import similarity_from_cameras  # noqa: E402
from dmvsnet.io import read_cam, read_pfm, write_pfm  # noqa: E402
from dmvsnet.io.image_names import view_names  # noqa: E402
from dmvsnet.synthetic.cameras import Camera, look_at  # noqa: E402
from dmvsnet.synthetic.photo.options import PhotoOptions  # noqa: E402
from dmvsnet.synthetic.photo.render import CameraEffects, render_view  # noqa: E402
from dmvsnet.synthetic.photo.scene import build_scene  # noqa: E402

WITHIN = 0.02  # a depth within 2 % of the truth counts as right
BLUR_PX = 9  # length of the motion blur's line


def closest_point(cameras: List[Camera]) -> np.ndarray:
    """The point the cameras' optical axes pass closest to (least squares), (3,)."""
    a, b = np.zeros((3, 3)), np.zeros(3)
    for cam in cameras:
        axis = cam.extrinsic[2, :3]
        m = np.eye(3) - np.outer(axis, axis)
        a += m
        b += m @ cam.center
    return np.linalg.solve(a, b)


def catmull_rom(points: np.ndarray, samples: int) -> np.ndarray:
    """``samples`` points (samples, 3) at constant speed along the Catmull-Rom curve through ``points``."""
    p = np.concatenate([2 * points[:1] - points[1:2], points, 2 * points[-1:] - points[-2:-1]])
    dense = []
    for i in range(1, len(p) - 2):
        t = np.linspace(0, 1, 64, endpoint=False)[:, None]
        p0, p1, p2, p3 = p[i - 1], p[i], p[i + 1], p[i + 2]
        dense.append(0.5 * (2 * p1 + (p2 - p0) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t ** 2
                            + (3 * p1 - p0 - 3 * p2 + p3) * t ** 3))
    dense = np.concatenate(dense + [points[-1:]])
    run = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    at = np.linspace(0, run[-1], samples)
    return np.stack([np.interp(at, run, dense[:, k]) for k in range(3)], axis=1)


def camera_path(scene, frames: int, rng: np.random.Generator) -> List[Camera]:
    """The clip's cameras: through the scene's orbit centres, looking at their common target, wobbling
    by about 0.3 % of the distance and half a degree of roll."""
    cams = scene.cameras
    target = closest_point(cams)
    centres = catmull_rom(np.stack([c.center for c in cams]), frames)
    distance = float(np.median(np.linalg.norm(centres - target, axis=1)))
    t = np.linspace(0, 1, frames)[:, None]
    phases = rng.uniform(0, 2 * np.pi, (3, 3))
    wobble = sum(np.sin(2 * np.pi * f * t + phases[k]) for k, f in enumerate((0.7, 1.9, 3.1))) / 3
    eyes = centres + 0.003 * distance * wobble
    rolls = 0.5 * np.sin(2 * np.pi * 1.3 * t[:, 0] + phases[0, 0])
    k, h, w = cams[0].intrinsic, cams[0].height, cams[0].width
    return [Camera(k, look_at(e, target, roll_deg=float(r)), h, w) for e, r in zip(eyes, rolls)]


def motion_blur(image: np.ndarray) -> np.ndarray:
    kernel = np.full((1, BLUR_PX), 1.0 / BLUR_PX, np.float32)
    return cv2.filter2D(image, -1, kernel, borderType=cv2.BORDER_REFLECT)


def render_clip(work: Path, args) -> Dict:
    """Render the frames (``truth/``: depth and cams per frame, ``frames.npy``), write the clip."""
    rng = np.random.default_rng([args.seed, args.scene])
    photo = PhotoOptions(height=args.size[0], width=args.size[1], views=(8, 8), layouts=("orbit",),
                         layout_weights=(1.0,))
    scene = build_scene(photo, rng)
    count = int(round(args.seconds * args.fps))
    path = camera_path(scene, count, rng)
    effects = CameraEffects.random(photo, rng)  # one camera for the whole clip
    effects.blur = 0.0  # (the motion blur below is the clip's)
    blurred = set(rng.choice(count, int(round(args.blurred * count)), replace=False).tolist())
    (work / "truth").mkdir(parents=True, exist_ok=True)
    images = []
    t0 = time.perf_counter()
    for i, cam in enumerate(path):
        depth, radiance = render_view(scene, cam)
        images.append(effects.apply(radiance, rng))
        write_pfm(work / "truth" / f"{i:08d}.pfm", depth)
        np.save(work / "truth" / f"{i:08d}_extrinsic.npy", cam.extrinsic)
        print(f"\rrendered {i + 1}/{count} frames ({time.perf_counter() - t0:.0f} s)", end="", flush=True)
    print()
    np.save(work / "frames.npy", np.stack(images))
    writer = cv2.VideoWriter(str(work / "clip.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), args.fps,
                             (args.size[1], args.size[0]))
    for i, image in enumerate(images):
        writer.write(np.ascontiguousarray((motion_blur(image) if i in blurred else image)[..., ::-1]))
    writer.release()
    length = float(np.linalg.norm(np.diff([c.center for c in path], axis=0), axis=1).sum())
    info = {"frames": count, "blurred": sorted(blurred), "path_length": length}
    (work / "clip.json").write_text(json.dumps(info))
    return info


def reconstruct(source: List[str], out: Path, args) -> float:
    """``dmvsnet reconstruct`` as a user runs it; its wall time."""
    shutil.rmtree(out, ignore_errors=True)
    command = [sys.executable, "-m", "dmvsnet", "-q", "reconstruct", *source, "--out", str(out),
               "--adapt", "0", "--no-mesh", "--threads", str(args.threads)]
    t = time.perf_counter()
    subprocess.run(command, check=True)
    return time.perf_counter() - t


def frame_of(name: str, fps: float) -> int:
    """The clip's frame a view's file was made from: ``t000004.200.jpg`` (video) or ``f0042.jpg``."""
    stem = Path(name).stem
    return int(round(float(stem[1:]) * fps)) if stem.startswith("t") else int(stem[1:])


def scores(work: Path, out: Path, info: Dict, fps: float) -> Dict[str, float]:
    """Cameras and depth maps of a run against the truth (module doc)."""
    names = view_names(out / "scene")
    views = sorted(names)
    frames = [frame_of(names[v], fps) for v in views]
    own = [read_cam(out / "scene" / "cams" / f"{v:08d}_cam.txt").extrinsic for v in views]
    true = [np.load(work / "truth" / f"{f:08d}_extrinsic.npy") for f in frames]
    align = similarity_from_cameras(own, true)
    centres = [np.linalg.inv(e)[:3, 3] for e in own]
    mapped = np.array([align[:3, :3] @ c + align[:3, 3] for c in centres])
    truth_centres = np.array([np.linalg.inv(e)[:3, 3] for e in true])
    rms = float(np.sqrt(np.mean(np.sum((mapped - truth_centres) ** 2, axis=1))))
    right, covered, relative = [], [], []
    for v, f in zip(views, frames):
        gt = read_pfm(work / "truth" / f"{f:08d}.pfm")
        est = read_pfm(out / "depths" / "scene" / "depth_est" / f"{v:08d}.pfm")
        est = cv2.resize(est, gt.shape[::-1], interpolation=cv2.INTER_NEAREST)
        both = (gt > 0) & (est > 0) & np.isfinite(est)
        ratio = float(np.median(gt[both] / est[both])) if both.any() else 1.0
        error = np.abs(est * ratio - gt) / np.where(gt > 0, gt, 1)
        right.append(float((both & (error < WITHIN)).sum() / max(1, (gt > 0).sum())))
        covered.append(float(both.sum() / max(1, (gt > 0).sum())))
        relative.append(float(error[both].mean()) if both.any() else float("nan"))
    return {"placed": len(views), f"within {100 * WITHIN:g}%": float(np.mean(right)),
            "with depth": float(np.mean(covered)), "mean rel. error": float(np.nanmean(relative)),
            "centre RMS / path": rms / info["path_length"]}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, default=5150, help="of the photographic scenes (default 5150)")
    p.add_argument("--scene", type=int, default=0, help="which scene of the seed (default 0)")
    p.add_argument("--size", type=int, nargs=2, default=(384, 512), metavar=("H", "W"), help="frame size")
    p.add_argument("--seconds", type=float, default=10.0, help="length of the clip (default 10)")
    p.add_argument("--fps", type=float, default=10.0, help="its frame rate (default 10)")
    p.add_argument("--blurred", type=float, default=0.15, help="share of frames with motion blur")
    p.add_argument("--max-frames", type=int, default=24, help="reconstruct's --max-frames (default 24)")
    p.add_argument("--threads", type=int, default=1, help="reconstruct's --threads (default 1)")
    p.add_argument("--keep", help="keep the clip, the truth and the runs here (a rerun reuses the clip)")
    args = p.parse_args()
    logging.basicConfig(level=logging.WARNING)
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="video_path."))
    work.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    clip = work / "clip.json"
    info = json.loads(clip.read_text()) if clip.is_file() else render_clip(work, args)
    render_s = time.perf_counter() - t
    rows = {}
    video = ["--video", str(work / "clip.mp4"), "--max-frames", str(args.max_frames)]
    seconds = {"video": reconstruct(video, work / "video", args)}
    used = sorted(frame_of(n, args.fps) for n in view_names(work / "video" / "scene").values())
    chosen = sorted((work / "video" / "images").glob("*.jpg"))
    photos = work / "photos"
    shutil.rmtree(photos, ignore_errors=True)
    photos.mkdir()
    images = np.load(work / "frames.npy")
    for i in np.linspace(0, info["frames"] - 1, len(chosen)).round().astype(int):
        cv2.imwrite(str(photos / f"f{i:04d}.jpg"), images[i][..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
    seconds["photos"] = reconstruct(["--images", str(photos)], work / "photos_run", args)
    for name, out in (("video", work / "video"), ("photos", work / "photos_run")):
        rows[name] = {"frames": len(chosen), **scores(work, out, info, args.fps), "seconds": seconds[name]}
    blurred_used = sorted(set(frame_of(c.name, args.fps) for c in chosen) & set(info["blurred"]))
    print(f"\nclip: {info['frames']} frames of {args.size[1]}x{args.size[0]} ({args.seconds:g} s at "
          f"{args.fps:g} fps, {len(info['blurred'])} motion-blurred), rendered in {render_s:.0f} s; the "
          f"video run chose {len(chosen)} (blurred among them: {blurred_used or 'none'}), SfM placed "
          f"frames {used}; data in {work}")
    keys = list(rows["video"])
    print(f"{'run':<8}" + "".join(f"{k:>20}" for k in keys))
    for name, row in rows.items():
        cells = (f"{v:>20.3f}" if isinstance(v, float) else f"{v:>20}" for v in row.values())
        print(f"{name:<8}" + "".join(cells))
    (work / "scores.json").write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
