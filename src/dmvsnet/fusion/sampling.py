"""Bilinear sampling of depth maps at sub-pixel positions (pixel centres at integers).

Taps outside the image count as 0, so a sample next to the border or to invalid (0) depth is pulled
towards 0 and fails the consistency check, as in the reference fusion. ``quantize`` rounds positions
to 1/32 pixel first, which is what OpenCV's ``remap`` does (the dynamic fusion was defined with it).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F


def sample_bilinear(image: torch.Tensor, x: torch.Tensor, y: torch.Tensor, quantize: bool = False
                    ) -> torch.Tensor:
    """Sample ``image`` ``(B, H, W)`` at positions ``x``, ``y`` ``(B, N)`` -> ``(B, N)``."""
    b, h, w = image.shape
    # positions of points behind/at a camera plane can be non-finite: send them outside the image
    x = torch.nan_to_num(x, nan=-2.0, posinf=-2.0, neginf=-2.0)
    y = torch.nan_to_num(y, nan=-2.0, posinf=-2.0, neginf=-2.0)
    if quantize:  # OpenCV's fixed point: 5 fractional bits, round half to even
        x = torch.round(x * 32) / 32
        y = torch.round(y * 32) / 32
    grid = torch.empty(b, 1, x.shape[1], 2, dtype=x.dtype, device=x.device)
    torch.div(x, (w - 1) / 2, out=grid[:, 0, :, 0]).sub_(1)
    torch.div(y, (h - 1) / 2, out=grid[:, 0, :, 1]).sub_(1)
    out = F.grid_sample(image.unsqueeze(1), grid, mode="bilinear", padding_mode="zeros", align_corners=True)
    return out.view(b, -1)


__all__ = ["sample_bilinear"]
