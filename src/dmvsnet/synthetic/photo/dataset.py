"""Writing photographic scenes to disk in the BlendedMVS layout, which ``dmvsnet train`` reads::

    OUT/{scene}/blended_images/{vid:08d}.jpg
    OUT/{scene}/rendered_depth_maps/{vid:08d}.pfm
    OUT/{scene}/cams/{vid:08d}_cam.txt          depth_min depth_interval num_depth depth_max
    OUT/{scene}/cams/pair.txt                   every other view of the scene, best first
    OUT/all_list.txt, training_list.txt, validation_list.txt

Scene ``i`` of ``seed`` is a pure function of (options, seed, i) and of the photographs found here
(:func:`~dmvsnet.synthetic.photo.bank.photo_bank`: the packaged samples plus, with
``installed_photos``, the installed background packages), so ``OUT/photo_settings.json`` records the
photographs' names beside the options and seed. Scenes are written one by one into a staging folder
inside ``OUT`` and moved into place when complete, so an interrupted run keeps its finished scenes and
a rerun with the same settings and photographs renders only the missing ones.
"""
from __future__ import annotations

import json
import logging
import os
import re
import shutil
import tempfile
from dataclasses import asdict
from pathlib import Path
from typing import List

import cv2
import numpy as np
from tqdm import tqdm

from dmvsnet.synthetic.photo.bank import INSTALLED_PREFIX, PHOTO_DIRS, PHOTO_PACKAGES, photo_bank
from dmvsnet.synthetic.photo.options import PhotoOptions
from dmvsnet.synthetic.photo.render import CameraEffects, render_view
from dmvsnet.synthetic.photo.scene import PhotoScene, build_scene
from dmvsnet.errors import DMVSNetError, PathLike
from dmvsnet.geometry.view_selection import select_views, view_selection_scores
from dmvsnet.io import write_cam, write_pair, write_pfm
from dmvsnet.io.cams import CamFile

logger = logging.getLogger(__name__)

SETTINGS = "photo_settings.json"
# _write_one's staging folder: mkdtemp(prefix=".photoNNNNNN.", suffix=".partial"), 8 random characters
# (a hidden folder of the user's beside the scenes, say .photos.partial, is not one)
LEFTOVER = re.compile(r"\.photo\d{6,}\.[a-z0-9_]{8}\.partial")
VAL_EVERY = 20  # every 20th scene is a validation scene


def scene_name(index: int) -> str:
    return f"photo{index:06d}"


def pair_scores(scene: PhotoScene, depths: List[np.ndarray], rng: np.random.Generator,
                samples: int = 2000) -> np.ndarray:
    """(V, V) MVSNet view-selection scores over surface points sampled from every view's depth."""
    points = []
    for cam, depth in zip(scene.cameras, depths):
        ys, xs = np.nonzero(depth > 0)
        pick = rng.choice(len(xs), size=min(samples, len(xs)), replace=False)
        points.append(cam.center + depth[ys[pick], xs[pick], None] * cam.pixel_directions(xs[pick], ys[pick]))
    points = np.concatenate(points)
    vis = np.zeros((len(depths), len(points)), bool)
    for v, (cam, depth) in enumerate(zip(scene.cameras, depths)):
        x, y, z = cam.project(points)
        inside = cam.in_image(x, y, z)
        xi = np.clip(np.round(x).astype(np.int64), 0, cam.width - 1)
        yi = np.clip(np.round(y).astype(np.int64), 0, cam.height - 1)
        seen = depth[yi, xi]
        vis[v] = inside & (np.abs(seen - z) < 0.01 * np.abs(z))
    return view_selection_scores(points, vis, np.stack([c.center for c in scene.cameras]))


MAX_RANGE_RATIO = 12.0  # depth_max / depth_min at most: wider ranges put the first stage's near
#                         hypotheses behind the camera (interval = range / 47 > depth_min)


def cam_for(camera, depth: np.ndarray, options: PhotoOptions, rng: np.random.Generator) -> CamFile:
    """The view's cam file, and ``depth`` set to 0 (no ground truth) outside its range, in place.

    The range brackets the visible depths (0.5 and 99.5 percentiles) with random margins, as an SfM
    range from sparse points does (never exactly), so the network meets loose and tight ranges; it is
    at most :data:`MAX_RANGE_RATIO` deep, nearer surfaces (an object right in front of the lens) having
    no ground truth, as in real data sets.
    """
    z = depth[depth > 0]
    hi = float(np.percentile(z, 99.5)) * rng.uniform(1.0 + options.depth_margin, 1.35)
    lo = float(np.percentile(z, 0.5)) * rng.uniform(0.7, 1.0 - options.depth_margin)
    lo = max(lo, hi / MAX_RANGE_RATIO)
    depth[(depth < lo) | (depth > hi)] = 0.0
    cam = CamFile(camera.extrinsic.copy(), camera.intrinsic.copy(), lo, (hi - lo) / (options.num_depth - 1))
    cam.num_depth, cam.depth_max = float(options.num_depth), hi
    return cam


def write_scene(folder: Path, options: PhotoOptions, seed: int, index: int) -> int:
    """Render scene ``index`` of ``seed`` into ``folder``; returns its view count."""
    rng = np.random.default_rng([int(seed), int(index)])
    scene = build_scene(options, rng)
    for sub in ("blended_images", "rendered_depth_maps", "cams"):
        (folder / sub).mkdir(parents=True, exist_ok=True)
    depths = []
    for v, camera in enumerate(scene.cameras):
        depth, radiance = render_view(scene, camera)
        effects = CameraEffects.random(options, rng)
        image = effects.apply(radiance, rng)
        ok, buf = cv2.imencode(".jpg", image[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, effects.jpeg_quality])
        if not ok:
            raise DMVSNetError(f"{folder}: JPEG encoding failed")
        (folder / "blended_images" / f"{v:08d}.jpg").write_bytes(buf.tobytes())
        cam = cam_for(camera, depth, options, rng)
        write_pfm(folder / "rendered_depth_maps" / f"{v:08d}.pfm", depth)
        write_cam(folder / "cams" / f"{v:08d}_cam.txt", cam)
        depths.append(depth)
    scores = pair_scores(scene, depths, rng)
    write_pair(folder / "cams" / "pair.txt", select_views(scores, num_src=len(depths) - 1))
    return len(depths)


def _write_lists(out: Path, count: int) -> None:
    names = [scene_name(i) for i in range(count) if (out / scene_name(i) / "cams" / "pair.txt").is_file()]
    val = [n for i, n in enumerate(names) if i % VAL_EVERY == VAL_EVERY - 1]
    train = [n for n in names if n not in set(val)]
    for name, items in (("all_list.txt", names), ("training_list.txt", train), ("validation_list.txt", val)):
        (out / name).write_text("".join(f"{n}\n" for n in items))


def _write_one(args) -> int:
    out, options, seed, i = args
    tmp = Path(tempfile.mkdtemp(prefix=f".{scene_name(i)}.", suffix=".partial", dir=out))
    try:
        views = write_scene(tmp, options, seed, i)
        os.replace(tmp, out / scene_name(i))
        return views
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_photo_dataset(out: PathLike, options: PhotoOptions, num_scenes: int, seed: int = 0,
                        progress: bool = True, workers: int = 1) -> Path:
    """Write scenes ``0 .. num_scenes - 1`` of ``seed`` under ``out``, skipping finished ones, with
    ``workers`` processes.

    Raises:
        DMVSNetError: bad options, or ``out`` holds scenes made with other settings.
    """
    options.check()
    if isinstance(num_scenes, bool) or not isinstance(num_scenes, int) or num_scenes < 1:
        raise DMVSNetError(f"photo scenes: need at least one scene, got {num_scenes!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise DMVSNetError(f"photo scenes: the seed must be a non-negative integer, got {seed!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise DMVSNetError(f"photo scenes: workers must be a positive integer, got {workers!r}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise DMVSNetError(f"{out}: exists and is not a directory")
    names = photo_bank(options.installed_photos)[0]
    if options.installed_photos and not any(n.startswith(INSTALLED_PREFIX) for n in names):
        # the same seed then renders other scenes than on a machine with them (a narrower texture set)
        logger.warning("no installed photographs in %s (Debian's %s): the scenes are textured with the "
                       "%d packaged sample photographs only", " or ".join(PHOTO_DIRS),
                       ", ".join(PHOTO_PACKAGES), len(names))
    settings = {"options": asdict(options), "seed": seed, "photos": list(names)}
    stamp = out / SETTINGS
    if stamp.is_file():
        made, now = json.loads(stamp.read_text()), json.loads(json.dumps(settings))
        if made.get("options") != now["options"] or made.get("seed") != now["seed"]:
            raise DMVSNetError(f"{stamp}: this folder holds scenes made with other settings or another "
                               "seed; choose a new folder")
        if made.get("photos") != now["photos"]:
            have, had = set(now["photos"]), set(made.get("photos") or ())
            raise DMVSNetError(
                f"{stamp}: this folder's scenes were textured with other photographs than the ones found "
                f"here ({len(had - have)} missing here, {len(have - had)} new; an unrecorded set if the "
                f"folder predates the record), so its seed would render other scenes; install the same "
                f"background packages or choose a new folder")
    elif out.is_dir() and any(p for p in out.iterdir() if not p.name.startswith(".")):
        raise DMVSNetError(f"{out}: exists and is not empty; choose a new folder")
    out.mkdir(parents=True, exist_ok=True)
    stamp.write_text(json.dumps(settings, indent=1))
    for leftover in out.iterdir():  # an interrupted run's unfinished scene, by the exact name it has
        if LEFTOVER.fullmatch(leftover.name) and leftover.is_dir() and not leftover.is_symlink():
            shutil.rmtree(leftover, ignore_errors=True)
    todo = [i for i in range(num_scenes) if not (out / scene_name(i)).is_dir()]
    views = 0
    jobs = [(out, options, seed, i) for i in todo]
    with tqdm(total=len(todo), unit="scene", desc="synth photo", disable=not progress) as bar:
        if workers == 1:
            for job in jobs:
                views += _write_one(job)
                bar.update(1)
        else:
            import multiprocessing

            with multiprocessing.get_context("spawn").Pool(workers) as pool:
                for n in pool.imap_unordered(_write_one, jobs):
                    views += n
                    bar.update(1)
    _write_lists(out, num_scenes)
    logger.info("%s: %d scenes rendered (%d views), %d already there", out, len(todo), views,
                num_scenes - len(todo))
    return out


__all__ = ["write_photo_dataset", "write_scene", "scene_name", "pair_scores", "cam_for", "SETTINGS",
           "MAX_RANGE_RATIO"]
