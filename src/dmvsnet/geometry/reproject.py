"""Images of a source view seen from the reference view through a depth map (differentiable in the
depth): what a self-supervised photometric loss compares with the reference image."""
from __future__ import annotations

from typing import Tuple

import torch
import torch.nn.functional as F

from dmvsnet.geometry.homography import relative_projection, warping_grid


def warp_by_depth(source: torch.Tensor, depth: torch.Tensor, src_from_ref: torch.Tensor
                  ) -> Tuple[torch.Tensor, torch.Tensor]:
    """The ``source`` image sampled where each reference pixel lands at its depth.

    A reference pixel (x, y) at depth d is ``d * (x, y, 1, 1/d)`` in the homogeneous coordinates of
    :func:`~dmvsnet.geometry.homography.source_from_reference`; the matrix takes it to the source image.

    Args:
        source: ``(B, C, H, W)``; depth: ``(B, H, W)`` of the reference view at the same size;
        src_from_ref: ``(B, 4, 4)`` at this resolution.
    Returns:
        ``(warped (B, C, H, W), valid (B, 1, H, W) bool)``: valid where the point lies in front of the
        source camera and projects inside its image.
    """
    b, h, w = depth.shape
    rot, trans = relative_projection(src_from_ref.to(depth.dtype))
    grid = warping_grid(rot, trans, depth.unsqueeze(1), h, w).view(b, h, w, 2)
    # the grid does not say which points lie behind the source camera; their depth there does
    y, x = torch.meshgrid(torch.arange(h, dtype=depth.dtype, device=depth.device),
                          torch.arange(w, dtype=depth.dtype, device=depth.device), indexing="ij")
    z = (rot[:, 2, 0, None, None] * x + rot[:, 2, 1, None, None] * y + rot[:, 2, 2, None, None]) * depth \
        + trans[:, 2, 0, None, None]
    warped = F.grid_sample(source, grid.to(source.dtype), mode="bilinear", padding_mode="border",
                           align_corners=True)
    # (a hair of slack: the border pixels themselves land on +-1 up to rounding)
    inside = (grid.abs() <= 1 + 1e-5).all(-1)
    return warped, (inside & (z > 1e-6)).view(b, 1, h, w)
