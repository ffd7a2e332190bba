"""Depth metrics logged during training and validation (DTU units: millimetres).

Each is computed per image over its valid pixels (an image without valid pixels counts 0, as the
release counts it) and summed over the batch; :class:`MetricSum` turns the sums into means. The
shares follow :func:`dmvsnet.evaluation.depth_metrics.within`; they are logged under the released
names (``thres2mm_error``: the share *not* within 2 mm), which the TensorBoard tags of every run keep.
"""
from __future__ import annotations

from typing import Dict, Sequence

import torch

from dmvsnet.evaluation.depth_metrics import within

THRESHOLDS: Sequence[float] = (2.0, 4.0, 8.0)


@torch.no_grad()
def depth_metric_sums(depth: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor,
                      thresholds: Sequence[float] = THRESHOLDS) -> Dict[str, torch.Tensor]:
    """Per-image metrics summed over the batch.

    ``abs_depth_error``: mean |depth - gt|; ``thres{t}mm_error``: share of pixels not within t
    (1 - the share :func:`~dmvsnet.evaluation.depth_metrics.within` t).

    Args:
        depth, gt: ``(B, H, W)``; valid ``(B, H, W)`` bool.
    Returns:
        name -> 0-dim tensor (sum over the B images), plus ``images`` = B.
    """
    err = (depth.float() - gt.float()).abs()
    count = valid.flatten(1).sum(1)
    has = count > 0
    denom = count.clamp(min=1).float()
    out = {"abs_depth_error": torch.where(has, (err * valid).flatten(1).sum(1) / denom, 0.0).sum()}
    for t in thresholds:
        inside = (within(err, t) & valid).flatten(1).sum(1)
        out[f"thres{t:g}mm_error"] = torch.where(has, (count - inside).float() / denom, 0.0).sum()
    out["images"] = torch.tensor(float(depth.shape[0]), device=depth.device)
    return out


class MetricSum:
    """Running sums of named values with an ``images`` count; ``means()`` divides by it."""

    def __init__(self):
        self.sums: Dict[str, float] = {}

    def add(self, values: Dict[str, float]) -> None:
        for k, v in values.items():
            self.sums[k] = self.sums.get(k, 0.0) + float(v)

    def means(self) -> Dict[str, float]:
        n = self.sums.get("images", 0.0)
        return {k: v / n for k, v in self.sums.items() if k != "images"} if n else {}


__all__ = ["THRESHOLDS", "depth_metric_sums", "MetricSum"]
