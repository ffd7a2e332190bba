"""Depth hypotheses of each stage.

Every pass samples two interleaved hypothesis sets in a checkerboard: pixels with x%2 == y%2 take a
set shifted towards the camera, the others one shifted away. Coarse stages refine around the previous
stage's (checkerboard-selected) depth; the cascade dual-depth pass samples 4 hypotheses from the
dual depths themselves (:func:`refinement_hypotheses`).
"""
from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
import torch
import torch.nn.functional as F

from dmvsnet.model.dual_depth import checkerboard_mask


def plane_sweep_depths(depth_min: float, depth_interval: float, num_depth: int, inverse: bool) -> np.ndarray:
    """The scene's ``num_depth`` initial depth planes, float32 ``(num_depth,)``.

    Uniform from ``depth_min`` in steps of ``depth_interval``, or uniform in inverse depth over
    ``[depth_min, depth_min + num_depth * depth_interval)`` (end excluded) when ``inverse``.
    """
    if inverse:
        depth_end = depth_interval * num_depth + depth_min
        inv = np.linspace(1.0 / depth_min, 1.0 / depth_end, num_depth, endpoint=False)
        return (1.0 / inv).astype(np.float32)
    return np.arange(depth_min, depth_interval * (num_depth - 0.5) + depth_min, depth_interval,
                     dtype=np.float32)


def _linspace(start: torch.Tensor, end: torch.Tensor, steps: int) -> torch.Tensor:
    """``start + i * (end - start) / (steps - 1)`` broadcast over leading dims: ``(..., steps)``."""
    ramp = torch.arange(steps, device=start.device, dtype=start.dtype)
    return start.unsqueeze(-1) + ramp * ((end - start) / (steps - 1)).unsqueeze(-1)


def initial_hypotheses(planes: torch.Tensor, num_depth: int, height: int, width: int, inverse: bool
                       ) -> Tuple[torch.Tensor, torch.Tensor]:
    """First-stage hypotheses: ``num_depth`` samples over the plane-sweep range, shifted by one sample
    interval towards the camera where x%2 == y%2 and away elsewhere.

    Args:
        planes: ``(B, N)`` plane-sweep depths of :func:`plane_sweep_depths`.
    Returns:
        hypotheses ``(B, num_depth, H, W)`` and the stage interval (0-dim tensor; batch 0's, as released).
    """
    first, last = planes[:, 0], planes[:, -1]
    interval = ((last - first) / (num_depth - 1))[0]
    if inverse:
        # tensor arithmetic only (no Python floats), so an ONNX trace keeps the depth range an input
        near = 1 / _linspace(1 / (first - interval), 1 / (last - interval), num_depth)
        far = 1 / _linspace(1 / (first + interval), 1 / (last + interval), num_depth)
    else:
        base = _linspace(first, last, num_depth)
        near, far = base - interval, base + interval
    mask = checkerboard_mask(height, width, planes.device)
    hyp = torch.where(mask, near[:, :, None, None], far[:, :, None, None])
    return hyp.float(), interval.float()


def depth_floor(planes: torch.Tensor) -> torch.Tensor:
    """``(B, 1, 1)``: half the nearest plane-sweep depth, the least depth any later hypothesis may take.

    Without it a pass whose dual depths come out far apart (an untrained or diverging network) builds
    the next ladder (:func:`refinement_hypotheses`) or sweep through zero depth, which warps behind the
    camera and, in inverse depth, divides by zero. A trained network's hypotheses stay far above it, so
    it changes nothing there.
    """
    return 0.5 * planes[:, :1, None]


def cascade_hypotheses(prev_depth: torch.Tensor, num_depth: int, interval: torch.Tensor, inverse: bool,
                       out_shape: Tuple[int, int], floor: Optional[torch.Tensor] = None
                       ) -> Tuple[torch.Tensor, torch.Tensor]:
    """Hypotheses around the previous stage's depth, upsampled to this stage's resolution.

    Around depth d with step s = ``interval``: the near set spans ``[d - (N+2)/2 s, d + (N-2)/2 s]``,
    the far set ``[d - (N-2)/2 s, d + (N+2)/2 s]`` (uniform in depth, or in inverse depth), chosen by
    the checkerboard at the previous resolution, then bilinearly upsampled.

    Args:
        prev_depth: ``(B, h, w)``; interval: 0-dim tensor; out_shape: ``(H, W)``;
        floor: ``(B, 1, 1)`` least sweep bound (:func:`depth_floor`), or None for none.
    Returns:
        hypotheses ``(B, num_depth, H, W)`` and the stage interval ``N s / (N - 1)``.
    """
    def sweep(lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
        if floor is not None:
            lo, hi = torch.maximum(lo, floor), torch.maximum(hi, floor)
        if inverse:
            return 1 / _linspace(1 / lo, 1 / hi, num_depth).permute(0, 3, 1, 2)
        return _linspace(lo, hi, num_depth).permute(0, 3, 1, 2)

    near = sweep(prev_depth - (num_depth + 2) / 2 * interval, prev_depth + (num_depth - 2) / 2 * interval)
    far = sweep(prev_depth - (num_depth - 2) / 2 * interval, prev_depth + (num_depth + 2) / 2 * interval)
    mask = checkerboard_mask(prev_depth.shape[-2], prev_depth.shape[-1], prev_depth.device)
    hyp = torch.where(mask, near, far)
    hyp = F.interpolate(hyp, size=tuple(out_shape), mode="bilinear", align_corners=False)
    return hyp.float(), (num_depth * interval / (num_depth - 1)).float()


def refinement_hypotheses(dual: torch.Tensor, floor: Optional[torch.Tensor] = None) -> torch.Tensor:
    """The 4 hypotheses per pixel of the cascade dual-depth pass (paper sec. 4.3, Fig. 5b).

    From a branch's dual depths ``(lo, hi)`` with gap g = hi - lo, the candidate ladder is
    ``lo - 2g, lo - g, lo, hi, hi + g, hi + 2g``; each pixel takes 4 consecutive rungs: the lower four
    or the upper four, the lower ones where x%2 == y%2. Rows cycle with period 4
    through: branch 1, branch 2, branch 1 widened, branch 2 widened, where "widened" replaces
    ``(lo, hi)`` by ``(2 lo - hi, 2 hi - lo)`` (three times the gap).

    Args:
        dual: ``(B, 4, H, W)`` first-pass depths: channels 0-1 branch 1, 2-3 branch 2.
        floor: ``(B, 1, 1)`` least hypothesis (:func:`depth_floor`), or None for none.
    Returns:
        ``(B, 4, H, W)``.
    """
    b, _, h, w = dual.shape
    lo1, hi1 = dual[:, 0:2].min(1)[0], dual[:, 0:2].max(1)[0]
    lo2, hi2 = dual[:, 2:4].min(1)[0], dual[:, 2:4].max(1)[0]

    def ladder(lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
        return torch.stack((3 * lo - 2 * hi, 2 * lo - hi, lo, hi, 2 * hi - lo, 3 * hi - 2 * lo), 1)

    ladders = [ladder(lo1, hi1), ladder(lo2, hi2), ladder(2 * lo1 - hi1, 2 * hi1 - lo1),
               ladder(2 * lo2 - hi2, 2 * hi2 - lo2)]
    rows = torch.arange(h, device=dual.device).view(h, 1) % 4
    lower = checkerboard_mask(h, w, dual.device)  # lower rungs where x%2 == y%2
    out = torch.zeros_like(dual)
    for r, lad in enumerate(ladders):
        row = rows == r
        out = torch.where(row & lower, lad[:, :4], out)
        out = torch.where(row & ~lower, lad[:, 2:], out)
    return out if floor is None else torch.maximum(out, floor.unsqueeze(1))


__all__ = ["depth_floor", "plane_sweep_depths", "initial_hypotheses", "cascade_hypotheses",
           "refinement_hypotheses"]
