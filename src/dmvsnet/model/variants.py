"""The ablation variants of the paper (Tables 3 and 5) and the parts only they need.

============================  =====================================================================
``full``                      DMVSNet: doubled features, two 3-D CNN branches of two depths each,
                              cascade dual-depths (2,673,048 parameters)
``single-depth``              the CasMVSNet-like baseline of Table 3 ("w.o. Dual-Depth"): one branch,
                              one depth per pixel, unshifted hypotheses, no cascade dual-depths
``no-cascade``                dual depths from two branches, without the cascade dual-depth pass
                              ("w.o. Cascade Dual-Depths")
``no-geometry-loss``          the full network trained with L_est only (Table 5, "w.o. L_int, L_sub")
``single-branch``             one 3-D CNN branch predicting two depths, with cascade dual-depths
                              (Table 5, "w.o. double branches")
============================  =====================================================================
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Optional, Tuple

import torch
import torch.nn.functional as F

from dmvsnet.model.dual_depth import checkerboard_select, dual_checkerboard_select, min_select
from dmvsnet.model.hypotheses import _linspace


@dataclass(frozen=True)
class VariantSpec:
    """What a variant's network and loss contain.

    dual_depth: two depths per branch (else one); dual_branch: two 3-D CNN branches (else one);
    cascade: the cascade dual-depth pass (and the doubled feature channels it reads);
    geometry_loss: L_int and L_sub in the training loss.
    """

    dual_depth: bool = True
    dual_branch: bool = True
    cascade: bool = True
    geometry_loss: bool = True

    @property
    def depths_per_branch(self) -> int:
        return 2 if self.dual_depth else 1

    @property
    def num_branches(self) -> int:
        return 2 if self.dual_branch else 1


VARIANT_SPECS: Dict[str, VariantSpec] = {
    "full": VariantSpec(),
    "single-depth": VariantSpec(dual_depth=False, dual_branch=False, cascade=False, geometry_loss=False),
    "no-cascade": VariantSpec(cascade=False),
    "no-geometry-loss": VariantSpec(geometry_loss=False),
    "single-branch": VariantSpec(dual_branch=False),
}


def variant_of(dual_depth: bool, dual_branch: bool, cascade: bool) -> str:
    """The architecture's variant name (``full`` for the network ``no-geometry-loss`` shares)."""
    for name, spec in VARIANT_SPECS.items():
        if (spec.dual_depth, spec.dual_branch, spec.cascade) == (dual_depth, dual_branch, cascade):
            return name
    raise ValueError(f"no variant has dual_depth={dual_depth}, dual_branch={dual_branch}, cascade={cascade}")


def select_depth(dual: torch.Tensor, selection: str = "checkerboard") -> torch.Tensor:
    """The final depth from a pass's ``(B, K, H, W)`` depths, K = 4 (two branches), 2 (one branch) or 1.

    ``checkerboard``: eq. 6 (for K = 4 per branch, branch by row parity); ``min``: the one-sided
    alternative of Table 4. Returns ``(B, H, W)``.
    """
    k = dual.shape[1]
    if k == 4:
        return dual_checkerboard_select(dual) if selection == "checkerboard" else min_select(dual)
    if k == 2:
        lo, hi = dual.min(1)[0], dual.max(1)[0]
        return checkerboard_select(lo, hi) if selection == "checkerboard" else lo
    if k == 1:
        return dual[:, 0]
    raise ValueError(f"expected 1, 2 or 4 depths per pixel, got {k}")


def as_two_branches(dual: torch.Tensor) -> torch.Tensor:
    """``(B, 4, H, W)`` for :func:`~dmvsnet.model.hypotheses.refinement_hypotheses`: a single branch's
    ``(B, 2, H, W)`` dual depths stand in for both branches."""
    return dual if dual.shape[1] == 4 else torch.cat((dual, dual), dim=1)


def centred_initial_hypotheses(planes: torch.Tensor, num_depth: int, height: int, width: int, inverse: bool
                               ) -> Tuple[torch.Tensor, torch.Tensor]:
    """First-stage hypotheses of the single-depth baseline: ``num_depth`` samples over the plane-sweep
    range, the same at every pixel (no checkerboard shift).

    Args:
        planes: ``(B, N)``.
    Returns:
        ``(B, num_depth, H, W)`` and the stage interval (0-dim tensor, batch 0's).
    """
    first, last = planes[:, 0], planes[:, -1]
    interval = ((last - first) / (num_depth - 1))[0]
    base = 1 / _linspace(1 / first, 1 / last, num_depth) if inverse else _linspace(first, last, num_depth)
    b = planes.shape[0]
    return base[:, :, None, None].expand(b, num_depth, height, width).float(), interval.float()


def centred_cascade_hypotheses(prev_depth: torch.Tensor, num_depth: int, interval: torch.Tensor,
                               inverse: bool, out_shape: Tuple[int, int],
                               floor: Optional[torch.Tensor] = None) -> Tuple[torch.Tensor, torch.Tensor]:
    """Cascade hypotheses of the single-depth baseline: the previous depth upsampled bilinearly, then
    ``num_depth`` samples over ``[d - N/2 s, d + N/2 s]`` (s = ``interval``), as CasMVSNet samples.

    Args:
        prev_depth: ``(B, h, w)``; out_shape ``(H, W)``; floor: ``(B, 1, 1)`` least sweep bound
        (:func:`~dmvsnet.model.hypotheses.depth_floor`), or None for none.
    Returns:
        ``(B, num_depth, H, W)`` and the stage interval ``N s / (N - 1)``.
    """
    d = F.interpolate(prev_depth.unsqueeze(1), size=tuple(out_shape), mode="bilinear",
                      align_corners=False)[:, 0]
    lo, hi = d - num_depth / 2 * interval, d + num_depth / 2 * interval
    if floor is not None:
        lo, hi = torch.maximum(lo, floor), torch.maximum(hi, floor)
    if inverse:
        hyp = 1 / _linspace(1 / lo, 1 / hi, num_depth)
    else:
        hyp = _linspace(lo, hi, num_depth)
    return hyp.permute(0, 3, 1, 2).float(), (num_depth * interval / (num_depth - 1)).float()


def photometric_confidence(prob: torch.Tensor) -> torch.Tensor:
    """Confidence of a single-depth pass: probability mass of the 4 hypotheses around the regressed
    index (the CasMVSNet measure; the interval confidence of eq. 7 needs two depths).

    Args:
        prob: ``(B, 1, D, H, W)`` softmax over D.
    Returns:
        ``(B, H, W)``.
    """
    p = prob[:, 0]
    d = p.shape[1]
    sum4 = 4 * F.avg_pool3d(F.pad(p.unsqueeze(1), (0, 0, 0, 0, 1, 2)), (4, 1, 1), stride=1, padding=0)[:, 0]
    index = torch.arange(d, device=p.device, dtype=p.dtype).view(1, d, 1, 1)
    expected = (p * index).sum(1).long().clamp(0, d - 1)
    return torch.gather(sum4, 1, expected.unsqueeze(1))[:, 0]


__all__ = ["VariantSpec", "VARIANT_SPECS", "variant_of", "select_depth", "as_two_branches",
           "centred_initial_hypotheses", "centred_cascade_hypotheses", "photometric_confidence"]
