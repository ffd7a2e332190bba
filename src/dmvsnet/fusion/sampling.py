"""Bilinear sampling of depth maps at sub-pixel positions (pixel centres at integers).

Taps outside the image count as 0, so a sample next to the border or to invalid (0) depth is pulled
towards 0 and fails the consistency check, as in the reference fusion. ``quantize`` rounds positions
to 1/32 pixel first, which is what OpenCV's ``remap`` does (the dynamic fusion was defined with it).
"""
from __future__ import annotations

import torch


def sample_bilinear(image: torch.Tensor, x: torch.Tensor, y: torch.Tensor, quantize: bool = False
                    ) -> torch.Tensor:
    """Sample ``image`` ``(B, H, W)`` at positions ``x``, ``y`` ``(B, N)`` -> ``(B, N)``."""
    b, h, w = image.shape
    # positions from points behind/at a camera plane can be non-finite: send them outside the image
    x = torch.nan_to_num(x, nan=-2.0, posinf=-2.0, neginf=-2.0).clamp(-2.0, w + 1.0)
    y = torch.nan_to_num(y, nan=-2.0, posinf=-2.0, neginf=-2.0).clamp(-2.0, h + 1.0)
    if quantize:
        # OpenCV converts to fixed point with 5 fractional bits (round half to even)
        xq = torch.round(x * 32)
        yq = torch.round(y * 32)
        x0, y0 = torch.div(xq, 32, rounding_mode="floor"), torch.div(yq, 32, rounding_mode="floor")
        fx, fy = (xq - x0 * 32) / 32, (yq - y0 * 32) / 32
    else:
        x0, y0 = torch.floor(x), torch.floor(y)
        fx, fy = x - x0, y - y0
    flat = image.reshape(b, h * w)
    out = torch.zeros_like(x)
    for dy, wy in ((0, 1 - fy), (1, fy)):
        for dx, wx in ((0, 1 - fx), (1, fx)):
            xi, yi = x0 + dx, y0 + dy
            inside = (xi >= 0) & (xi <= w - 1) & (yi >= 0) & (yi <= h - 1)
            idx = (yi.clamp(0, h - 1) * w + xi.clamp(0, w - 1)).long()
            tap = torch.gather(flat, 1, idx)
            out = out + torch.where(inside, tap * (wx * wy), torch.zeros_like(tap))
    return out


__all__ = ["sample_bilinear"]
