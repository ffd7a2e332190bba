"""TensorBoard output of a training run: scalars, and images of the reference view, the depth, its
error and its geometry (orange where the depth lies beyond the truth, blue where it lies before it)."""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Dict, Optional

import torch

logger = logging.getLogger(__name__)

ORANGE = (1.0, 0.55, 0.0)
BLUE = (0.0, 0.45, 1.0)
GEOMETRY_BAND = 2.0  # show the geometry of pixels within this error (mm), as the release does
ERROR_RANGE = 8.0  # error maps saturate here (mm)


def normalise(image: torch.Tensor, valid: Optional[torch.Tensor] = None) -> torch.Tensor:
    """``(H, W)`` -> ``(1, H, W)`` in [0, 1], stretched over the valid pixels' range."""
    ref = image[valid] if valid is not None and bool(valid.any()) else image.flatten()
    lo, hi = ref.min(), ref.max()
    return ((image - lo) / (hi - lo).clamp(min=1e-8)).clamp(0, 1).unsqueeze(0)


def geometry_view(depth: torch.Tensor, gt: torch.Tensor, valid: torch.Tensor,
                  band: float = GEOMETRY_BAND) -> torch.Tensor:
    """``(3, H, W)`` colour image: orange where depth > gt, blue where depth <= gt, black outside the
    valid pixels within ``band`` of the truth (where the saddle-shaped pattern is visible)."""
    beyond = (depth > gt).unsqueeze(0)
    colours = torch.where(beyond, torch.tensor(ORANGE).view(3, 1, 1), torch.tensor(BLUE).view(3, 1, 1))
    shown = (valid & ((depth - gt).abs() < band)).unsqueeze(0)
    return colours * shown


class Summary:
    """A SummaryWriter on the main process only (other processes get a silent one)."""

    def __init__(self, log_dir: Path, enabled: bool = True, purge_step: Optional[int] = None):
        self.writer = None
        if enabled:
            from torch.utils.tensorboard import SummaryWriter  # imports tensorboard: only when writing

            self.writer = SummaryWriter(log_dir=str(log_dir), purge_step=purge_step)

    def scalars(self, prefix: str, values: Dict[str, float], step: int) -> None:
        if self.writer is None:
            return
        for k, v in values.items():
            self.writer.add_scalar(f"{prefix}/{k}", v, step)

    def depth_images(self, prefix: str, ref_image: torch.Tensor, depth: torch.Tensor, gt: torch.Tensor,
                     valid: torch.Tensor, step: int) -> None:
        """Images of the first sample: ref_image ``(3, H, W)``, depth / gt / valid ``(H, W)``."""
        if self.writer is None:
            return
        ref_image, depth, gt, valid = (t.detach().float().cpu() for t in (ref_image, depth, gt, valid))
        valid = valid > 0.5
        self.writer.add_image(f"{prefix}/ref_image", ref_image.clamp(0, 1), step)
        self.writer.add_image(f"{prefix}/depth", normalise(depth, valid), step)
        self.writer.add_image(f"{prefix}/depth_gt", normalise(gt, valid), step)
        error = ((depth - gt).abs() * valid / ERROR_RANGE).clamp(0, 1).unsqueeze(0)
        self.writer.add_image(f"{prefix}/error", error, step)
        self.writer.add_image(f"{prefix}/geometry", geometry_view(depth, gt, valid), step)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


__all__ = ["Summary", "geometry_view", "normalise"]
