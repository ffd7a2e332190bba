"""Settings of the test-time adaptation (:mod:`dmvsnet.adaptation`)."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional, Tuple

from dmvsnet.errors import DMVSNetError


@dataclass(frozen=True)
class AdaptOptions:
    """steps: Adam steps on the scene's views (0: no adaptation), one reference view and its sources
    per step, the views in a seeded shuffled order; lr: Adam's learning rate; ssim_weight: the share of
    the SSIM term in the photometric error (the rest is L1); stage_weights: weight of each cascade
    stage's loss, coarsest first (as the supervised training weights its stages); smooth_weight: weight
    of the edge-aware smoothness of each stage's depth (0: none); seed: the order.

    max_h/max_w: the views are shrunk to fit this size for the steps (then floored to multiples of 32,
    as ``predict`` sizes its inputs); None: the inference size. A step costs a forward and backward
    pass, so adapting at the size the weights were trained for and predicting larger keeps the cost
    of adaptation fixed while the depth maps grow."""

    steps: int = 0
    lr: float = 5e-5
    ssim_weight: float = 0.85
    stage_weights: Tuple[float, ...] = (0.5, 1.0, 2.0)
    smooth_weight: float = 0.0
    seed: int = 0
    max_h: Optional[int] = None
    max_w: Optional[int] = None

    @classmethod
    def off(cls) -> "AdaptOptions":
        return cls()

    @classmethod
    def photos(cls, **changes) -> "AdaptOptions":
        """The setting measured on held-out photographic scenes (docs/adaptation.md)."""
        changes.setdefault("steps", 30)
        return cls(**changes).check()

    @property
    def enabled(self) -> bool:
        return self.steps > 0

    def with_(self, **changes) -> "AdaptOptions":
        return replace(self, **changes).check()

    def check(self) -> "AdaptOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting; return self."""
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 0:
            raise DMVSNetError(f"adapt: steps must be an integer of at least 0, got {self.steps!r}")
        if not (isinstance(self.lr, (int, float)) and math.isfinite(self.lr) and self.lr > 0):
            raise DMVSNetError(f"adapt: lr must be a positive number, got {self.lr!r}")
        if not (isinstance(self.ssim_weight, (int, float)) and 0 <= self.ssim_weight <= 1):
            raise DMVSNetError(f"adapt: ssim_weight must be within [0, 1], got {self.ssim_weight!r}")
        weights = tuple(self.stage_weights)
        numbers = all(isinstance(w, (int, float)) and math.isfinite(w) and w >= 0 for w in weights)
        if not weights or not numbers or not any(w > 0 for w in weights):
            raise DMVSNetError(f"adapt: stage_weights must be non-negative numbers, one per cascade stage, "
                               f"not all 0; got {self.stage_weights!r}")
        if not (isinstance(self.smooth_weight, (int, float)) and math.isfinite(self.smooth_weight)
                and self.smooth_weight >= 0):
            raise DMVSNetError(f"adapt: smooth_weight must be a number of at least 0, got "
                               f"{self.smooth_weight!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise DMVSNetError(f"adapt: seed must be an integer, got {self.seed!r}")
        for name in ("max_h", "max_w"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 32):
                raise DMVSNetError(f"adapt: {name} must be None or an integer of at least 32, got {value!r}")
        if (self.max_h is None) != (self.max_w is None):
            raise DMVSNetError("adapt: give both max_h and max_w, or neither")
        return self


__all__ = ["AdaptOptions"]
