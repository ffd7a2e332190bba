"""``reconstruct`` on a real stereo pair given as two photos without cameras, beside OpenCV's
StereoSGBM given the true calibration, on the same pixels.

    python benchmarks/photo_pair.py [--adapt 0 30] [--threads 2] [--keep DIR]

Middlebury 2014's motorcycle pair (scikit-image's copy, 741x500, true disparity) is written as two
JPEG photos, ``000.jpg`` (left) and ``001.jpg``, with no EXIF, and ``dmvsnet reconstruct`` runs on
them with its defaults (SfM on the two photos, prediction, fusion), once per ``--adapt`` setting. The
left view's depth map is resized to the photo's grid, scaled by its median ratio to the truth (SfM
knows no scale), and scored: the share of true pixels within 2 % (a hole is a miss). SGBM (block 5,
HH mode) runs at the pair's full resolution with the true calibration, as a user of OpenCV would, and
is scored the same way without scaling (its depth is metric) and with it. This pair is a check: no
setting of the package is tuned on it.
"""
from __future__ import annotations

import argparse
import logging
import shutil
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from dmvsnet.adaptation import AdaptOptions
from dmvsnet.evaluation.stereo_pair import MOTORCYCLE, motorcycle, pair_metrics, sgbm_depth
from dmvsnet.io import read_pfm
from dmvsnet.io.image_names import view_names
from dmvsnet.pipeline.reconstruct import ReconstructOptions, reconstruct


def median_scaled(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """``estimate`` times its median ratio to ``truth`` over the pixels where both are known."""
    ok = (truth > 0) & np.isfinite(estimate) & (estimate > 0)
    return estimate * float(np.median(truth[ok] / estimate[ok])) if ok.any() else estimate


def left_depth(out: Path, shape) -> np.ndarray:
    """The left photo's predicted depth, resized to ``shape`` (H, W)."""
    names = view_names(out / "scene")
    view = next(v for v, name in names.items() if name == "000.jpg")
    depth = read_pfm(out / "depths" / "scene" / "depth_est" / f"{view:08d}.pfm")
    return cv2.resize(depth, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--adapt", type=int, nargs="+", default=[0, AdaptOptions.photos().steps])
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--keep", help="keep the photos and outputs here")
    args = p.parse_args()
    logging.basicConfig(level=logging.WARNING)
    torch.set_num_threads(args.threads)
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="photo_pair."))
    left, right, truth = motorcycle()
    photos = work / "photos"
    photos.mkdir(parents=True, exist_ok=True)
    for name, image in (("000.jpg", left), ("001.jpg", right)):
        cv2.imwrite(str(photos / name), image[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
    sgbm = sgbm_depth(left, right, MOTORCYCLE)
    print(f"motorcycle pair, {left.shape[1]}x{left.shape[0]}, photos in {photos}")
    print(f"{'method':<34} {'<2%':>7} {'<2% scaled':>11} {'saddle':>7} {'seconds':>8}")
    print(f"{'StereoSGBM, true calibration':<34} {pair_metrics(sgbm, truth)['within']:>7.3f} "
          f"{pair_metrics(median_scaled(sgbm, truth), truth)['within']:>11.3f} {'':>7} {'':>8}")
    for steps in args.adapt:
        out = work / f"adapt{steps}"
        shutil.rmtree(out, ignore_errors=True)
        defaults = ReconstructOptions()
        opts = ReconstructOptions(predict=defaults.predict.with_(adapt=AdaptOptions.photos(steps=steps)))
        t = time.perf_counter()
        reconstruct(photos, out, opts, progress=False)
        seconds = time.perf_counter() - t
        m = pair_metrics(median_scaled(left_depth(out, truth.shape), truth), truth)
        print(f"{f'reconstruct --adapt {steps}':<34} {'':>7} {m['within']:>11.3f} {m['saddle_ratio']:>7.3f} "
              f"{seconds:>8.0f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
