"""The fused warp-and-correlate as an autograd function: the compiled CPU path for training.

``grid_sample``'s CPU backward runs on one thread for a batch of one and the warped ``(C, D, H, W)``
volumes it keeps for backward are the largest tensors of a training step. Here the forward pass is the
compiled loop of :mod:`~dmvsnet.model.compiled_correlation` and the backward pass recomputes each
bilinear tap from the features: only the feature maps are kept. Gradients flow to the reference and
source features; the hypotheses are not differentiated (the warp's grid is built without gradients in
:func:`~dmvsnet.geometry.homography.warp_features` as well).
"""
from __future__ import annotations

from typing import Sequence, Tuple

import numba
import numpy as np
import torch

from dmvsnet.geometry.homography import relative_projection
from dmvsnet.model.compiled_correlation import _correlate, _grouped_channels_last, bilinear_tap
from dmvsnet.compiled_threads import compiled_threads

_JIT = dict(cache=True, error_model="numpy")
# blocks of rows the backward pass scatters separately (then sums in order): a fixed count, so the
# gradients are the same whatever the thread count
_PARTS = 8


@numba.njit(parallel=True, **_JIT)
def _correlate_backward(ref, src, rot, trans, depth, grad_out, grad_ref, grad_src_parts):
    """Gradients of one source view's term of :func:`_correlate`.

    Args:
        ref ``(H, W, C)``, src ``(H + 2, W + 2, C)`` (zero border), rot, trans, depth: as the forward;
        grad_out: ``(D, H, W, G)`` gradient of the volume; grad_ref: ``(H, W, C)``, accumulated;
        grad_src_parts: ``(T, H + 2, W + 2, C)`` zeros, one part per block of rows (the blocks run in
        parallel and scatter into their own part; the caller sums them).
    """
    h, w, c = ref.shape
    groups = grad_out.shape[3]
    scale = np.float32(1.0 / (c // groups))
    parts = grad_src_parts.shape[0]
    rows = -(-h // parts)
    for k in numba.prange(parts):
        gs = grad_src_parts[k]
        for y in range(k * rows, min(h, (k + 1) * rows)):
            for d in range(depth.shape[0]):
                for x in range(w):
                    inside, ix, iy, w00, w01, w10, w11 = bilinear_tap(rot, trans, x, y, depth[d, y, x], w, h)
                    if not inside:
                        continue
                    for ch in range(c):
                        g = grad_out[d, y, x, ch % groups] * scale
                        sample = (w00 * src[iy, ix, ch] + w01 * src[iy, ix + 1, ch]
                                  + w10 * src[iy + 1, ix, ch] + w11 * src[iy + 1, ix + 1, ch])
                        grad_ref[y, x, ch] += g * sample
                        gr = g * ref[y, x, ch]
                        gs[iy, ix, ch] += w00 * gr
                        gs[iy, ix + 1, ch] += w01 * gr
                        gs[iy + 1, ix, ch] += w10 * gr
                        gs[iy + 1, ix + 1, ch] += w11 * gr


def _channels_last(feature: torch.Tensor, border: int) -> np.ndarray:
    """The backward pass's layout, all channels in one run: ``(C, H, W)`` -> ``(H + 2 border,
    W + 2 border, C)`` float32 numpy, zero border."""
    return _grouped_channels_last(feature, border, 1)[..., 0, :]


def _geometry(src_from_ref: torch.Tensor) -> Tuple[np.ndarray, np.ndarray]:
    with torch.autocast("cpu", enabled=False):
        rot, trans = relative_projection(src_from_ref.detach().float())
    return rot[0].numpy().copy(), trans[0, :, 0].numpy().copy()


class _CorrelationFn(torch.autograd.Function):
    """(ref, depth, projections, groups, *sources) -> summed group-correlation volume."""

    @staticmethod
    def forward(ctx, ref_feature, depth, src_from_ref, groups, *src_features):
        b, c, h, w = ref_feature.shape
        depth_np = depth.detach().float().contiguous().numpy()
        # buffers from torch's allocator (64-byte aligned, as every other tensor): oneDNN's kernels
        # downstream then see the same alignment in every process, so runs repeat bit for bit
        acc_t = torch.zeros((b, depth.shape[1], h, w, groups), dtype=torch.float32)
        acc = acc_t.numpy()
        with compiled_threads():
            for i in range(b):
                ref = _grouped_channels_last(ref_feature[i].detach().float(), 0, groups)
                for src, rel in zip(src_features, src_from_ref):
                    rot, trans = _geometry(rel[i:i + 1])
                    _correlate(ref, _grouped_channels_last(src[i].detach().float(), 1, groups), rot, trans,
                               depth_np[i], acc[i])
        ctx.save_for_backward(ref_feature, *src_features)
        ctx.geometry = (depth, src_from_ref)
        return acc_t.permute(0, 4, 1, 2, 3).to(ref_feature.dtype)

    @staticmethod
    def backward(ctx, grad_volume):
        ref_feature, *src_features = ctx.saved_tensors
        depth, src_from_ref = ctx.geometry
        n = len(src_features)
        b, c, h, w = ref_feature.shape
        grad = grad_volume.detach().float().permute(0, 2, 3, 4, 1).contiguous().numpy()
        depth_np = depth.detach().float().contiguous().numpy()
        grad_ref_t = torch.zeros((b, h, w, c), dtype=torch.float32)
        grad_ref = grad_ref_t.numpy()
        grad_srcs_t = [torch.zeros((b, c, h, w), dtype=torch.float32) for _ in range(n)]
        grad_srcs = [g.numpy() for g in grad_srcs_t]
        with compiled_threads():
            parts = min(_PARTS, h)
            for i in range(b):
                ref = _channels_last(ref_feature[i].detach().float(), 0)
                for s, (src, rel) in enumerate(zip(src_features, src_from_ref)):
                    rot, trans = _geometry(rel[i:i + 1])
                    part = np.zeros((parts, h + 2, w + 2, c), np.float32)
                    _correlate_backward(ref, _channels_last(src[i].detach().float(), 1), rot, trans,
                                        depth_np[i], grad[i], grad_ref[i], part)
                    grad_srcs[s][i] = part.sum(axis=0)[1:h + 1, 1:w + 1].transpose(2, 0, 1)
        dtype = ref_feature.dtype
        return ((grad_ref_t.permute(0, 3, 1, 2).to(dtype), None, None, None)
                + tuple(g.to(dtype) for g in grad_srcs_t))


def trainable_correlation_volume(ref_feature: torch.Tensor, src_features: Sequence[torch.Tensor],
                                 src_from_ref: Sequence[torch.Tensor], depth: torch.Tensor,
                                 groups: int = 2) -> torch.Tensor:
    """:func:`~dmvsnet.model.cost_volume.correlation_volume` on the CPU, differentiable in the features.

    Args:
        ref_feature: ``(B, C, H, W)``; src_features: each ``(B, C, H, W)``; src_from_ref: per source
        ``(B, 4, 4)``;
        depth: ``(B, D, H, W)`` hypotheses (not differentiated).
    Returns:
        ``(B, groups, D, H, W)`` in ``channels_last_3d`` memory format.
    """
    return _CorrelationFn.apply(ref_feature, depth.detach(), tuple(p.detach() for p in src_from_ref), groups,
                                *src_features)


__all__ = ["trainable_correlation_volume"]
