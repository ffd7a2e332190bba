"""``dmvsnet sfm`` time against the number of photos: the first 50, 100 and 200 views of one rendered
photographic scene.

    python benchmarks/bench_sfm_views.py [--seed 5150 --scene 0] [--size 480 640] [--views 200]
        [--counts 50 100 200] [--threads 1] [--keep DIR] [--sfm-args=--no-flow-refine]

1. One photographic synthetic scene (``dmvsnet synth --preset photo``'s generator, ``orbit`` layout)
   rendered at ``--size`` along the camera path of ``benchmarks/video_path.py`` (through the eight orbit
   centres at constant speed, a small hand-held wobble, one exposure for all views, no motion blur),
   ``--views`` views, written as JPEG photos (quality 95) named in path order.
2. For each of ``--counts``: ``dmvsnet sfm`` (its ``main``, as the command line runs it, with its
   defaults: the matcher by the photo count; and ``--sfm-args``) on the first that many photos.

Per count: the matcher the command chose, the photos it placed, and the time of its COLMAP stages,
taken by timing pycolmap's feature extraction, matching and incremental mapping calls (mapping includes
the relaxed retries); ``other`` the rest of the command (photo preparation, the checks and refinements
of the cameras once the model is built, the scene's files), ``total`` the whole command, and its factor
against the smallest count.

Target (issue "Beyond one machine"): the time for 200 views at most 4x that for 50 (linear growth).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import logging
import shutil
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from types import SimpleNamespace
from typing import Dict, Iterator, Sequence

import cv2
import numpy as np
import pycolmap

from video_path import render_clip  # (benchmarks/ is on the path of a script run from it)

from dmvsnet.cli.main import main as dmvsnet_main
from dmvsnet.io.image_names import view_names

# pycolmap calls timed, and the stage each belongs to
STAGES = {"extract_features": "features", "match_exhaustive": "matching", "match_sequential": "matching",
          "match_spatial": "matching", "incremental_mapping": "mapping"}


@contextlib.contextmanager
def timed_colmap() -> Iterator[Dict[str, float]]:
    """Seconds per stage (and the matcher called, ``calls``) of the pycolmap calls made inside."""
    seconds: Dict[str, float] = defaultdict(float)
    calls = []
    originals = {name: getattr(pycolmap, name) for name in STAGES}

    def wrap(name, call):
        def timed(*args, **kwargs):
            t = time.perf_counter()
            try:
                return call(*args, **kwargs)
            finally:
                seconds[STAGES[name]] += time.perf_counter() - t
                calls.append(name)
        return timed

    for name, call in originals.items():
        setattr(pycolmap, name, wrap(name, call))
    try:
        yield seconds, calls
    finally:
        for name, call in originals.items():
            setattr(pycolmap, name, call)


def render_photos(work: Path, args) -> Path:
    """``work/photos``: the views along the path as JPEGs (reused when all are there)."""
    photos = work / "photos"
    if len(list(photos.glob("*.jpg"))) == args.views:
        return photos
    clip = SimpleNamespace(seed=args.seed, scene=args.scene, size=args.size, seconds=args.views, fps=1.0,
                           blurred=0.0)
    render_clip(work, clip)
    photos.mkdir(exist_ok=True)
    for i, image in enumerate(np.load(work / "frames.npy")):
        cv2.imwrite(str(photos / f"v{i:04d}.jpg"), image[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
    (work / "frames.npy").unlink()  # (the photos are what is kept)
    shutil.rmtree(work / "truth")
    return photos


def run_count(photos: Path, work: Path, count: int, threads: int, extra: Sequence[str] = ()) -> Dict:
    """``dmvsnet sfm`` (with the options ``extra``) on the first ``count`` photos; its figures."""
    subset = work / f"first{count}"
    shutil.rmtree(subset, ignore_errors=True)
    subset.mkdir()
    for p in sorted(photos.glob("*.jpg"))[:count]:
        (subset / p.name).symlink_to(p.resolve())
    out = work / f"scene{count}"
    shutil.rmtree(out, ignore_errors=True)
    command = ["-q", "sfm", "--images", str(subset), "--out", str(out), "--threads", str(threads), *extra]
    with timed_colmap() as (seconds, calls), contextlib.redirect_stdout(io.StringIO()):  # (its summary)
        t = time.perf_counter()
        code = dmvsnet_main(command)
        total = time.perf_counter() - t
    if code != 0:
        raise SystemExit(f"dmvsnet sfm on {count} photos failed (exit {code})")
    matcher = next(c for c in calls if STAGES[c] == "matching").removeprefix("match_")
    other = total - sum(seconds.values())  # photo preparation, camera refinements, the scene's files
    return {"photos": count, "matcher": matcher, "placed": len(view_names(out)), **seconds, "other": other,
            "total": total}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, default=5150, help="of the photographic scenes (default 5150)")
    p.add_argument("--scene", type=int, default=0, help="which scene of the seed (default 0)")
    p.add_argument("--size", type=int, nargs=2, default=(480, 640), metavar=("H", "W"), help="photo size")
    p.add_argument("--views", type=int, default=200, help="views rendered along the path (default 200)")
    p.add_argument("--counts", type=int, nargs="+", default=[50, 100, 200], help="photos per SfM run")
    p.add_argument("--threads", type=int, default=1, help="sfm's --threads (default 1)")
    p.add_argument("--keep", help="keep the photos and scenes here (a rerun reuses the photos)")
    p.add_argument("--sfm-args", default="",
                   help="more options for sfm, as one string with '=': --sfm-args=\"--no-flow-refine ...\"")
    args = p.parse_args()
    logging.basicConfig(level=logging.WARNING)
    if max(args.counts) > args.views:
        p.error(f"--counts goes up to {max(args.counts)} but only {args.views} views are rendered")
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_sfm_views."))
    work.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    photos = render_photos(work, args)
    size = f"{args.size[1]}x{args.size[0]}"
    print(f"{args.views} views of {size} in {photos} ({time.perf_counter() - t:.0f} s)")
    rows = []
    for count in sorted(args.counts):
        rows.append(run_count(photos, work, count, args.threads, args.sfm_args.split()))
        row, first = rows[-1], rows[0]
        columns = (*dict.fromkeys(STAGES.values()), "other", "total")
        stages = "  ".join(f"{k} {row[k]:6.1f} s" for k in columns)
        print(f"{count:>4} photos: {row['matcher']:<10} placed {row['placed']:>3}  {stages}  "
              f"x{row['total'] / first['total']:.2f} against {first['photos']}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
