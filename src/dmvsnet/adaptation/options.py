"""Settings of the test-time adaptation (:mod:`dmvsnet.adaptation`)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

from dmvsnet.options import Options

# which parameters the steps change (dmvsnet.adaptation.subsets)
PARAM_SUBSETS = ("all", "batchnorm", "last-stage")
# which depth of a stage the photometric loss reads (dmvsnet.adaptation.loop.photometric_depths)
PHOTOMETRIC_DEPTHS = ("output", "centre")


@dataclass(frozen=True)
class AdaptOptions(Options):
    """steps: Adam steps on the scene's views (0: no adaptation), one reference view and its sources
    per step, the views in a seeded shuffled order; lr: Adam's learning rate; ssim_weight: the share of
    the SSIM term in the photometric error (the rest is L1); stage_weights: weight of each cascade
    stage's loss, coarsest first (as the supervised training weights its stages); smooth_weight: weight
    of the edge-aware smoothness of each stage's depth (0: none); seed: the order (and the crops).

    max_h/max_w: the views are shrunk to fit this size for the steps (then floored to multiples of 32,
    as ``predict`` sizes its inputs); None: the inference size. A step costs a forward and backward
    pass, so adapting at the size the weights were trained for and predicting larger keeps the cost
    of adaptation fixed while the depth maps grow.

    params: which parameters the steps change (:data:`PARAM_SUBSETS`): ``all``; ``batchnorm``, the
    BatchNorm scales and shifts only; ``last-stage``, the last cascade stage's two 3-D regularisers
    only (the earlier stages then run without a graph, and only the last stage's loss counts).

    crop_h/crop_w: each step takes a random crop of this size (multiples of 32) of the reference view,
    and of each source view the crop around where the reference crop's centre lands at the middle of
    the depth range; views smaller than the crop are taken whole. None: whole views. The depth maps
    are still predicted whole, at the inference size.

    patience: stop early once the mean loss of the last ``patience`` steps is less than ``min_delta``
    (a fraction) below the mean of the ``patience`` steps before them (0: run all ``steps``).

    consistency_weight: weight of the cross-view geometric consistency of the last stage's depth
    (:mod:`dmvsnet.adaptation.consistency`; 0: none). bracket_weight: weight of the interval term that
    keeps each branch's two depths around the photometrically best depth
    (:func:`~dmvsnet.adaptation.interval.photometric_interval_loss`; 0: none).

    photometric_depth: which depth of each stage the photometric loss reads (:data:`PHOTOMETRIC_DEPTHS`):
    ``output``, the stage's selected depth (the checkerboard selection pulls each branch's lower depth
    to the photometric optimum at half the pixels and its upper depth at the other half, which closes
    the interval); ``centre``, the middle of each pixel's dual-depth interval (moves the interval,
    leaves its width to the network).

    recompute: the 3-D regularisers keep only their input for the backward pass and recompute the
    rest there (about half again the time of a step, under half its peak memory)."""

    PREFIX = "adapt"

    steps: int = 0
    lr: float = 5e-5
    ssim_weight: float = 0.85
    stage_weights: Tuple[float, ...] = (0.5, 1.0, 2.0)
    smooth_weight: float = 0.0
    seed: int = 0
    max_h: Optional[int] = None
    max_w: Optional[int] = None
    params: str = "all"
    crop_h: Optional[int] = None
    crop_w: Optional[int] = None
    patience: int = 0
    min_delta: float = 0.01
    consistency_weight: float = 0.0
    bracket_weight: float = 0.0
    photometric_depth: str = "output"
    recompute: bool = False

    @classmethod
    def off(cls) -> "AdaptOptions":
        return cls()

    @classmethod
    def photos(cls, **changes) -> "AdaptOptions":
        """The setting chosen on held-out photographic scenes (docs/adaptation.md): 8 steps on crops of
        the shipped weights' size (256x320), the BatchNorm scales and shifts only, at lr 1e-3, the
        photometric loss read at the centre of each dual-depth interval (which keeps the interval),
        the 3-D regularisers recomputed in the backward pass (the same gradients in less memory, for a
        little more time: docs/adaptation.md)."""
        for name, value in (("steps", 8), ("lr", 1e-3), ("params", "batchnorm"), ("crop_h", 256),
                            ("crop_w", 320), ("photometric_depth", "centre"), ("recompute", True)):
            changes.setdefault(name, value)
        return cls(**changes)

    @property
    def enabled(self) -> bool:
        return self.steps > 0

    @property
    def crop(self) -> Optional[Tuple[int, int]]:
        """(height, width) of the random crops, or None."""
        return None if self.crop_h is None else (self.crop_h, self.crop_w)

    def check(self) -> "AdaptOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting; return self."""
        self.require_int("steps", at_least=0)
        if not (isinstance(self.lr, (int, float)) and math.isfinite(self.lr) and self.lr > 0):
            self.fail(f"lr must be a positive number, got {self.lr!r}")
        self.require_in_range("ssim_weight", 0, 1)
        weights = tuple(self.stage_weights)
        numbers = all(isinstance(w, (int, float)) and math.isfinite(w) and w >= 0 for w in weights)
        if not weights or not numbers or not any(w > 0 for w in weights):
            self.fail(f"stage_weights must be non-negative numbers, one per cascade stage, not all 0; "
                      f"got {self.stage_weights!r}")
        self.require_non_negative("smooth_weight")
        self.require_int("seed")
        for name in ("max_h", "max_w"):
            self.require_int(name, at_least=32, optional=True)
        if (self.max_h is None) != (self.max_w is None):
            self.fail("give both max_h and max_w, or neither")
        self.require_one_of("params", PARAM_SUBSETS, "parameter subset (params)")
        self.require_one_of("photometric_depth", PHOTOMETRIC_DEPTHS)
        for name in ("crop_h", "crop_w"):
            self.require_int(name, at_least=32, optional=True)
            value = getattr(self, name)
            if value is not None and value % 32:
                self.fail(f"{name} must be a multiple of 32 (the network's input), got {value}")
        if (self.crop_h is None) != (self.crop_w is None):
            self.fail("give both crop_h and crop_w, or neither")
        self.require_int("patience", at_least=0)
        self.require_in_range("min_delta", 0, 1)
        self.require_non_negative("consistency_weight", "bracket_weight")
        if not isinstance(self.recompute, bool):
            self.fail(f"recompute must be True or False, got {self.recompute!r}")
        return self


__all__ = ["AdaptOptions", "PARAM_SUBSETS", "PHOTOMETRIC_DEPTHS"]
