"""Warping and group correlation fused into one compiled loop (CPU inference).

:func:`~dmvsnet.model.cost_volume.correlation_volume` samples every source feature map at every
hypothesis (``grid_sample``, a ``(C, D, H, W)`` volume per source view) and then correlates it with
the reference features. Here each (pixel, hypothesis) sample is taken and correlated at once, with
the features channels-last and grouped, so each bilinear tap of a correlation group is a contiguous
run of channels: nothing of size ``C * D * H * W`` is ever written. Same arithmetic up to float32
rounding (~1e-6 relative).
"""
from __future__ import annotations

import math
from typing import Sequence

import numba
import numpy as np
import torch

from dmvsnet.geometry.homography import relative_projection
from dmvsnet.compiled_threads import compiled_threads

_JIT = dict(cache=True, error_model="numpy")


@numba.njit(inline="always", **_JIT)
def bilinear_tap(rot, trans, x, y, dd, w, h):
    """Where reference pixel (x, y) at depth ``dd`` lands in a source view of ``w x h`` pixels:
    ``(inside, ix, iy, w00, w01, w10, w11)``, the top-left tap in the zero-bordered source features
    and the four bilinear weights (``inside`` False also for NaN)."""
    z = (rot[2, 0] * x + rot[2, 1] * y + rot[2, 2]) * dd + trans[2]
    if z == 0:
        z = z + 1e-5  # a point exactly on the source camera plane
    u = ((rot[0, 0] * x + rot[0, 1] * y + rot[0, 2]) * dd + trans[0]) / z
    v = ((rot[1, 0] * x + rot[1, 1] * y + rot[1, 2]) * dd + trans[1]) / z
    if not (u > -1 and v > -1 and u < w and v < h):
        return False, 0, 0, np.float32(0), np.float32(0), np.float32(0), np.float32(0)
    x0 = math.floor(u)
    y0 = math.floor(v)
    fx = np.float32(u - x0)
    fy = np.float32(v - y0)
    return (True, int(x0) + 1, int(y0) + 1, (1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy)


# Reassociation lets LLVM vectorise each group's sum over its channels; contraction fuses the
# multiply-adds. Both reach the inlined projection of bilinear_tap as well (kept inline: faster than a
# call), so the taps differ from the backward pass's in-order ones by float32 rounding; the volume
# differed from in-order arithmetic by 4e-7 at values up to 6. Neither flag assumes finite values, so a
# NaN depth still falls outside every view. The speed-ups are measured in docs/performance.md.
_FAST_SUMS = {"reassoc", "contract"}


@numba.njit(parallel=True, fastmath=_FAST_SUMS, **_JIT)
def _correlate(ref, src, rot, trans, depth, acc):
    """Add one source view's group correlation to ``acc`` in place.

    Args:
        ref: ``(H, W, G, K)`` reference features, channel ``k G + g`` at ``[..., g, k]``
        (:func:`_grouped_channels_last`); src: ``(H_s + 2, W_s + 2, G, K)`` source features in the same
        layout with a zero border (bilinear taps outside the image read 0, like grid_sample's zero padding);
        rot ``(3, 3)``, trans ``(3,)``: reference pixel * depth -> source homogeneous pixel;
        depth: ``(D, H, W)``; acc: ``(D, H, W, G)`` (channels last).
    """
    w, groups, k = ref.shape[1], ref.shape[2], ref.shape[3]
    src_h, src_w = src.shape[0] - 2, src.shape[1] - 2
    scale = np.float32(1.0 / k)
    for y in numba.prange(acc.shape[1]):
        # hypotheses outermost within a row: depth and acc are read and written along x
        for d in range(depth.shape[0]):
            for x in range(w):
                inside, ix, iy, w00, w01, w10, w11 = bilinear_tap(rot, trans, x, y, depth[d, y, x], src_w,
                                                                  src_h)
                if not inside:
                    continue
                for g in range(groups):
                    part = np.float32(0)
                    for ch in range(k):  # a group's channels are contiguous: a vectorised sum
                        part += (w00 * src[iy, ix, g, ch] + w01 * src[iy, ix + 1, g, ch]
                                 + w10 * src[iy + 1, ix, g, ch] + w11 * src[iy + 1, ix + 1, g, ch]
                                 ) * ref[y, x, g, ch]
                    acc[d, y, x, g] += part * scale


def _grouped_channels_last(feature: torch.Tensor, border: int, groups: int) -> np.ndarray:
    """``(C, H, W)`` -> ``(H + 2 border, W + 2 border, G, C / G)`` float32 numpy, zero border; channel
    ``k G + g`` (correlation group ``g``) at ``[..., g, k]``, so each group's channels are contiguous."""
    c, h, w = feature.shape
    out = np.zeros((h + 2 * border, w + 2 * border, groups, c // groups), np.float32)
    grouped = feature.view(c // groups, groups, h, w).permute(2, 3, 1, 0)
    out[border:border + h, border:border + w] = grouped.numpy()
    return out


def fused_correlation_volume(ref_feature: torch.Tensor, src_features: Sequence[torch.Tensor],
                             src_from_ref: Sequence[torch.Tensor], depth: torch.Tensor,
                             groups: int = 2) -> torch.Tensor:
    """:func:`~dmvsnet.model.cost_volume.correlation_volume` for float32 CPU tensors without gradients.

    Args:
        ref_feature: ``(B, C, H, W)``; src_features: each ``(B, C, H, W)``; src_from_ref: per source
        ``(B, 4, 4)``; depth: ``(B, D, H, W)`` hypotheses.
    Returns:
        ``(B, groups, D, H, W)`` in ``channels_last_3d`` memory format.
    """
    batch, _, rows, width = ref_feature.shape
    depth_np = depth.detach().float().contiguous().numpy()
    # torch's allocator (64-byte aligned): oneDNN then sees the same alignment in every process
    volume = torch.zeros((batch, depth.shape[1], rows, width, groups), dtype=torch.float32)
    acc = volume.numpy()
    with compiled_threads():
        for i in range(batch):
            ref = _grouped_channels_last(ref_feature[i].detach().float(), 0, groups)
            for src, rel in zip(src_features, src_from_ref):
                rot, trans = relative_projection(rel[i:i + 1].float())
                _correlate(ref, _grouped_channels_last(src[i].detach().float(), 1, groups), rot[0].numpy(),
                           trans[0, :, 0].numpy().copy(), depth_np[i], acc[i])
    return volume.permute(0, 4, 1, 2, 3)


def tile_channels(volume: torch.Tensor, tile: int) -> torch.Tensor:
    """``volume.repeat(1, tile, 1, 1, 1)`` in ``channels_last_3d`` format."""
    return volume.repeat(1, tile, 1, 1, 1).contiguous(memory_format=torch.channels_last_3d)


__all__ = ["fused_correlation_volume", "tile_channels", "bilinear_tap"]
