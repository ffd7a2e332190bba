"""Images of a source view seen from the reference view through a depth map (differentiable in the
depth): what a self-supervised photometric loss compares with the reference image."""
from __future__ import annotations

from typing import Tuple

import torch
import torch.nn.functional as F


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
    y, x = torch.meshgrid(torch.arange(h, dtype=depth.dtype, device=depth.device),
                          torch.arange(w, dtype=depth.dtype, device=depth.device), indexing="ij")
    d = depth.reshape(b, 1, h * w)
    pixels = torch.stack((x.reshape(-1), y.reshape(-1), torch.ones_like(x).reshape(-1)))  # (3, HW)
    rot, trans = src_from_ref[:, :3, :3].to(depth.dtype), src_from_ref[:, :3, 3:4].to(depth.dtype)
    cam = torch.matmul(rot, pixels.unsqueeze(0).expand(b, 3, -1)) * d + trans  # (B, 3, HW)
    z = cam[:, 2]
    in_front = z > 1e-6
    z = torch.where(in_front, z, torch.ones_like(z))  # (a point behind the camera is masked anyway)
    gx = cam[:, 0] / z / ((w - 1) / 2) - 1
    gy = cam[:, 1] / z / ((h - 1) / 2) - 1
    grid = torch.stack((gx, gy), -1).view(b, h, w, 2)
    warped = F.grid_sample(source, grid.to(source.dtype), mode="bilinear", padding_mode="border",
                           align_corners=True)
    # (a hair of slack: the border pixels themselves land on +-1 up to rounding)
    valid = in_front & (gx.abs() <= 1 + 1e-5) & (gy.abs() <= 1 + 1e-5)
    return warped, valid.view(b, 1, h, w)


__all__ = ["warp_by_depth"]
