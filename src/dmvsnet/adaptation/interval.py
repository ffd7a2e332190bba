"""A self-supervised counterpart of the paper's interval loss L_int (eq. 5): the dual depths kept
around the photometrically best depth (``AdaptOptions.bracket_weight``).

Supervised training regresses each branch's interval to its deviation from the true depth. Without
the truth, the photometric loss judges only the selected depth of each pixel, so it pulls the smaller
depth of the checkerboard's "min" pixels and the larger of its "max" pixels onto the same optimum: the
interval collapses and the error stops alternating in sign between neighbours (saddle cells go).

Here, per pixel, the photometric error of the source views is sampled at depths around the current
one (:func:`photometric_profile`); its minimum, refined between samples, is the target's centre and
the extent of the depths whose error is within ``tolerance`` of it, at least one sample step, its
width (:func:`photometric_target`, detached). Each branch's two depths are regressed to
``best - width / 2`` and ``best + width / 2`` (:func:`photometric_interval_loss`). The interval is
centred on the optimum, not merely made to cover it: an interval whose selected end sits on the
optimum covers it too, but then both neighbours' selected depths err the same way and the cells are
one-sided, which is what the term is there to prevent.
"""
from __future__ import annotations

from typing import Sequence, Tuple

import torch
import torch.nn.functional as F

from dmvsnet.adaptation.photometric import reprojection_error

# sampled depths: the current depth times (1 + k * RELATIVE_STEP), k = -SAMPLES_EACH_SIDE ... +
RELATIVE_STEP = 0.005
SAMPLES_EACH_SIDE = 6
TOLERANCE = 0.01  # photometric error (SSIM/L1 mix, images in [0, 1]) above the minimum still plausible
# errors averaged over WINDOW x WINDOW pixels before the minimum is taken: one pixel's error (even over
# SSIM's 3x3 windows) picks a wrong minimum often; its neighbours, moved with it, rarely all do
WINDOW = 5


def photometric_profile(images: torch.Tensor, depth: torch.Tensor, src_from_ref: Sequence[torch.Tensor],
                        ssim_weight: float, step: float = RELATIVE_STEP,
                        each_side: int = SAMPLES_EACH_SIDE, window: int = WINDOW
                        ) -> Tuple[torch.Tensor, torch.Tensor]:
    """The reprojection error of every pixel at depths around ``depth`` (no gradient): sample k moves
    every pixel to ``(1 + k step)`` times its depth, and a pixel's error there is the mean over the
    ``window`` x ``window`` pixels around it that a source sees (the local surface moved as a whole).

    Args:
        images: ``(B, V, 3, H, W)`` at the depth's size, view 0 the reference; depth: ``(B, H, W)``;
        src_from_ref: per source view ``(B, 4, 4)`` at this size; step: relative spacing of the
            samples; each_side: samples on each side of the current depth; window: odd, 1 for none.
    Returns:
        ``(depths (B, K, H, W), errors (B, K, H, W))``, K = 2 each_side + 1, the error +inf where no
        source sees the pixel.
    """
    def box(t: torch.Tensor) -> torch.Tensor:
        return F.avg_pool2d(t.unsqueeze(1), window, 1, window // 2)[:, 0] if window > 1 else t

    with torch.no_grad():
        base = depth.detach()
        factors = 1 + step * torch.arange(-each_side, each_side + 1, dtype=base.dtype, device=base.device)
        depths = base.unsqueeze(1) * factors.view(1, -1, 1, 1)
        errors = []
        for k in range(depths.shape[1]):
            error, seen = reprojection_error(images, depths[:, k], src_from_ref, ssim_weight)
            mean = box(error * seen) / box(seen.to(error.dtype)).clamp_min(1e-12)
            errors.append(torch.where(seen, mean, torch.full_like(error, float("inf"))))
        return depths, torch.stack(errors, 1)


def photometric_target(depths: torch.Tensor, errors: torch.Tensor, tolerance: float = TOLERANCE
                       ) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The photometrically best depth of each pixel and the width of the plausible depths around it.

    best: the sample of least error, moved to the vertex of the parabola through it and its two
    neighbours (at most half a step). width: from the least to the greatest sample whose error is
    within ``tolerance`` of the least, at least one step. A pixel counts where its least error is
    finite and not at either end of the samples (a minimum there is not bracketed by them).

    Args:
        depths, errors: ``(B, K, H, W)`` of :func:`photometric_profile` (depths increasing along K,
            evenly spaced per pixel).
    Returns:
        ``(best (B, H, W), width (B, H, W), counted (B, H, W) bool)``.
    """
    k = depths.shape[1]
    least, index = errors.min(1)
    inner = index.clamp(1, k - 2)
    at = lambda t, i: t.gather(1, i.unsqueeze(1)).squeeze(1)  # noqa: E731
    e_lo, e_mid, e_hi = at(errors, inner - 1), at(errors, inner), at(errors, inner + 1)
    step = depths[:, 1] - depths[:, 0]
    curvature = e_lo - 2 * e_mid + e_hi
    finite = torch.isfinite(e_lo) & torch.isfinite(e_hi) & torch.isfinite(e_mid)
    shift = torch.where(finite & (curvature > 0), 0.5 * (e_lo - e_hi) / curvature.clamp_min(1e-12),
                        torch.zeros_like(curvature)).clamp(-0.5, 0.5)
    best = at(depths, inner) + shift * step
    plausible = errors <= (least + tolerance).unsqueeze(1)
    far, near = torch.full_like(depths, -float("inf")), torch.full_like(depths, float("inf"))
    extent = torch.where(plausible, depths, far).max(1)[0] - torch.where(plausible, depths, near).min(1)[0]
    width = torch.maximum(torch.nan_to_num(extent, nan=0.0, posinf=0.0, neginf=0.0), step)
    counted = torch.isfinite(least) & (index > 0) & (index < k - 1)
    return best, width, counted


def photometric_interval_loss(dual: torch.Tensor, best: torch.Tensor, width: torch.Tensor,
                              counted: torch.Tensor, step: float = RELATIVE_STEP) -> torch.Tensor:
    """Each branch's two depths regressed to ``best -/+ width / 2``: the self-supervised L_int.

    The distances are measured in sample steps of the pixel (``step * best``), so the term is
    independent of the scene's scale; smooth-L1 of them, averaged over the counted pixels and summed
    over the branches.

    Args:
        dual: ``(B, 2 n, H, W)`` n branches of two depths (one pass of a stage; a single-depth pass,
            ``(B, 1, H, W)``, gives 0); best, width: ``(B, H, W)`` detached targets; counted: ``(B, H,
            W)`` bool.
    Returns:
        0-dim tensor (0 where no pixel counts).
    """
    zero = dual.sum() * 0.0
    if dual.shape[1] < 2 or not bool(counted.any()):
        return zero
    unit = (step * best).clamp_min(1e-12)
    target_lo, target_hi = best - width / 2, best + width / 2
    total = zero
    for pair in dual.split(2, dim=1):
        lo, hi = pair.min(1)[0], pair.max(1)[0]
        both = torch.stack(((lo - target_lo) / unit, (hi - target_hi) / unit))[:, counted]
        total = total + F.smooth_l1_loss(both, torch.zeros_like(both), reduction="mean") * 2
    return total


__all__ = ["RELATIVE_STEP", "SAMPLES_EACH_SIDE", "TOLERANCE", "WINDOW", "photometric_profile",
           "photometric_target", "photometric_interval_loss"]
