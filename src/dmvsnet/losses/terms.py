"""The loss terms, one function each, on one branch or one depth map of one pass.

The paper's: L_est (eq. 4, :func:`estimation_loss`), L_int (eq. 5, :func:`interval_loss`), L_sub
(:func:`subpixel_loss`). Outside the paper, each off by default: L_cov (:func:`coverage_loss`), a
quantile interval (:func:`quantile_interval_loss`, in place of L_int) and L_interp
(:func:`interpolation_loss`). "Smooth-L1 over a mask with a weight" is :func:`regression_loss`; a
mask without a valid pixel gives 0 (not NaN), so a sample with no ground truth adds nothing.
"""
from __future__ import annotations

from typing import Optional

import torch
import torch.nn.functional as F

from dmvsnet.losses.sampling import bilinear_in_cells, full_cells, half_pixel_average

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


INTERVAL_TARGETS = ("released", "detached", "quantile")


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
    if target not in INTERVAL_TARGETS[:2]:
        raise ValueError(f"L_int's target must be one of {INTERVAL_TARGETS[:2]}, got {target!r}")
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


def pinball(residual: torch.Tensor, tau: float) -> torch.Tensor:
    """The quantile (pinball) loss of ``residual = truth - estimate``: ``tau * r`` above the estimate,
    ``(tau - 1) * r`` below; its minimiser over a distribution is the tau quantile."""
    return torch.maximum(tau * residual, (tau - 1) * residual)


def quantile_interval_loss(pair: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor, weight: float,
                           tau: float) -> torch.Tensor:
    """A calibrated interval (not in the paper; in place of L_int): the lower depth of a branch trained
    as the tau quantile of the truth and the upper as the 1 - tau quantile (:func:`pinball`), so that
    alone it would hold the truth at 1 - 2 tau of the pixels. L_est, which pulls both depths to the
    truth, narrows it.

    Args:
        pair: ``(B, 2, H, W)`` a branch's two depths; gt, valid ``(B, H, W)``; tau in (0, 0.5).
    """
    if not 0 < tau < 0.5:
        raise ValueError(f"tau must be in (0, 0.5), got {tau}")
    if not bool(valid.any()):
        return pair.sum() * 0.0
    lo, hi = pair.min(1)[0][valid], pair.max(1)[0][valid]
    truth = gt[valid]
    return weight * (pinball(truth - lo, tau) + pinball(truth - hi, 1 - tau)).mean()


def subpixel_loss(depth: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor, weight: float) -> torch.Tensor:
    """L_sub term of one checkerboard map: smooth-L1 between the half-pixel samples of ``depth`` and
    of ``gt``, over the cells whose four pixels are all valid.

    Args:
        depth, gt: ``(B, H, W)``; valid ``(B, H, W)`` bool.
    """
    return regression_loss(half_pixel_average(depth), half_pixel_average(gt), full_cells(valid), weight)


def interpolation_loss(depth: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor, weight: float,
                       generator: Optional[torch.Generator] = None) -> torch.Tensor:
    """L_interp (not in the paper): smooth-L1 between the bilinear interpolation of the output depth
    map and of the truth at one random sub-pixel position in every 2x2 cell whose four pixels are valid.

    Fusion reads a source view's depth map bilinearly where the reference's pixels land, at fractional
    positions spread over the cells; this term trains that quantity directly. Alternating errors in a
    cell lower it only where they cancel under the interpolation weights, so unlike a coverage term it
    cannot buy saddle cells with error. At the cell centre it is L_sub's sample; at a pixel centre, L_est's.

    Args:
        depth, gt: ``(B, H, W)``; valid ``(B, H, W)`` bool; generator: for the positions (None: torch's
            default generator, which training seeds).
    """
    b, h, w = depth.shape
    u, v = torch.rand(2, b, h - 1, w - 1, generator=generator, dtype=depth.dtype).to(depth.device)
    return regression_loss(bilinear_in_cells(depth, u, v), bilinear_in_cells(gt, u, v), full_cells(valid),
                           weight)


__all__ = ["INTERVAL_TARGETS", "regression_loss", "estimation_loss", "interval_loss", "coverage_loss",
           "pinball", "quantile_interval_loss", "subpixel_loss", "interpolation_loss"]
