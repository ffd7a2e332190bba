"""How well the photos determine the focal length: the epipolar fit's cost with the focal length held a
few percent off.

Photos a small step apart can leave the focal length free to trade against the relief of the scene:
the poses then fit the correspondences about as well at a focal length 10-20 % off, and every depth map
bends by the difference. The dense tracks of :mod:`dmvsnet.sfm.flow_refinement` tell: the poses are
fitted again with the focal length held at ``(1 - step)`` and ``(1 + step)`` times the model's, and
the rise of the median Sampson distance over the model's says how sharply the photos pin it down. On
rendered sweeps without EXIF the distance rose 18 % and 45 % at 5 % off where the fitted focal length
was within 0.2 % of the truth, and did not rise (-3 %) where COLMAP's and the refined one were 12 % off
(docs/photos.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Optional, Tuple

import numpy as np

from dmvsnet.sfm.epipolar_fit import CameraSet, fit_cameras, pair_residuals

Pair = Tuple[int, int]
Matches = Dict[Pair, Tuple[np.ndarray, np.ndarray]]

STEP = 0.05  # the focal length held this share off on either side
MIN_RISE = 0.05  # a median Sampson distance that rises less than this share at STEP: not determined


@dataclass(frozen=True)
class FocalProfile:
    """The median Sampson distance (pixels) with the poses fitted at the model's focal length
    (``error``) and at ``(1 -/+ step)`` times it (``lower``, ``upper``); ``exif``: the focal length
    started from the photos' EXIF (which the advice then does not ask for)."""

    step: float
    error: float
    lower: float
    upper: float
    exif: bool = False

    @property
    def rise(self) -> float:
        """The mean relative rise of the distance at ``step`` off: 0.18 means 18 % more."""
        return (self.lower + self.upper) / (2 * self.error) - 1 if self.error > 0 else math.inf

    @property
    def determined(self) -> bool:
        return self.rise >= MIN_RISE

    def describe(self) -> str:
        off = f"{100 * self.step:g} %"
        if self.determined:
            return (f"the photos pin the focal length down (held {off} off, the epipolar distance rises "
                    f"{100 * self.rise:.0f} %)")
        fix = ("photos taken further apart and from more directions fix it" if self.exif else
               "photos with EXIF, or taken further apart and from more directions, fix it")
        return (f"the photos do not pin the focal length down: held {off} off, the epipolar distance rises "
                f"only {100 * self.rise:.0f} %, so depth maps may bend by a few percent; {fix}")


def focal_profile(cameras: CameraSet, matches: Matches, step: float = STEP, max_matches: int = 20_000,
                  evaluations: int = 30, seed: int = 0, exif: bool = False) -> Optional[FocalProfile]:
    """The profile of ``cameras`` (the fitted ones) on at most ``max_matches`` of ``matches``, drawn
    evenly over the pairs; None where no camera's focal length is fitted (lens distortion, whose
    coefficient is tied to the focal length it was estimated with). ``exif``: see FocalProfile."""
    if not cameras.focal_index or not matches:
        return None
    per_pair = max(50, max_matches // len(matches))
    draw = np.random.default_rng(seed)
    sample = {}
    for pair, (points_a, points_b) in matches.items():
        pick = draw.choice(len(points_a), min(per_pair, len(points_a)), replace=False)
        sample[pair] = (points_a[pick], points_b[pick])

    def held_at(factor: float) -> float:
        calibrations = cameras.calibrations.copy()
        calibrations[:, :2, :2] *= factor
        held = CameraSet(cameras.rotations, cameras.centres, calibrations, cameras.camera_of,
                         [False] * len(calibrations))
        return float(np.median(np.abs(pair_residuals(held, fit_cameras(held, sample, evaluations), sample))))

    return FocalProfile(step, held_at(1.0), held_at(1 - step), held_at(1 + step), exif)


__all__ = ["FocalProfile", "focal_profile", "STEP", "MIN_RISE"]
