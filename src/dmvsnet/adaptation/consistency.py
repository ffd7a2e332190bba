"""Cross-view geometric consistency: where view i's depth puts a point, view j's depth should put it
too (``AdaptOptions.consistency_weight``).

A step predicts one reference view, so the other views' depths come from the steps that last took
them as reference (:class:`DepthMemory`, detached): the term pulls the reference's depth towards the
surface the rest of the scene agrees on, where the photometric loss is flat (little texture, little
parallax). Errors above ``cap`` (relative) are left out: they are occlusions or views still far off,
where agreement is not what the depth should have.
"""
from __future__ import annotations

from typing import Dict, Optional, Sequence, Tuple

import numpy as np
import torch
import torch.nn.functional as F

from dmvsnet.geometry.homography import projection_matrix, relative_projection, source_from_reference


class DepthMemory:
    """The last depth predicted for each view, at the size of its whole (uncropped) view, with that
    view's intrinsics and extrinsic; pixels never predicted yet are unknown."""

    def __init__(self) -> None:
        self._maps: Dict[int, Tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]] = {}

    def store(self, view: int, depth: torch.Tensor, origin: Tuple[int, int], size: Tuple[int, int],
              intrinsic: np.ndarray, extrinsic: np.ndarray) -> None:
        """Record ``depth`` ``(h, w)`` (detached), predicted on the crop at ``origin`` ``(y0, x0)`` of
        view ``view``, whose whole size is ``size`` with ``intrinsic`` ``(3, 3)`` and ``extrinsic``
        ``(4, 4)`` at that size."""
        if view not in self._maps:
            self._maps[view] = (torch.zeros(size), torch.zeros(size, dtype=torch.bool),
                                torch.from_numpy(np.asarray(intrinsic, np.float32)),
                                torch.from_numpy(np.asarray(extrinsic, np.float32)))
        values, known, _, _ = self._maps[view]
        (y0, x0), (h, w) = origin, depth.shape[-2:]
        d = depth.detach().float().cpu()
        values[y0:y0 + h, x0:x0 + w] = d
        known[y0:y0 + h, x0:x0 + w] = torch.isfinite(d) & (d > 0)

    def get(self, view: int) -> Optional[Tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]]:
        """``(depth (H, W), known (H, W) bool, intrinsic (3, 3), extrinsic (4, 4))`` or None."""
        return self._maps.get(view)


def pixel_projection(depth: torch.Tensor, other_from_ref: torch.Tensor
                     ) -> Tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Where each reference pixel at its depth lands in another view.

    Args:
        depth: ``(B, H, W)``; other_from_ref: ``(B, 4, 4)``
            (:func:`~dmvsnet.geometry.homography.source_from_reference`).
    Returns:
        ``(x, y, z)``, each ``(B, H, W)``: the other view's pixel coordinates and the point's depth there.
    """
    b, h, w = depth.shape
    rot, trans = relative_projection(other_from_ref.to(depth.dtype))
    y, x = torch.meshgrid(torch.arange(h, dtype=depth.dtype, device=depth.device),
                          torch.arange(w, dtype=depth.dtype, device=depth.device), indexing="ij")
    rays = torch.stack((x, y, torch.ones_like(x))).view(1, 3, h * w)
    p = torch.matmul(rot, rays) * depth.view(b, 1, h * w) + trans  # (B, 3, HW)
    z = p[:, 2].view(b, h, w)
    safe = torch.where(z.abs() < 1e-6, torch.full_like(z, 1e-6), z)
    return p[:, 0].view(b, h, w) / safe, p[:, 1].view(b, h, w) / safe, z


def consistency_error(depth: torch.Tensor, other_depth: torch.Tensor, other_known: torch.Tensor,
                      other_from_ref: torch.Tensor, cap: float) -> Tuple[torch.Tensor, torch.Tensor]:
    """Relative disagreement of the reference depth with another view's depth map.

    A reference pixel at depth d lands in the other view at (x, y) with depth z there; the other view's
    map says D(x, y) (bilinear, all four taps known). The error is ``|z - D| / D``; the landing point
    is taken from the detached depth, so the gradient moves d only through z.

    Args:
        depth: ``(B, H, W)`` reference depth; other_depth, other_known: ``(B, H', W')`` the other
            view's map and where it is known; other_from_ref: ``(B, 4, 4)`` from the reference image
            (at depth's size) to the other image (at its map's size); cap: errors above it are left out.
    Returns:
        ``(error (B, H, W), counted (B, H, W) bool)``.
    """
    with torch.no_grad():
        x, y, _ = pixel_projection(depth.detach(), other_from_ref)
        hh, ww = other_depth.shape[-2:]
        grid = torch.stack((2 * x / max(ww - 1, 1) - 1, 2 * y / max(hh - 1, 1) - 1), -1)
        known = other_known.to(depth.dtype).unsqueeze(1)
        filled = torch.where(other_known, other_depth, torch.zeros_like(other_depth)).to(depth.dtype)
        weight = F.grid_sample(known, grid, mode="bilinear", padding_mode="zeros", align_corners=True)[:, 0]
        sampled = F.grid_sample(filled.unsqueeze(1), grid, mode="bilinear", padding_mode="zeros",
                                align_corners=True)[:, 0]
        inside = (grid.abs() <= 1).all(-1) & (weight > 0.999)
        target = torch.where(inside, sampled, torch.ones_like(sampled))
    _, _, z = pixel_projection(depth, other_from_ref)
    error = (z - target).abs() / target
    counted = inside & (z > 0) & (target > 0) & (error.detach() < cap)
    return torch.where(counted, error, torch.zeros_like(error)), counted


def consistency_loss(depth: torch.Tensor, view_ids: Sequence[int], intrinsic: torch.Tensor,
                     extrinsic: torch.Tensor, memory: DepthMemory, cap: float = 0.05) -> torch.Tensor:
    """Mean :func:`consistency_error` of the reference ``depth`` ``(1, H, W)`` against every other
    view of ``view_ids`` (reference first) that ``memory`` holds; 0 where none is held or no pixel
    counts.

    Args:
        intrinsic: ``(1, 3, 3)`` of the reference at depth's size; extrinsic: ``(1, 4, 4)``.
    """
    ref_proj = projection_matrix(intrinsic.float(), extrinsic.float())
    total, count = depth.sum() * 0.0, 0
    for view in dict.fromkeys(view_ids[1:]):  # (a source repeated to fill the views counts once)
        held = memory.get(view)
        if held is None or view == view_ids[0]:
            continue
        other, known, k, e = held
        matrix = source_from_reference(projection_matrix(k[None], e[None]), ref_proj)
        error, counted = consistency_error(depth, other[None], known[None], matrix, cap)
        if bool(counted.any()):
            total = total + error[counted].mean()
            count += 1
    return total / max(count, 1)


__all__ = ["DepthMemory", "pixel_projection", "consistency_error", "consistency_loss"]
