"""DMVSNet: cascade MVSNet with dual depths and cascade dual-depths (paper sec. 4, Fig. 6)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional

import torch
import torch.nn as nn
import torch.nn.functional as F

from dmvsnet.geometry.homography import projection_matrix
from dmvsnet.model.cost_volume import correlation_volume
from dmvsnet.model.dual_depth import depth_regression, dual_checkerboard_select, interval_confidence, min_select
from dmvsnet.model.features import FeaturePyramid
from dmvsnet.model.hypotheses import cascade_hypotheses, initial_hypotheses, refinement_hypotheses
from dmvsnet.model.options import ModelOptions
from dmvsnet.model.regularization import CostRegNet3d, DualBranch, RefineRegNet


@dataclass
class StageOutput:
    """One cascade stage at resolution (H, W).

    dual: ``(B, 4, H, W)`` first-pass depths (2 per branch); dual_refined: ``(B, 4, H, W)`` cascade
    dual-depth pass; depth: ``(B, H, W)`` selected final depth; confidence: ``(B, H, W)``;
    interval: the stage's hypothesis interval (0-dim tensor).
    """

    dual: torch.Tensor
    dual_refined: torch.Tensor
    depth: torch.Tensor
    confidence: torch.Tensor
    interval: torch.Tensor


@dataclass
class DMVSNetOutput:
    stages: List[StageOutput]

    @property
    def depth(self) -> torch.Tensor:
        """``(B, H, W)`` final depth at full resolution."""
        return self.stages[-1].depth

    @property
    def confidence(self) -> torch.Tensor:
        """``(B, H, W)`` the confidence the release saves (first pass of the last stage)."""
        return self.stages[-1].confidence


class DMVSNet(nn.Module):
    """The network. Submodule names match the released checkpoints (``feature``,
    ``cost_regularization``, ``cost_regularization_refine``)."""

    def __init__(self, options: Optional[ModelOptions] = None):
        super().__init__()
        self.options = options or ModelOptions()
        o = self.options
        self.feature = FeaturePyramid(o.base_channels)
        self.cost_regularization = nn.ModuleList(
            [DualBranch(CostRegNet3d, o.groups, o.base_channels) for _ in o.ndepths])
        self.cost_regularization_refine = nn.ModuleList(
            [DualBranch(RefineRegNet, o.groups, o.base_channels) for _ in o.ndepths])
        self.depth_chunk = 0  # >0 warps that many hypotheses at a time (inference memory bound)

    def forward(self, images: torch.Tensor, intrinsics: torch.Tensor, extrinsics: torch.Tensor,
                planes: torch.Tensor) -> DMVSNetOutput:
        """
        Args:
            images: ``(B, V, 3, H, W)`` in [0, 1], view 0 the reference; H, W multiples of 32.
            intrinsics: ``(B, V, 3, 3)`` at image resolution; extrinsics: ``(B, V, 4, 4)`` world-to-camera.
            planes: ``(B, N)`` plane-sweep depths (:func:`~dmvsnet.model.hypotheses.plane_sweep_depths`).
        """
        o = self.options
        b, v, _, height, width = images.shape
        if height % 32 or width % 32:
            raise ValueError(f"image size must be a multiple of 32, got {height}x{width}")
        plane_interval = (planes[0, -1] - planes[0, 0]) / planes.shape[1]
        features = [self.feature(images[:, i]) for i in range(v)]
        stages: List[StageOutput] = []
        prev_depth = None
        for s, num_depth in enumerate(o.ndepths):
            scale = 2 ** (len(o.ndepths) - 1 - s)
            h, w = height // scale, width // scale
            k = intrinsics.clone()
            k[:, :, :2] = k[:, :, :2] / scale
            projs = [projection_matrix(k[:, i], extrinsics[:, i]) for i in range(v)]
            if s == 0:
                hyp, interval = initial_hypotheses(planes, num_depth, h, w, o.inverse_depth)
            else:
                hyp, interval = cascade_hypotheses(prev_depth.detach(), num_depth,
                                                   o.interval_ratios[s] * plane_interval, o.inverse_depth, (h, w))
            match = [f[s][0] for f in features]
            volume = correlation_volume(match[0], match[1:], projs[0], projs[1:], hyp, o.groups, self.depth_chunk)
            logits = self.cost_regularization[s](volume)
            del volume
            dual = depth_regression(F.softmax(logits, dim=2), hyp)
            del logits
            confidence = interval_confidence(dual.detach(), interval)

            hyp_c = refinement_hypotheses(dual)
            refine = [f[s][1] for f in features]
            volume = correlation_volume(refine[0], refine[1:], projs[0], projs[1:], hyp_c, o.groups,
                                        self.depth_chunk)
            logits = self.cost_regularization_refine[s](volume)
            del volume
            dual_refined = depth_regression(F.softmax(logits * o.refine_temperature, dim=2), hyp_c)
            select = dual_checkerboard_select if o.selection == "checkerboard" else min_select
            depth = select(dual_refined)
            stages.append(StageOutput(dual, dual_refined, depth, confidence, interval))
            prev_depth = depth
        return DMVSNetOutput(stages)


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


__all__ = ["DMVSNet", "DMVSNetOutput", "StageOutput", "count_parameters"]
