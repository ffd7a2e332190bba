"""Differentiable homography warping (paper eq. 1-2): source features sampled at the pixels where the
reference pixels land at each depth hypothesis.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F


def projection_matrix(intrinsic: torch.Tensor, extrinsic: torch.Tensor) -> torch.Tensor:
    """4x4 projection ``[K [R|t]; 0 0 0 1]``.

    Args:
        intrinsic: ``(B, 3, 3)``.  extrinsic: ``(B, 4, 4)`` world-to-camera.
    Returns:
        ``(B, 4, 4)``.
    """
    proj = extrinsic.clone()
    proj[:, :3, :4] = torch.matmul(intrinsic, extrinsic[:, :3, :4])
    return proj


def source_from_reference(src_proj: torch.Tensor, ref_proj: torch.Tensor) -> torch.Tensor:
    """``src_proj @ ref_proj^-1`` ``(B, 4, 4)``: maps ``depth * (x, y, 1, 1/depth)`` of a reference pixel
    to homogeneous source-image coordinates (the matrix COLMAP's learned-MVS interface passes as
    ``source_from_reference``)."""
    return torch.matmul(src_proj, torch.inverse(ref_proj))


def relative_projection(src_from_ref: torch.Tensor):
    """Rotation ``(B, 3, 3)`` and translation ``(B, 3, 1)`` of a :func:`source_from_reference` matrix:
    they map ``depth * (x, y, 1)`` in the reference image to homogeneous source-image coordinates."""
    return src_from_ref[:, :3, :3], src_from_ref[:, :3, 3:4]


def warping_grid(rot: torch.Tensor, trans: torch.Tensor, depth: torch.Tensor, height: int, width: int
                 ) -> torch.Tensor:
    """Normalised sampling grid (``align_corners=True`` convention) of the source view.

    Args:
        rot, trans: from :func:`relative_projection`.
        depth: ``(B, D, H, W)`` hypotheses per reference pixel.
    Returns:
        ``(B, D * H, W, 2)``.
    """
    batch, num_depth = depth.shape[:2]
    dev = depth.device
    y, x = torch.meshgrid(torch.arange(height, dtype=torch.float32, device=dev),
                          torch.arange(width, dtype=torch.float32, device=dev), indexing="ij")
    xyz = torch.stack((x.reshape(-1), y.reshape(-1), torch.ones(height * width, device=dev)))
    rot_xyz = torch.matmul(rot, xyz.unsqueeze(0).expand(batch, 3, -1))  # (B, 3, HW)
    d = depth.reshape(batch, num_depth, -1)
    # per coordinate (B, D, HW) rather than one (B, 3, D, HW) block: fewer and smaller temporaries
    z = rot_xyz[:, 2:3] * d + trans[:, 2:3]
    z = torch.where(z == 0, z + 1e-5, z)  # a point exactly on the source camera plane
    grid = torch.empty(batch, num_depth, height * width, 2, device=dev, dtype=torch.float32)
    for i, size in ((0, width), (1, height)):
        g = rot_xyz[:, i:i + 1] * d + trans[:, i:i + 1]
        g.div_(z).div_((size - 1) / 2).sub_(1)
        grid[..., i] = g
    return grid.view(batch, num_depth * height, width, 2)


def warp_features(src_feature: torch.Tensor, src_from_ref: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
    """Warp source features into the reference frustum.

    Args:
        src_feature: ``(B, C, H, W)``; src_from_ref: ``(B, 4, 4)`` from :func:`source_from_reference`;
        depth: ``(B, D, H, W)``.
    Returns:
        ``(B, C, D, H, W)``; zeros where the source pixel falls outside the image.
    """
    batch, channels, height, width = src_feature.shape
    with torch.no_grad():
        rot, trans = relative_projection(src_from_ref)
        grid = warping_grid(rot, trans, depth, height, width)
    warped = F.grid_sample(src_feature, grid, mode="bilinear", padding_mode="zeros", align_corners=True)
    return warped.view(batch, channels, depth.shape[1], height, width)


__all__ = ["projection_matrix", "source_from_reference", "relative_projection", "warping_grid",
           "warp_features"]
