"""The training losses of the paper, applied as the released training applies them.

Per stage s (weight w_s = 0.5, 1, 2), on the first pass (``dual``) and on the cascade dual-depth pass
(``dual_refined``) alike:

* L_est (eq. 4): smooth-L1 of every predicted depth to the ground truth;
* L_int (eq. 5): smooth-L1 of each branch's dual-depth interval to its larger deviation from the truth
  (``interval_target``: as released, or with the target detached; see :func:`interval_loss`);
* L_sub: smooth-L1 at the sub-pixel centres (x + 0.5, y + 0.5) of each branch's two checkerboard maps
  (min where x%2 == y%2 and max elsewhere, and the opposite phase), counted where all four
  neighbours are valid.

An extension outside the paper, off by default: L_cov (:func:`coverage_loss`, weight ``coverage_weight``)
penalises the truth outside each branch's interval. Under the three terms above the two depths settle,
for a pixel whose error the network cannot predict, near the 0.38 and 0.62 quantiles of that error, so
about a quarter of the intervals hold the truth however long the network trains (see
``benchmarks/interval_coverage.py``); the checkerboard makes saddle cells only where they do.

"Smooth-L1 over a mask with a weight" is :func:`regression_loss`. A mask without a valid pixel gives
0 (not NaN), so a sample with no ground truth adds nothing.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Tuple

import torch
import torch.nn.functional as F

from dmvsnet.model.dual_depth import checkerboard_mask

STAGE_WEIGHTS: Tuple[float, ...] = (0.5, 1.0, 2.0)


def regression_loss(est: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, weight: float) -> torch.Tensor:
    """``weight * mean over mask of smooth_l1(est, gt)``; 0 when the mask is empty.

    Args:
        est, gt, mask: the same shape; mask bool.
    """
    if not bool(mask.any()):
        return est.sum() * 0.0
    return (F.smooth_l1_loss(est[mask], gt[mask], reduction="none") * weight).mean()


def estimation_loss(depths: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor,
                    weight: float) -> torch.Tensor:
    """L_est (eq. 4) on every predicted depth: the sum over the K depth channels of their masked mean
    smooth-L1 (the release's ``2 * mean`` over each branch's two depths).

    Args:
        depths: ``(B, K, H, W)``; gt ``(B, H, W)``; valid ``(B, H, W)`` bool.
    """
    k = depths.shape[1]
    gt_k = gt.unsqueeze(1).expand_as(depths)
    return k * regression_loss(depths, gt_k, valid.unsqueeze(1).expand_as(depths), weight)


INTERVAL_TARGETS = ("released", "detached")


def interval_loss(pair: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor, weight: float,
                  target: str = "released") -> torch.Tensor:
    """L_int (eq. 5) of one branch: ``|a - b|`` regressed to ``max(|a - gt|, |b - gt|)``.

    ``released``: the target is not detached, as in the authors' release. Then ``|a - b| - max(...)``
    is, wherever the truth lies, minus the distance from the truth to the nearer of a and b, so the term
    only pulls the nearer depth onto the truth; nothing widens an interval that misses the truth.

    ``detached``: the target is a constant, as the paper's text reads the term ("the interval increases
    as the estimated bias increases"): an interval that misses the truth is pushed wider (the two depths
    apart), one that holds it narrower, down to one end on the truth.

    Args:
        pair: ``(B, 2, H, W)`` a branch's two depths; gt, valid ``(B, H, W)``; target: one of
            :data:`INTERVAL_TARGETS`.
    """
    if target not in INTERVAL_TARGETS:
        raise ValueError(f"interval target must be one of {INTERVAL_TARGETS}, got {target!r}")
    a, b = pair[:, 0], pair[:, 1]
    deviation = torch.maximum((a - gt).abs(), (b - gt).abs())
    if target == "detached":
        deviation = deviation.detach()
    return regression_loss((a - b).abs(), deviation, valid, weight)


def coverage_loss(pair: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor, weight: float) -> torch.Tensor:
    """L_cov (not in the paper) of one branch: smooth-L1 of how far the truth lies outside the interval,
    ``relu(min(a, b) - gt) + relu(gt - max(a, b))``, 0 where the interval holds it.

    Each end is pulled outward only where the truth is beyond it, so with L_est (which pulls both ends
    to the truth) an end settles roughly at the ``1 / (2 + w)`` quantile of the error for a coverage weight w:
    the interval widens until it holds the truth at about ``1 - 2 / (2 + w)`` of the pixels.

    Args:
        pair: ``(B, 2, H, W)`` a branch's two depths; gt, valid ``(B, H, W)``.
    """
    lo, hi = pair.min(1)[0], pair.max(1)[0]
    outside = F.relu(lo - gt) + F.relu(gt - hi)
    return regression_loss(outside, torch.zeros_like(outside), valid, weight)


def half_pixel_average(x: torch.Tensor) -> torch.Tensor:
    """Bilinear samples of ``x (B, H, W)`` at ``(x + 0.5, y + 0.5)`` for x < W-1, y < H-1:
    the mean of each 2x2 cell, ``(B, H-1, W-1)``.

    (What ``grid_sample(align_corners=True)`` returns at those points, without its coordinate rounding.)
    """
    return 0.25 * (x[:, :-1, :-1] + x[:, :-1, 1:] + x[:, 1:, :-1] + x[:, 1:, 1:])


def subpixel_loss(depth: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor, weight: float) -> torch.Tensor:
    """L_sub term of one checkerboard map: smooth-L1 between the half-pixel samples of ``depth`` and
    of ``gt``, over the cells whose four pixels are all valid.

    Args:
        depth, gt: ``(B, H, W)``; valid ``(B, H, W)`` bool.
    """
    cell_valid = half_pixel_average(valid.float()) >= 1.0
    return regression_loss(half_pixel_average(depth), half_pixel_average(gt), cell_valid, weight)


def checkerboard_maps(pair: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
    """A branch's two checkerboard depth maps (eq. 6 and its opposite phase): ``where(cb, lo, hi)``
    and ``where(~cb, lo, hi)`` with cb = (x%2 == y%2). pair ``(B, 2, H, W)`` -> two ``(B, H, W)``."""
    lo, hi = pair.min(1)[0], pair.max(1)[0]
    cb = checkerboard_mask(pair.shape[-2], pair.shape[-1], pair.device)
    return torch.where(cb, lo, hi), torch.where(~cb, lo, hi)


@dataclass
class PassLoss:
    """The terms of one pass (0-dim tensors); ``cover`` is 0 unless a coverage weight is given."""

    est: torch.Tensor
    int: torch.Tensor
    sub: torch.Tensor
    cover: torch.Tensor

    @property
    def total(self) -> torch.Tensor:
        return self.est + self.int + self.sub + self.cover


def pass_loss(depths: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor, weight: float,
              geometry: bool = True, interval_target: str = "released",
              coverage_weight: float = 0.0) -> PassLoss:
    """L_est + L_int + L_sub (+ coverage_weight * L_cov) of one pass.

    Args:
        depths: ``(B, K, H, W)``, K = 4 (two branches of two depths), 2 (one branch) or 1 (single
            depth: L_est only); geometry: include L_int and L_sub; interval_target: see
            :func:`interval_loss`; coverage_weight: factor on :func:`coverage_loss` (0: the paper's loss).
    """
    est = estimation_loss(depths, gt, valid, weight)
    zero = est.new_zeros(())
    if not geometry or depths.shape[1] == 1:
        return PassLoss(est, zero, zero, zero)
    if depths.shape[1] % 2:
        raise ValueError(f"dual depths come in pairs per branch, got {depths.shape[1]} channels")
    l_int, l_sub, l_cov = zero, zero, zero
    for pair in depths.split(2, dim=1):
        l_int = l_int + interval_loss(pair, gt, valid, weight, interval_target)
        for phase in checkerboard_maps(pair):
            l_sub = l_sub + subpixel_loss(phase, gt, valid, weight)
        if coverage_weight > 0:
            l_cov = l_cov + coverage_loss(pair, gt, valid, weight * coverage_weight)
    return PassLoss(est, l_int, l_sub, l_cov)


@dataclass
class DMVSNetLoss:
    """Total training loss and its parts summed over stages and passes (0-dim tensors)."""

    total: torch.Tensor
    est: torch.Tensor
    int: torch.Tensor
    sub: torch.Tensor
    cover: torch.Tensor

    def scalars(self) -> dict:
        return {name: float(getattr(self, attr).detach()) for name, attr in
                (("loss", "total"), ("loss_est", "est"), ("loss_int", "int"), ("loss_sub", "sub"),
                 ("loss_cover", "cover"))}


def dmvsnet_loss(stages, depths: Sequence[torch.Tensor], masks: Sequence[torch.Tensor],
                 stage_weights: Sequence[float] = STAGE_WEIGHTS, geometry: bool = True,
                 interval_target: str = "released", coverage_weight: float = 0.0) -> DMVSNetLoss:
    """The training loss over the cascade: sum over stages of w_s (L_est + L_int + L_sub) on the first
    pass and, where the network has it, on the cascade dual-depth pass.

    Args:
        stages: the network's :class:`~dmvsnet.model.network.StageOutput` list (coarse first).
        depths, masks: per stage ``(B, H_s, W_s)`` ground truth and mask (valid where > 0.5).
        geometry: False for the ``no-geometry-loss`` variant (L_est only).
        interval_target: L_int's target as released or detached (:func:`interval_loss`).
        coverage_weight: factor on L_cov (:func:`coverage_loss`); 0, the default, is the paper's loss.
    """
    if not (len(stages) == len(depths) == len(masks) == len(stage_weights)):
        raise ValueError(f"{len(stages)} stages but {len(depths)} depth maps, {len(masks)} masks and "
                         f"{len(stage_weights)} stage weights")
    parts = []
    for stage, gt, mask, w in zip(stages, depths, masks, stage_weights):
        if gt.shape != stage.depth.shape:
            raise ValueError(f"ground truth {tuple(gt.shape)} does not match the stage's "
                             f"{tuple(stage.depth.shape)}")
        valid = mask > 0.5
        for depth_pass in (stage.dual, stage.dual_refined):
            if depth_pass is not None:
                parts.append(pass_loss(depth_pass.float(), gt, valid, w, geometry, interval_target,
                                       coverage_weight))
    est, l_int, l_sub, l_cov = (torch.stack([getattr(p, name) for p in parts]).sum()
                                for name in ("est", "int", "sub", "cover"))
    return DMVSNetLoss(est + l_int + l_sub + l_cov, est, l_int, l_sub, l_cov)


__all__ = ["STAGE_WEIGHTS", "INTERVAL_TARGETS", "regression_loss", "estimation_loss", "interval_loss",
           "coverage_loss", "half_pixel_average", "subpixel_loss", "checkerboard_maps", "PassLoss",
           "pass_loss", "DMVSNetLoss", "dmvsnet_loss"]
