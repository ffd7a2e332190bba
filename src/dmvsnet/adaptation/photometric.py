"""The self-supervised loss: how well each source image, seen through the predicted depth, matches the
reference image.

The error of a pixel is the usual mix of structural dissimilarity and absolute difference
(``ssim_weight * (1 - SSIM) / 2 + (1 - ssim_weight) * |I_ref - I_src->ref|``, SSIM over 3x3 windows).
Per pixel it keeps the smallest error over the source views: a pixel hidden in one source is usually
seen in another, and the hidden one would otherwise pull the depth away from the surface. Pixels that no
source sees are left out.
"""
from __future__ import annotations

from typing import List, Sequence

import torch
import torch.nn.functional as F

from dmvsnet.geometry.reproject import warp_by_depth

_C1, _C2 = 0.01 ** 2, 0.03 ** 2  # SSIM's constants for images in [0, 1]


def ssim_dissimilarity(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``(1 - SSIM) / 2`` over 3x3 windows (reflected at the border), in [0, 1].

    Args:
        x, y: ``(B, C, H, W)`` in [0, 1].
    Returns:
        ``(B, C, H, W)``.
    """
    def mean3(t: torch.Tensor) -> torch.Tensor:
        return F.avg_pool2d(F.pad(t, (1, 1, 1, 1), mode="reflect"), 3, 1)

    mx, my = mean3(x), mean3(y)
    vx, vy, cov = mean3(x * x) - mx * mx, mean3(y * y) - my * my, mean3(x * y) - mx * my
    ssim = ((2 * mx * my + _C1) * (2 * cov + _C2)) / ((mx * mx + my * my + _C1) * (vx + vy + _C2))
    return ((1 - ssim) / 2).clamp(0, 1)


def photometric_error(reference: torch.Tensor, warped: torch.Tensor, ssim_weight: float) -> torch.Tensor:
    """Per-pixel error of ``warped`` against ``reference`` (both ``(B, C, H, W)``), ``(B, 1, H, W)``."""
    l1 = (reference - warped).abs().mean(1, keepdim=True)
    if ssim_weight == 0:
        return l1
    return ssim_weight * ssim_dissimilarity(reference, warped).mean(1, keepdim=True) + (1 - ssim_weight) * l1


def reprojection_error(images: torch.Tensor, depth: torch.Tensor, src_from_ref: Sequence[torch.Tensor],
                       ssim_weight: float):
    """The smallest photometric error over the source views of each reference pixel.

    Args:
        images: ``(B, V, 3, H, W)`` at the depth's size, view 0 the reference; depth ``(B, H, W)``;
        src_from_ref: per source view ``(B, 4, 4)`` at this size.
    Returns:
        ``(error (B, H, W), seen (B, H, W) bool)``: seen where at least one source sees the pixel.
    """
    reference = images[:, 0]
    errors: List[torch.Tensor] = []
    for i, matrix in enumerate(src_from_ref):
        warped, valid = warp_by_depth(images[:, i + 1], depth, matrix)
        error = photometric_error(reference, warped, ssim_weight)
        errors.append(torch.where(valid, error, torch.full_like(error, float("inf"))))
    error = torch.cat(errors, 1).min(1)[0]
    seen = torch.isfinite(error)
    return torch.where(seen, error, torch.zeros_like(error)), seen


def resized_views(images: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """``(B, V, 3, H, W)`` images at ``height`` x ``width`` (antialiased bilinear; as they are if the size
    is theirs)."""
    b, v = images.shape[:2]
    if images.shape[-2:] == (height, width):
        return images
    flat = F.interpolate(images.flatten(0, 1), size=(height, width), mode="bilinear", align_corners=False,
                         antialias=True)
    return flat.view(b, v, images.shape[2], height, width)


def edge_aware_smoothness(depth: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """Mean first-order gradient of the depth divided by its mean, each difference down-weighted by
    ``exp(-|image difference|)`` (depth may jump where the image has an edge). Dividing by the mean
    makes it independent of the scene's scale and keeps it from rewarding a shrinking depth.

    Args:
        depth: ``(B, H, W)``; image: ``(B, 3, H, W)`` at the depth's size.
    Returns:
        0-dim tensor.
    """
    d = depth / depth.flatten(1).mean(1).clamp_min(1e-6).view(-1, 1, 1)
    gx = (image[..., :, 1:] - image[..., :, :-1]).abs().mean(1)
    gy = (image[..., 1:, :] - image[..., :-1, :]).abs().mean(1)
    dx = (d[..., :, 1:] - d[..., :, :-1]).abs() * torch.exp(-gx)
    dy = (d[..., 1:, :] - d[..., :-1, :]).abs() * torch.exp(-gy)
    return dx.mean() + dy.mean()


def photometric_loss(stage_depths: Sequence[torch.Tensor], images: torch.Tensor,
                     stage_src_from_ref: Sequence[Sequence[torch.Tensor]], stage_weights: Sequence[float],
                     ssim_weight: float, smooth_weight: float = 0.0) -> torch.Tensor:
    """Weighted sum over cascade stages of the mean :func:`reprojection_error` of each stage's depth,
    plus ``smooth_weight`` times its :func:`edge_aware_smoothness`.

    Args:
        stage_depths: per stage (coarsest first) ``(B, h, w)`` selected depth; images ``(B, V, 3, H, W)``
            at full size; stage_src_from_ref: per stage the source-from-reference matrices at its size;
            stage_weights: one per stage.
    Returns:
        0-dim tensor (0 where no pixel is seen by a source).
    """
    if len(stage_weights) != len(stage_depths):
        raise ValueError(f"{len(stage_weights)} stage weights for {len(stage_depths)} stages")
    total = stage_depths[-1].sum() * 0.0
    for depth, matrices, weight in zip(stage_depths, stage_src_from_ref, stage_weights):
        if weight == 0:
            continue
        views = resized_views(images, *depth.shape[-2:])
        error, seen = reprojection_error(views, depth, matrices, ssim_weight)
        if bool(seen.any()):
            total = total + weight * error[seen].mean()
        if smooth_weight:
            total = total + weight * smooth_weight * edge_aware_smoothness(depth, views[:, 0])
    return total


__all__ = ["ssim_dissimilarity", "photometric_error", "reprojection_error", "resized_views",
           "edge_aware_smoothness", "photometric_loss"]
