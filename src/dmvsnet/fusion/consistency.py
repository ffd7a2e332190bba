"""Geometric consistency between a reference depth map and source depth maps.

A reference pixel is lifted to 3-D with its depth, projected into a source view, the source depth is
interpolated there and lifted back, and the point is projected into the reference view again
(paper Fig. 2). The reprojection distance (pixels) and relative depth difference decide consistency.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Optional, Union

import torch

from dmvsnet.fusion.sampling import sample_bilinear


@dataclass
class Reprojection:
    """Per source view ``(S, N)`` for the N reference pixels: reprojected depth and pixel position,
    the pixel's position in the source view, and the pair's parallax there: how far that position
    moves per unit of log depth, ``|d x_src / d ln d|`` (pixels)."""

    depth: torch.Tensor
    x: torch.Tensor
    y: torch.Tensor
    x_src: torch.Tensor
    y_src: torch.Tensor
    parallax: torch.Tensor


@functools.lru_cache(maxsize=4)
def pixel_grid(height: int, width: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """``(3, H*W)`` homogeneous pixel coordinates ``(x, y, 1)``, row-major (cached: treat as read-only)."""
    y, x = torch.meshgrid(torch.arange(height, device=device, dtype=dtype),
                          torch.arange(width, device=device, dtype=dtype), indexing="ij")
    return torch.stack((x.reshape(-1), y.reshape(-1), torch.ones(height * width, device=device, dtype=dtype)))


def _affine(m: torch.Tensor, t: torch.Tensor, points: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """``m @ points * scale + t`` for ``m`` (S, 3, 3), points (3, N), scale (S or 1, 1, N)."""
    return torch.matmul(m, points).mul_(scale).add_(t)


def _affine_xy(m: torch.Tensor, t: torch.Tensor, x: torch.Tensor, y: torch.Tensor, scale: torch.Tensor
               ) -> torch.Tensor:
    """``m @ (x, y, 1) * scale + t`` for per-view points ``x``, ``y`` (S, N) -> (S, 3, N)."""
    out = m[:, :, 0:1] * x.unsqueeze(1)
    out.addcmul_(m[:, :, 1:2], y.unsqueeze(1)).add_(m[:, :, 2:3])
    return out.mul_(scale).add_(t)


def round_trip_matrices(k_ref: torch.Tensor, e_ref: torch.Tensor, k_src: torch.Tensor, e_src: torch.Tensor):
    """Both legs of the round trip as a 3x3 map and a translation per source view, in float64:
    ``p_src ~ A p_ref d + a`` and ``q_ref ~ B p_src d_src + b`` for homogeneous pixels p.

    Args: k_ref ``(3, 3)``, e_ref ``(4, 4)`` world-to-camera, k_src ``(S, 3, 3)``, e_src ``(S, 4, 4)``.
    Returns: A ``(S, 3, 3)``, a ``(S, 3, 1)``, B ``(S, 3, 3)``, b ``(S, 3, 1)``.
    """
    k_ref64, e_ref64, k_src64, e_src64 = k_ref.double(), e_ref.double(), k_src.double(), e_src.double()
    ref_to_src = e_src64 @ torch.inverse(e_ref64)
    src_to_ref = e_ref64 @ torch.inverse(e_src64)
    a = k_src64 @ ref_to_src[:, :3, :3] @ torch.inverse(k_ref64)
    a_t = k_src64 @ ref_to_src[:, :3, 3:4]
    b = k_ref64 @ src_to_ref[:, :3, :3] @ torch.inverse(k_src64)
    b_t = k_ref64 @ src_to_ref[:, :3, 3:4]
    return a, a_t, b, b_t


def reproject(pix: torch.Tensor, depth_ref: torch.Tensor, k_ref: torch.Tensor, e_ref: torch.Tensor,
              depth_src: torch.Tensor, k_src: torch.Tensor, e_src: torch.Tensor, quantize: bool = False
              ) -> Reprojection:
    """Reference -> source -> reference round trip of N reference pixels.

    Args:
        pix: ``(3, N)`` homogeneous pixel coordinates (x, y, 1) in the reference view (see
            :func:`pixel_grid`); depth_ref: ``(N,)`` their depths;
        k_ref ``(3, 3)``, e_ref ``(4, 4)`` (world-to-camera);
        depth_src: ``(S, Hs, Ws)``; k_src ``(S, 3, 3)``; e_src ``(S, 4, 4)``.
        quantize: sample source depths at 1/32-pixel positions (OpenCV remap), see :mod:`.sampling`.
    """
    dtype = depth_ref.dtype
    a, a_t, b, b_t = (m.to(dtype) for m in round_trip_matrices(k_ref, e_ref, k_src, e_src))
    d = depth_ref.reshape(1, 1, -1)
    ray = torch.matmul(a, pix)  # A p: the source position moves along it as the depth changes
    proj = ray * d + a_t
    inv_z = torch.reciprocal(proj[:, 2])
    x_src, y_src = proj[:, 0].mul_(inv_z), proj[:, 1].mul_(inv_z)
    scale = inv_z * d[:, 0]
    parallax = torch.hypot((ray[:, 0] - x_src * ray[:, 2]) * scale, (ray[:, 1] - y_src * ray[:, 2]) * scale)
    sampled = sample_bilinear(depth_src.to(dtype), x_src, y_src, quantize)
    back = _affine_xy(b, b_t, x_src, y_src, sampled.unsqueeze(1))
    z = back[:, 2]  # K_ref's last row is (0, 0, 1): the projective depth is the camera depth
    # z == 0 gives non-finite positions, which fail every distance test below, as intended
    inv_z = torch.reciprocal(z)
    return Reprojection(z, back[:, 0].mul_(inv_z), back[:, 1].mul_(inv_z), x_src, y_src, parallax)


def reprojection_errors(rep: Reprojection, pix: torch.Tensor, depth_ref: torch.Tensor):
    """``(dist2, depth_diff)`` ``(S, N)``: squared reprojection distance (px^2) and absolute depth
    difference. Tests are written as ``dist2 < t^2`` and ``diff < r * d_ref`` (no square roots or
    divisions per pixel; equivalent for d_ref > 0, and pixels with d_ref <= 0 are never kept)."""
    dx = rep.x - pix[0]
    dy = rep.y - pix[1]
    dist2 = dx.mul_(dx).addcmul_(dy, dy)
    diff = (rep.depth - depth_ref.reshape(1, -1)).abs_()
    return dist2, diff


def depth_tolerance(rel_thresh: float, disparity_px: Optional[float], max_rel_thresh: float,
                    parallax: torch.Tensor) -> Union[float, torch.Tensor]:
    """The relative depth difference a round trip may show, ``(S, N)`` or a number.

    Without ``disparity_px``, the fixed ``rel_thresh`` (MVSNet's 1 %). With it, the depth error that a
    matching error of ``disparity_px`` pixels causes through the pair's ``parallax`` (pixels per unit
    of log depth): ``disparity_px / parallax``, at least ``rel_thresh`` and at most ``max_rel_thresh``.
    Photos taken a small step apart have little parallax, and a fixed 1 % then asks for a precision
    no matcher has; a pair with none says nothing about depth and gets ``max_rel_thresh``.
    """
    if not disparity_px:
        return rel_thresh
    t = torch.where(parallax > 0, disparity_px / parallax, torch.full_like(parallax, max_rel_thresh))
    return t.clamp(min=rel_thresh, max=max_rel_thresh)


def vanilla_consistency(dist2: torch.Tensor, diff: torch.Tensor, depth_ref: torch.Tensor,
                        pix_thresh: float = 1.0, rel_thresh: Union[float, torch.Tensor] = 0.01
                        ) -> torch.Tensor:
    """MVSNet's check: reprojection error < 1 px and relative depth difference < 0.01 (or a per-pixel
    tolerance ``(S, N)``, :func:`depth_tolerance`) -> ``(S, N)`` bool."""
    d = depth_ref.reshape(1, -1)
    return (dist2 < pix_thresh ** 2) & (diff < rel_thresh * d)


def dynamic_levels(dist2: torch.Tensor, diff: torch.Tensor, depth_ref: torch.Tensor, dist_base: float = 0.25,
                   rel_base: float = 1 / 1300, levels=range(2, 11)) -> torch.Tensor:
    """Dynamic check levels (D2HC-RMVSNet): level i passes when dist < i*dist_base and
    rel < i*rel_base. Returns ``(L, S, N)`` bool for levels i = 2..10."""
    d = depth_ref.reshape(1, -1)
    return torch.stack([(dist2 < (i * dist_base) ** 2) & (diff < (i * rel_base) * d) for i in levels])


__all__ = ["Reprojection", "pixel_grid", "round_trip_matrices", "reproject", "reprojection_errors",
           "depth_tolerance", "vanilla_consistency", "dynamic_levels"]
