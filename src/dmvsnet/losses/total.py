"""The training loss over the cascade, and the options that pick its terms.

Per stage s (weight w_s = 0.5, 1, 2), on the first pass (``dual``) and on the cascade dual-depth pass
(``dual_refined``) alike: L_est + L_int + L_sub as the authors release them, plus the terms outside the
paper that :class:`LossOptions` switches on (all off by its defaults).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Tuple

import torch

from dmvsnet.losses.sampling import checkerboard_maps, selected_depth
from dmvsnet.losses.terms import (INTERVAL_TARGETS, coverage_loss, estimation_loss, interpolation_loss,
                                  interval_loss, quantile_interval_loss, subpixel_loss)
from dmvsnet.options import Options

STAGE_WEIGHTS: Tuple[float, ...] = (0.5, 1.0, 2.0)


@dataclass(frozen=True)
class LossOptions(Options):
    """Which terms the loss has. The defaults are the paper's loss as released.

    geometry: L_int and L_sub (False: the ``no-geometry-loss`` variant, L_est only).
    interval_target: L_int's target ``released`` (not detached, as the authors train it), ``detached``
    (:func:`~dmvsnet.losses.terms.interval_loss`), or ``quantile``: L_int replaced by
    :func:`~dmvsnet.losses.terms.quantile_interval_loss` at ``interval_quantile`` (tau, in (0, 0.5)).
    coverage_weight: factor on L_cov (:func:`~dmvsnet.losses.terms.coverage_loss`).
    interp_weight: factor on L_interp (:func:`~dmvsnet.losses.terms.interpolation_loss`) on the output
    depth map, the map fusion reads; it applies to every variant, single-depth too.
    """

    PREFIX = "loss"

    geometry: bool = True
    interval_target: str = "released"
    interval_quantile: float = 0.25
    coverage_weight: float = 0.0
    interp_weight: float = 0.0

    def check(self) -> "LossOptions":
        """Raise one :class:`DMVSNetError` naming the first bad setting and what it allows; return self."""
        self.require_one_of("interval_target", INTERVAL_TARGETS)
        self.require_in_range("interval_quantile", 0.0, 0.5)
        if self.interval_quantile in (0.0, 0.5):
            self.fail(f"interval_quantile must lie strictly between 0 and 0.5, got {self.interval_quantile}")
        self.require_non_negative("coverage_weight", "interp_weight")
        return self


@dataclass
class PassLoss:
    """The terms of one pass (0-dim tensors); a term that is off is 0."""

    est: torch.Tensor
    int: torch.Tensor
    sub: torch.Tensor
    cover: torch.Tensor
    interp: torch.Tensor

    @property
    def total(self) -> torch.Tensor:
        return self.est + self.int + self.sub + self.cover + self.interp


def _interval_term(pair: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor, weight: float,
                   options: LossOptions) -> torch.Tensor:
    if options.interval_target == "quantile":
        return quantile_interval_loss(pair, gt, valid, weight, options.interval_quantile)
    return interval_loss(pair, gt, valid, weight, options.interval_target)


def pass_loss(depths: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor, weight: float,
              options: LossOptions = LossOptions()) -> PassLoss:
    """The loss of one pass at one stage.

    Args:
        depths: ``(B, K, H, W)``, K = 4 (two branches of two depths), 2 (one branch) or 1 (single
            depth: L_est, and L_interp where it is on); gt, valid ``(B, H, W)``; weight: the stage's.
    """
    est = estimation_loss(depths, gt, valid, weight)
    zero = est.new_zeros(())
    interp = zero
    if options.interp_weight > 0:
        interp = interpolation_loss(selected_depth(depths), gt, valid, weight * options.interp_weight)
    if not options.geometry or depths.shape[1] == 1:
        return PassLoss(est, zero, zero, zero, interp)
    if depths.shape[1] % 2:
        raise ValueError(f"dual depths come in pairs per branch, got {depths.shape[1]} channels")
    l_int, l_sub, l_cov = zero, zero, zero
    for pair in depths.split(2, dim=1):
        l_int = l_int + _interval_term(pair, gt, valid, weight, options)
        for phase in checkerboard_maps(pair):
            l_sub = l_sub + subpixel_loss(phase, gt, valid, weight)
        if options.coverage_weight > 0:
            l_cov = l_cov + coverage_loss(pair, gt, valid, weight * options.coverage_weight)
    return PassLoss(est, l_int, l_sub, l_cov, interp)


TERMS = ("est", "int", "sub", "cover", "interp")


@dataclass
class DMVSNetLoss:
    """Total training loss and its parts summed over stages and passes (0-dim tensors)."""

    total: torch.Tensor
    est: torch.Tensor
    int: torch.Tensor
    sub: torch.Tensor
    cover: torch.Tensor
    interp: torch.Tensor

    def scalars(self) -> dict:
        """``loss`` and ``loss_<term>`` as floats (what training logs)."""
        values = {"loss": float(self.total.detach())}
        values.update({f"loss_{name}": float(getattr(self, name).detach()) for name in TERMS})
        return values


def dmvsnet_loss(stages, depths: Sequence[torch.Tensor], masks: Sequence[torch.Tensor],
                 stage_weights: Sequence[float] = STAGE_WEIGHTS,
                 options: LossOptions = LossOptions()) -> DMVSNetLoss:
    """The training loss over the cascade: the sum over stages of w_s times :func:`pass_loss` on the
    first pass and, where the network has it, on the cascade dual-depth pass.

    Args:
        stages: the network's :class:`~dmvsnet.model.network.StageOutput` list (coarse first).
        depths, masks: per stage ``(B, H_s, W_s)`` ground truth and mask (valid where > 0.5).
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
                parts.append(pass_loss(depth_pass.float(), gt, valid, w, options))
    sums = {name: torch.stack([getattr(p, name) for p in parts]).sum() for name in TERMS}
    return DMVSNetLoss(sum(sums.values()), **sums)


__all__ = ["STAGE_WEIGHTS", "LossOptions", "PassLoss", "pass_loss", "TERMS", "DMVSNetLoss", "dmvsnet_loss"]
