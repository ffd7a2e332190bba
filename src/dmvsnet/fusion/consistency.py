"""Geometric consistency between a reference depth map and source depth maps.

A reference pixel is lifted to 3-D with its depth, projected into a source view, the source depth is
interpolated there and lifted back, and the point is projected into the reference view again
(paper Fig. 2). The reprojection distance (pixels) and relative depth difference decide consistency.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from dmvsnet.fusion.sampling import sample_bilinear


@dataclass
class Reprojection:
    """Per source view ``(S, N)`` for the N reference pixels: reprojected depth and pixel position,
    and the pixel's position in the source view."""

    depth: torch.Tensor
    x: torch.Tensor
    y: torch.Tensor
    x_src: torch.Tensor
    y_src: torch.Tensor


def pixel_grid(height: int, width: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """``(3, H*W)`` homogeneous pixel coordinates ``(x, y, 1)``, row-major."""
    y, x = torch.meshgrid(torch.arange(height, device=device, dtype=dtype),
                          torch.arange(width, device=device, dtype=dtype), indexing="ij")
    return torch.stack((x.reshape(-1), y.reshape(-1), torch.ones(height * width, device=device, dtype=dtype)))


def _transform(points: torch.Tensor, m: torch.Tensor) -> torch.Tensor:
    """Apply ``(S, 4, 4)`` rigid transforms to ``(S, 3, N)`` points."""
    return torch.matmul(m[:, :3, :3], points) + m[:, :3, 3:4]


def reproject(depth_ref: torch.Tensor, k_ref: torch.Tensor, e_ref: torch.Tensor, depth_src: torch.Tensor,
              k_src: torch.Tensor, e_src: torch.Tensor, quantize: bool = False) -> Reprojection:
    """Reference -> source -> reference round trip.

    Args:
        depth_ref: ``(H, W)``; k_ref ``(3, 3)``, e_ref ``(4, 4)`` (world-to-camera);
        depth_src: ``(S, Hs, Ws)``; k_src ``(S, 3, 3)``; e_src ``(S, 4, 4)``.
        quantize: sample source depths at 1/32-pixel positions (OpenCV remap), see :mod:`.sampling`.
    """
    dtype, dev = depth_ref.dtype, depth_ref.device
    h, w = depth_ref.shape
    s = depth_src.shape[0]
    # compose the small matrices in float64: cheaper than per-pixel work and removes their rounding
    k_ref64, e_ref64 = k_ref.double(), e_ref.double()
    k_src64, e_src64 = k_src.double(), e_src.double()
    ref_to_src = (e_src64 @ torch.inverse(e_ref64)).to(dtype)
    src_to_ref = (e_ref64 @ torch.inverse(e_src64)).to(dtype)
    inv_k_ref = torch.inverse(k_ref64).to(dtype)
    inv_k_src = torch.inverse(k_src64).to(dtype)

    pix = pixel_grid(h, w, dev, dtype)
    cam_ref = (inv_k_ref @ pix) * depth_ref.reshape(1, -1)
    cam_src = _transform(cam_ref.unsqueeze(0).expand(s, 3, -1), ref_to_src)
    proj = torch.matmul(k_src.to(dtype), cam_src)
    x_src, y_src = proj[:, 0] / proj[:, 2], proj[:, 1] / proj[:, 2]
    sampled = sample_bilinear(depth_src.to(dtype), x_src, y_src, quantize)
    back = torch.matmul(inv_k_src, torch.stack((x_src, y_src, torch.ones_like(x_src)), 1)) * sampled.unsqueeze(1)
    cam_back = _transform(back, src_to_ref)
    proj = torch.matmul(k_ref.to(dtype), cam_back)
    z = torch.where(proj[:, 2] == 0, proj[:, 2] + 1e-5, proj[:, 2])
    return Reprojection(cam_back[:, 2], proj[:, 0] / z, proj[:, 1] / z, x_src, y_src)


def reprojection_errors(rep: Reprojection, depth_ref: torch.Tensor):
    """``(dist, rel)`` ``(S, N)``: reprojection distance in pixels and relative depth difference."""
    h, w = depth_ref.shape
    pix = pixel_grid(h, w, depth_ref.device, rep.x.dtype)
    dist = torch.sqrt((rep.x - pix[0]) ** 2 + (rep.y - pix[1]) ** 2)
    d = depth_ref.reshape(1, -1)
    rel = torch.abs(rep.depth - d) / d
    return dist, rel


def vanilla_consistency(dist: torch.Tensor, rel: torch.Tensor, pix_thresh: float = 1.0,
                        rel_thresh: float = 0.01) -> torch.Tensor:
    """MVSNet's check: reprojection error < 1 px and relative depth difference < 0.01 -> ``(S, N)`` bool."""
    return (dist < pix_thresh) & (rel < rel_thresh)


def dynamic_levels(dist: torch.Tensor, rel: torch.Tensor, dist_base: float = 0.25,
                   rel_base: float = 1 / 1300, levels=range(2, 11)) -> torch.Tensor:
    """Dynamic check levels (D2HC-RMVSNet): level i passes when dist < i*dist_base and
    rel < i*rel_base. Returns ``(L, S, N)`` bool for levels i = 2..10."""
    return torch.stack([(dist < i * dist_base) & (rel < i * rel_base) for i in levels])


__all__ = ["Reprojection", "pixel_grid", "reproject", "reprojection_errors", "vanilla_consistency",
           "dynamic_levels"]
