"""Where the losses read the depth maps: the checkerboard maps of a branch, the output depth map, and
bilinear samples inside the 2x2 pixel cells (as fusion reads a depth map between pixel centres)."""
from __future__ import annotations

from typing import Tuple

import torch

from dmvsnet.model.dual_depth import checkerboard_mask, dual_checkerboard_select


def bilinear_in_cells(x: torch.Tensor, u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Bilinear samples of ``x (B, H, W)``, one per 2x2 cell: cell (i, j) is sampled at
    ``(j + u[:, i, j], i + v[:, i, j])`` with u, v ``(B, H-1, W-1)`` in [0, 1]. Returns ``(B, H-1, W-1)``."""
    return ((1 - v) * ((1 - u) * x[:, :-1, :-1] + u * x[:, :-1, 1:])
            + v * ((1 - u) * x[:, 1:, :-1] + u * x[:, 1:, 1:]))


def half_pixel_average(x: torch.Tensor) -> torch.Tensor:
    """Bilinear samples of ``x (B, H, W)`` at ``(x + 0.5, y + 0.5)`` for x < W-1, y < H-1:
    the mean of each 2x2 cell, ``(B, H-1, W-1)``.

    (What ``grid_sample(align_corners=True)`` returns at those points, without its coordinate rounding.)
    """
    return 0.25 * (x[:, :-1, :-1] + x[:, :-1, 1:] + x[:, 1:, :-1] + x[:, 1:, 1:])


def full_cells(valid: torch.Tensor) -> torch.Tensor:
    """``(B, H-1, W-1)`` bool: the 2x2 cells of ``valid (B, H, W)`` whose four pixels are all valid."""
    return half_pixel_average(valid.float()) >= 1.0


def checkerboard_maps(pair: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
    """A branch's two checkerboard depth maps (eq. 6 and its opposite phase): ``where(cb, lo, hi)``
    and ``where(~cb, lo, hi)`` with cb = (x%2 == y%2). pair ``(B, 2, H, W)`` -> two ``(B, H, W)``."""
    lo, hi = pair.min(1)[0], pair.max(1)[0]
    cb = checkerboard_mask(pair.shape[-2], pair.shape[-1], pair.device)
    return torch.where(cb, lo, hi), torch.where(~cb, lo, hi)


def selected_depth(depths: torch.Tensor) -> torch.Tensor:
    """The depth map the network outputs from its K depth channels ``(B, K, H, W)``: eq. 6's
    checkerboard selection (K = 4: :func:`dual_checkerboard_select` over the two branches; K = 2: the
    one branch), or the depth itself (K = 1). Returns ``(B, H, W)``."""
    k = depths.shape[1]
    if k == 4:
        return dual_checkerboard_select(depths)
    if k == 2:
        return checkerboard_maps(depths)[0]
    if k == 1:
        return depths[:, 0]
    raise ValueError(f"expected 1, 2 or 4 depth channels, got {k}")


__all__ = ["bilinear_in_cells", "half_pixel_average", "full_cells", "checkerboard_maps", "selected_depth"]
