"""Settings of the test-time adaptation (:mod:`dmvsnet.adaptation`)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

from dmvsnet.options import Options


@dataclass(frozen=True)
class AdaptOptions(Options):
    """steps: Adam steps on the scene's views (0: no adaptation), one reference view and its sources
    per step, the views in a seeded shuffled order; lr: Adam's learning rate; ssim_weight: the share of
    the SSIM term in the photometric error (the rest is L1); stage_weights: weight of each cascade
    stage's loss, coarsest first (as the supervised training weights its stages); smooth_weight: weight
    of the edge-aware smoothness of each stage's depth (0: none); seed: the order.

    max_h/max_w: the views are shrunk to fit this size for the steps (then floored to multiples of 32,
    as ``predict`` sizes its inputs); None: the inference size. A step costs a forward and backward
    pass, so adapting at the size the weights were trained for and predicting larger keeps the cost
    of adaptation fixed while the depth maps grow.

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
    recompute: bool = False

    @classmethod
    def off(cls) -> "AdaptOptions":
        return cls()

    @classmethod
    def photos(cls, **changes) -> "AdaptOptions":
        """The setting measured on held-out photographic scenes (docs/adaptation.md)."""
        changes.setdefault("steps", 30)
        return cls(**changes)

    @property
    def enabled(self) -> bool:
        return self.steps > 0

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
        if not isinstance(self.recompute, bool):
            self.fail(f"recompute must be True or False, got {self.recompute!r}")
        return self


__all__ = ["AdaptOptions"]
