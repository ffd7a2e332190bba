"""DMVSNet behind COLMAP's learned-MVS interface (:mod:`~dmvsnet.export.colmap_contract`), as one
traceable module for ONNX export.

The mapping onto the network:

- **Images.** The ImageNet normalisation is undone (DMVSNet takes RGB in [0, 1]). The network runs on
  the part of the canvas that holds pixels, rounded up to a multiple of 32, not on the 64-padded
  canvas: a wide band of mean-grey padding would change the features of every pixel near it. The
  extent is found from the data: a uint8 pixel never normalises to exactly 0 (255 times each ImageNet
  mean is not an integer), so the rows and columns that are 0 in every view and channel are padding.
- **Cameras.** DMVSNet's three stages run at 1/4, 1/2 and 1 of the image size: they take the
  ``stage2``, ``stage3`` and ``stage4`` matrices. ``stage1`` (1/8) and the inverse intrinsics are not
  needed and only kept as inputs.
- **Depths.** The 192 values give the range; the network samples its own ``num_depth`` planes over
  ``[depth_values[0], depth_values[-1])`` (uniform in inverse depth where the weights were trained so).
- **Outputs.** Depth and confidence at the padded size, 0 outside the computed block.
"""
from __future__ import annotations

import torch
import torch.nn as nn

from dmvsnet.export.colmap_contract import IMAGENET_MEAN, IMAGENET_STD
from dmvsnet.model import DMVSNet

MULTIPLE = 32  # DMVSNet's size granularity


def _extent(used: torch.Tensor) -> torch.Tensor:
    """Length (int64 0-dim) of ``used`` ``(N,)`` bool up to its last True, rounded up to 32, at least 32."""
    positions = torch.arange(1, used.shape[0] + 1, device=used.device)
    last = (positions * used.to(positions.dtype)).max()
    return torch.clamp((last + MULTIPLE - 1) // MULTIPLE * MULTIPLE, min=MULTIPLE)


def _expand_to(x: torch.Tensor, height: torch.Tensor, width: torch.Tensor, size) -> torch.Tensor:
    """``x`` ``(1, height, width)`` placed at the top left of a zero ``(1, *size)`` map."""
    rows = torch.arange(size[0], device=x.device)
    cols = torch.arange(size[1], device=x.device)
    y = x.index_select(1, torch.clamp(rows, max=height - 1)).index_select(2, torch.clamp(cols, max=width - 1))
    inside = (rows < height).view(1, -1, 1) & (cols < width).view(1, 1, -1)
    return y * inside.to(y.dtype)


def plane_range(depth_values: torch.Tensor, num_depth: int, inverse: bool) -> torch.Tensor:
    """``(1, num_depth)`` planes over ``[first, last)`` of ``depth_values`` ``(1, M)``, as
    :func:`~dmvsnet.model.hypotheses.plane_sweep_depths` samples them (with tensor arithmetic)."""
    first, last = depth_values[:, :1], depth_values[:, -1:]
    steps = torch.arange(num_depth, device=depth_values.device, dtype=depth_values.dtype).view(1, -1)
    if inverse:
        return 1 / (1 / first + steps * ((1 / last - 1 / first) / num_depth))
    return first + steps * ((last - first) / num_depth)


class ColmapOnnxModel(nn.Module):
    """``forward(images, stage1..4, reference_inverse_intrinsics_stage1, depth_values) -> (depth,
    confidence)`` with the shapes of :mod:`~dmvsnet.export.colmap_contract`, for ``num_views`` views."""

    def __init__(self, net: DMVSNet, num_views: int):
        super().__init__()
        if len(net.options.ndepths) != 3:
            raise ValueError("the COLMAP interface maps three cascade stages (1/4, 1/2, 1)")
        self.net = net.eval()
        self.num_views = num_views
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 1, 3, 1, 1), persistent=False)

    def forward(self, images: torch.Tensor, stage1: torch.Tensor, stage2: torch.Tensor, stage3: torch.Tensor,
                stage4: torch.Tensor, reference_inverse_intrinsics: torch.Tensor, depth_values: torch.Tensor):
        size = images.shape[3:]
        used = (images != 0).any(dim=2).any(dim=1)[0]  # (H, W): pixels of any view
        height, width = _extent(used.any(dim=1)), _extent(used.any(dim=0))
        x = images.index_select(3, torch.arange(height, device=images.device))
        x = x.index_select(4, torch.arange(width, device=images.device))
        x = x * self.std + self.mean
        src_from_ref = [[m[:, i] for i in range(self.num_views - 1)] for m in (stage2, stage3, stage4)]
        o = self.net.options
        planes = plane_range(depth_values, o.num_depth, o.inverse_depth)
        out = self.net.forward_relative(x, src_from_ref, planes)
        # stage1 and the inverse intrinsics: part of the interface, not of DMVSNet's computation; a zero
        # term keeps them in the graph (exporters drop unused inputs)
        unused = (stage1.sum() + reference_inverse_intrinsics.sum()) * 0
        depth = _expand_to(out.depth, height, width, size) + unused
        confidence = _expand_to(out.confidence, height, width, size)
        return depth, confidence


__all__ = ["ColmapOnnxModel", "plane_range"]
