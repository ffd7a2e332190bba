"""DMVSNet: cascade MVSNet with dual depths and cascade dual-depths (paper sec. 4, Fig. 6)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Sequence

import torch
import torch.nn as nn
import torch.nn.functional as F

from dmvsnet.geometry.camera import scaled_intrinsics
from dmvsnet.geometry.homography import projection_matrix, source_from_reference
from dmvsnet.model.banded import BAND_BYTES
from dmvsnet.model.compiled_correlation import fused_correlation_volume
from dmvsnet.model.cost_volume import correlation_volume
from dmvsnet.model.dual_depth import depth_regression, interval_confidence
from dmvsnet.model.features import FeaturePyramid
from dmvsnet.model.hypotheses import (cascade_hypotheses, depth_floor, initial_hypotheses,
                                      refinement_hypotheses)
from dmvsnet.model.options import ModelOptions
from dmvsnet.model.trainable_correlation import trainable_correlation_volume
from dmvsnet.model.regularization import CostRegNet3d, DualBranch, RefineRegNet, SingleBranch
from dmvsnet.model.variants import (as_two_branches, centred_cascade_hypotheses, centred_initial_hypotheses,
                                    photometric_confidence, select_depth)


@dataclass
class StageOutput:
    """One cascade stage at resolution (H, W).

    dual: ``(B, 4, H, W)`` first-pass depths (2 per branch; ``(B, 2, H, W)`` for the single-branch
    variant, ``(B, 1, H, W)`` for single-depth); dual_refined: the cascade dual-depth pass, same shape
    (None for the variants without it); depth: ``(B, H, W)`` selected final depth; confidence: ``(B, H, W)``;
    interval: the stage's hypothesis interval (0-dim tensor).
    """

    dual: torch.Tensor
    dual_refined: Optional[torch.Tensor]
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
        spec = o.spec
        # the second half of the doubled features only feeds the cascade dual-depth pass
        self.feature = FeaturePyramid(o.base_channels, doubled=spec.cascade)
        branches = DualBranch if spec.dual_branch else SingleBranch
        self.cost_regularization = nn.ModuleList(
            [branches(CostRegNet3d, o.groups, o.base_channels, spec.depths_per_branch) for _ in o.ndepths])
        # empty (no weights) for the variants without cascade dual-depths
        self.cost_regularization_refine = nn.ModuleList(
            [branches(RefineRegNet, o.groups, o.base_channels, 2) for _ in o.ndepths] if spec.cascade else [])
        # set by dmvsnet.model.inference_rewrite.prepare_for_inference: the compiled warp-and-correlate
        # for float32 CPU inference (the module's weights are then folded and it is for inference only)
        self.fast_inference = False
        # True: training on the CPU warps and correlates in the compiled loop with its own backward
        # (faster steps: docs/training.md, "Training on a CPU"). Off by default: a run resumed in another
        # process then differed from an uninterrupted one at 1e-6 (tests/training/test_resume.py, under
        # pytest -n 2), so exact resume would not hold; grid_sample's backward repeats bit for bit.
        self.compiled_training = False

    @property
    def variant(self) -> str:
        return self.options.variant

    def forward(self, images: torch.Tensor, intrinsics: torch.Tensor, extrinsics: torch.Tensor,
                planes: torch.Tensor) -> DMVSNetOutput:
        """
        Args:
            images: ``(B, V, 3, H, W)`` in [0, 1], view 0 the reference; H, W multiples of 32.
            intrinsics: ``(B, V, 3, 3)`` at image resolution; extrinsics: ``(B, V, 4, 4)`` world-to-camera.
            planes: ``(B, N)`` plane-sweep depths (:func:`~dmvsnet.model.hypotheses.plane_sweep_depths`).
        """
        n = len(self.options.ndepths)
        rel = [self.source_from_reference(intrinsics, extrinsics, 2 ** (n - 1 - s)) for s in range(n)]
        return self.forward_relative(images, rel, planes)

    def forward_relative(self, images: torch.Tensor, src_from_ref: Sequence[Sequence[torch.Tensor]],
                         planes: torch.Tensor) -> DMVSNetOutput:
        """:meth:`forward` given each stage's source-from-reference matrices instead of the cameras.

        Args:
            images: ``(B, V, 3, H, W)`` as in :meth:`forward`.
            src_from_ref: per stage (coarsest first, at 1/4, 1/2, 1 of the image size), per source view,
                ``(B, 4, 4)`` from :func:`~dmvsnet.geometry.homography.source_from_reference`.
            planes: ``(B, N)`` as in :meth:`forward`.
        """
        o = self.options
        spec = o.spec
        b, v, _, height, width = images.shape
        if height % 32 or width % 32:
            raise ValueError(f"image size must be a multiple of 32, got {height}x{width}")
        plane_interval = (planes[0, -1] - planes[0, 0]) / planes.shape[1]
        features, fine_inputs = self._features(images)
        stages: List[StageOutput] = []
        floor = depth_floor(planes)
        prev_depth = None
        for s, num_depth in enumerate(o.ndepths):
            scale = 2 ** (len(o.ndepths) - 1 - s)
            h, w = height // scale, width // scale
            projs = src_from_ref[s]
            if s == 0:
                initial = initial_hypotheses if spec.dual_depth else centred_initial_hypotheses
                hyp, interval = initial(planes, num_depth, h, w, o.inverse_depth)
            else:
                cascade = cascade_hypotheses if spec.dual_depth else centred_cascade_hypotheses
                hyp, interval = cascade(prev_depth.detach(), num_depth, o.interval_ratios[s] * plane_interval,
                                        o.inverse_depth, (h, w), floor)
            if features[0][s] is None:  # the finest level, computed when its stage begins
                for i, f in enumerate(features):
                    f[s] = self.feature.fine_level(images[:, i], fine_inputs[i], BAND_BYTES)
                    fine_inputs[i] = None
            match = [f[s][0] for f in features]
            volume = self._volume(match, projs, hyp)
            logits = self.cost_regularization[s](volume)
            del volume
            prob = F.softmax(logits, dim=2)
            del logits
            dual = depth_regression(prob, hyp)
            if spec.dual_depth:
                confidence = interval_confidence(dual.detach(), interval)
            else:
                confidence = photometric_confidence(prob.detach())
            del prob
            dual_refined = None
            if spec.cascade:
                dual_refined = self._cascade_dual_depths(s, dual, features, projs, floor)
            depth = select_depth(dual if dual_refined is None else dual_refined, o.selection)
            stages.append(StageOutput(dual, dual_refined, depth, confidence, interval))
            prev_depth = depth
            for f in features:  # this stage's maps are done with (in inference, their memory is freed)
                f[s] = None
        return DMVSNetOutput(stages)

    def _features(self, images: torch.Tensor):
        """Per view, the pyramid's levels (coarsest first). In fast inference the finest level is left
        None, to be computed when its stage begins from the second list's maps: until then a
        prediction holds a quarter of its size per view."""
        v = images.shape[1]
        if self.fast_inference and not torch.is_grad_enabled() and hasattr(self.feature, "coarse_levels"):
            parts = [self.feature.coarse_levels(images[:, i]) for i in range(v)]
            return [list(levels) + [None] for levels, _ in parts], [inner for _, inner in parts]
        return [list(self.feature(images[:, i])) for i in range(v)], []

    @staticmethod
    def source_from_reference(intrinsics: torch.Tensor, extrinsics: torch.Tensor, scale: int
                              ) -> List[torch.Tensor]:
        """Per source view ``(B, 4, 4)`` source-from-reference matrices at 1/``scale`` resolution, in
        float32 even under autocast (a bfloat16 matrix product would move the warped pixels by whole
        pixels)."""
        with torch.autocast(intrinsics.device.type, enabled=False):
            # 1 / scale is a power of two, so the product is the quotient the release takes
            k = scaled_intrinsics(intrinsics.float(), 1.0 / scale)
            e = extrinsics.float()
            projs = [projection_matrix(k[:, i], e[:, i]) for i in range(k.shape[1])]
            return [source_from_reference(p, projs[0]) for p in projs[1:]]

    def _volume(self, features: List[torch.Tensor], projs: List[torch.Tensor], hyp: torch.Tensor
                ) -> torch.Tensor:
        """Cost volume of the reference ``features[0]`` against the source views; the compiled fused
        warp-and-correlate on CPU once
        :func:`~dmvsnet.model.inference_rewrite.prepare_for_inference` has run."""
        ref, srcs, groups = features[0], features[1:], self.options.groups
        if (self.fast_inference and not torch.is_grad_enabled()
                and hyp.device.type == "cpu" and hyp.dtype == torch.float32 and ref.dtype == torch.float32):
            return fused_correlation_volume(ref, srcs, projs, hyp, groups)
        # (not under CPU autocast: bf16 gradients are left to grid_sample's own backward)
        if (torch.is_grad_enabled() and hyp.device.type == "cpu" and self.compiled_training
                and not torch.is_autocast_enabled("cpu")):
            return trainable_correlation_volume(ref, srcs, projs, hyp, groups)
        return correlation_volume(ref, srcs, projs, hyp, groups)

    def _cascade_dual_depths(self, s: int, dual: torch.Tensor, features, projs, floor: torch.Tensor
                             ) -> torch.Tensor:
        """The cascade dual-depth pass of stage ``s`` (sec. 4.3): 4 hypotheses per pixel from the first
        pass's dual depths, matched with the second half of the features."""
        hyp_c = refinement_hypotheses(as_two_branches(dual), floor)
        refine = [f[s][1] for f in features]
        volume = self._volume(refine, projs, hyp_c)
        logits = self.cost_regularization_refine[s](volume)
        del volume
        return depth_regression(F.softmax(logits * self.options.refine_temperature, dim=2), hyp_c)


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


__all__ = ["DMVSNet", "DMVSNetOutput", "StageOutput", "count_parameters"]
