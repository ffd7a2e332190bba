"""Inference-only rewrite of the network's convolution stacks, same arithmetic, faster on CPU.

* BatchNorm folded into the preceding convolution (eval mode).
* The two regularisation branches run as one grouped network (groups=2): one oneDNN call per layer
  instead of two small ones. Grouped convolutions always take oneDNN's path, while PyTorch sends
  ungrouped 3-D convolutions of a small ``N*C*D*H`` (the 2-channel first layer, the 4-hypothesis
  refinement volumes) to a slow reference kernel; the first layer, shared by both branches, reads
  its G input channels tiled to 2 groups of max(2, G) (zero weights on the copies where G is 1) so it
  is grouped too. Two channels per group is the fastest layout measured for that layer
  (docs/performance.md); the tiling is done a band at a time.
* 3-D activations in channels-last layout; skip connections added in place.
* Memory: the full-resolution ends of the 3-D CNN are computed in bands of rows, a large first layer
  is recomputed where read instead of held, the upsampling layers add into their skip connections
  band by band (:mod:`dmvsnet.model.banded`); the finest feature maps are computed in bands when
  their stage begins and every stage's maps are freed after it; freed heap pages go back to the
  system before each 3-D CNN (:mod:`dmvsnet.memory_release`).

Results equal the plain network up to float32 summation order (~1e-6 relative). Opt-in, not exact:
``prepare_for_inference(model, torch.bfloat16)`` runs the feature pyramid and the 3-D CNNs in bfloat16
(oneDNN's AMX kernels); their inputs are cast once, and their outputs (features, logits) come back in
float32 for the correlation, softmax and depth regression (see :mod:`dmvsnet.inference.precision`).
"""
from __future__ import annotations

import copy

from typing import List, Tuple

import torch
import torch.nn as nn
import torch.nn.functional as F

from dmvsnet.memory_release import release_free_memory
from dmvsnet.model.banded import (STREAM_BYTES, ConvRows, TiledRows, UpAddRows, is_row_upsampler, materialize,
                                  upsample_add_)
from dmvsnet.model.layers import _ConvBNReLU
from dmvsnet.model.regularization import CostRegNet3d, DualBranch, RefineRegNet, unet_forward

_MIN_PER_GROUP = 2  # input channels per group of the merged first layer, at least


def fold_batchnorm(block: nn.Module) -> Tuple[torch.Tensor, torch.Tensor]:
    """Weight and bias of ``conv`` followed by eval-mode ``bn`` as one convolution."""
    conv = block.conv if isinstance(block, _ConvBNReLU) else block
    bn = block.bn if isinstance(block, _ConvBNReLU) else None
    w = conv.weight.detach().clone()
    transposed = isinstance(conv, (nn.ConvTranspose2d, nn.ConvTranspose3d))
    out_dim = 1 if transposed else 0
    n_out = w.shape[out_dim]
    b = conv.bias.detach().clone() if conv.bias is not None else torch.zeros(n_out, dtype=w.dtype)
    if bn is not None:
        scale = bn.weight.detach() / torch.sqrt(bn.running_var + bn.eps)
        shape = [1] * w.dim()
        shape[out_dim] = n_out
        w = w * scale.view(shape)
        b = b * scale + (bn.bias.detach() - bn.running_mean * scale)
    return w, b


class FusedConv(nn.Module):
    """A (transposed) 2-D/3-D convolution with bias and optional in-place ReLU."""

    def __init__(self, template: nn.Module, weight: torch.Tensor, bias: torch.Tensor, groups: int,
                 relu: bool):
        super().__init__()
        conv = template.conv if isinstance(template, _ConvBNReLU) else template
        self.transposed = isinstance(conv, (nn.ConvTranspose2d, nn.ConvTranspose3d))
        self.dims = weight.dim() - 2
        self.stride, self.padding = conv.stride, conv.padding
        self.output_padding = getattr(conv, "output_padding", 0)
        self.groups, self.relu = groups, relu
        fmt = torch.channels_last_3d if self.dims == 3 else torch.channels_last
        self.weight = nn.Parameter(weight.contiguous(memory_format=fmt), requires_grad=False)
        self.bias = nn.Parameter(bias, requires_grad=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.transposed:
            fn = F.conv_transpose3d if self.dims == 3 else F.conv_transpose2d
            y = fn(x, self.weight, self.bias, self.stride, self.padding, self.output_padding, self.groups)
        elif self.relu and _fuses_relu(x):
            # ReLU as oneDNN's post-op: applied while the output is in cache instead of a second pass
            # over it (faster for these layers, docs/performance.md; the values are oneDNN's
            # convolution's, which PyTorch runs anyway except for small ungrouped layers it sends to its
            # reference kernel).
            # Measured no faster for the transposed layers, nor for the skip additions as binary
            # post-ops, so those stay as they are.
            return _CONV_RELU(x, self.weight, self.bias, list(self.padding), list(self.stride),
                              [1] * self.dims, self.groups, "relu", [None], "")
        else:
            fn = F.conv3d if self.dims == 3 else F.conv2d
            y = fn(x, self.weight, self.bias, self.stride, self.padding, 1, self.groups)
        return F.relu_(y) if self.relu else y


# oneDNN's convolution with a fused element-wise post-op (what torch.compile's CPU backend calls); absent
# from builds without oneDNN, where the layers run as a convolution and an in-place ReLU
_MKLDNN = getattr(torch.ops, "mkldnn", None)
_CONV_RELU = getattr(_MKLDNN, "_convolution_pointwise", None)
# the fused op refuses bfloat16 on CPUs without AVX-512 BW/VL/DQ or AVX-NE-CONVERT, where F.conv falls
# back to another kernel
_BF16_FUSABLE = bool(getattr(_MKLDNN, "_is_mkldnn_bf16_supported", lambda: False)())


def _fuses_relu(x: torch.Tensor) -> bool:
    """Whether :class:`FusedConv` may run ``x`` through the fused op: inference on the CPU with oneDNN
    built and enabled, in float32 or a bfloat16 the CPU supports."""
    return (_CONV_RELU is not None and x.device.type == "cpu" and not torch.is_grad_enabled()
            and (x.dtype == torch.float32 or (x.dtype == torch.bfloat16 and _BF16_FUSABLE))
            and torch.backends.mkldnn.is_available() and torch.backends.mkldnn.enabled)


def _merged(a: nn.Module, b: nn.Module, per_group: int = 0) -> FusedConv:
    """Two branches' layers as one grouped layer; ``per_group`` > 0: a layer on an input shared by
    both, each group reading it tiled to ``per_group`` channels (weights on the first copy)."""
    (wa, ba), (wb, bb) = fold_batchnorm(a), fold_batchnorm(b)
    relu = a.relu if isinstance(a, _ConvBNReLU) else False
    if per_group:
        pad = [0, 0] * (wa.dim() - 2) + [0, per_group - wa.shape[1]]
        wa, wb = F.pad(wa, pad), F.pad(wb, pad)
    return FusedConv(a, torch.cat([wa, wb], 0), torch.cat([ba, bb], 0), 2, relu)


class FastDualRegNet(nn.Module):
    """Both branches of a :class:`DualBranch` (of CostRegNet3d or RefineRegNet) as one grouped network."""

    _LAYERS = ["conv0", "conv1", "conv2", "conv3", "conv4", "conv5", "conv6", "conv7", "conv9", "conv11",
               "prob"]

    def __init__(self, dual: DualBranch, dtype: torch.dtype = torch.float32):
        super().__init__()
        s, h = dual.cosR_small, dual.cosR_huge
        self.refine = isinstance(s, RefineRegNet)
        self.groups = s.conv0.conv.in_channels  # the volume's channels (correlation groups)
        self.tile = 2 * max(_MIN_PER_GROUP, self.groups) // self.groups  # copies the first layer reads
        for name in self._LAYERS:
            per_group = self.tile * self.groups // 2 if name == "conv0" else 0
            setattr(self, name, _merged(getattr(s, name), getattr(h, name), per_group))
        self.to(dtype)
        self.dtype = dtype
        self.stream_bytes = STREAM_BYTES  # (tests set it to stream small volumes too)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, G, D, H, W)`` volume -> ``(B, 2K, D, H, W)`` float32 logits. The full-resolution ends
        are computed in row bands (:mod:`dmvsnet.model.banded`)."""
        if x.shape[1] != self.groups:
            raise ValueError(f"volume has {x.shape[1]} channels; expected {self.groups}")
        rows = TiledRows(x.to(self.dtype), self.tile)
        del x
        # what building the volume and the finest features freed stays resident otherwise (measured: the
        # peak at 1152x864 is 0.3 GB lower; a second call after the U-Net lowered it no further)
        release_free_memory()
        y = unet_forward(self._layer, rows, self.refine, inplace=True, up_add=self._up_add)
        return y.to(torch.float32, memory_format=torch.contiguous_format)

    def _layer(self, name: str, x) -> torch.Tensor:
        if isinstance(x, TiledRows):  # conv0: kept whole only if small (the module docstring of banded)
            first = ConvRows(self.conv0, x)
            size = first.element_size
            for n in first.shape:
                size *= n
            if size > self.stream_bytes:
                return first
            out = materialize(first)
            x.release()
            return out
        if isinstance(x, (ConvRows, UpAddRows)):  # conv1 of the streamed conv0, prob of the streamed sum
            out = materialize(ConvRows(getattr(self, name), x))
            if name == "prob":
                x.release()
            return out
        return getattr(self, name)(x)

    def _up_add(self, name: str, x: torch.Tensor, skip) -> torch.Tensor:
        """The upsampling layer ``name`` of ``x`` added into ``skip`` band by band (the layer's whole
        output never exists beside the skip: :mod:`dmvsnet.model.banded`); with a streamed ``skip``
        (conv0 as rows), the sum as rows, for the last layer to read."""
        layer = getattr(self, name)
        if isinstance(skip, ConvRows):
            return UpAddRows(layer, x, skip)
        if is_row_upsampler(layer):
            return upsample_add_(layer, x, skip)
        return layer(x).add_(skip)


class CastFeatures(nn.Module):
    """A (folded) feature pyramid computing in ``dtype``: float32 images in, float32 maps out (what the
    compiled warp-and-correlate reads)."""

    def __init__(self, pyramid: nn.Module, dtype: torch.dtype):
        super().__init__()
        self.pyramid = pyramid.to(dtype)
        self.dtype = dtype

    def forward(self, image: torch.Tensor) -> List[Tuple[torch.Tensor, ...]]:
        return [tuple(t.float() for t in level) for level in self.pyramid(image.to(self.dtype))]

    def coarse_levels(self, image: torch.Tensor):
        levels, inner = self.pyramid.coarse_levels(image.to(self.dtype))
        return [tuple(t.float() for t in level) for level in levels], inner

    def fine_level(self, image: torch.Tensor, inner: torch.Tensor, band_bytes: int = 0
                   ) -> Tuple[torch.Tensor, ...]:
        return tuple(t.float() for t in self.pyramid.fine_level(image.to(self.dtype), inner, band_bytes))


def _fold_module(module: nn.Module) -> nn.Module:
    """Replace every conv+BN(+ReLU) block below ``module`` by its folded convolution."""
    for name, child in list(module.named_children()):
        if isinstance(child, _ConvBNReLU):
            w, b = fold_batchnorm(child)
            setattr(module, name, FusedConv(child, w, b, 1, child.relu))
        else:
            _fold_module(child)
    return module


@torch.no_grad()
def prepare_for_inference(model: nn.Module, cnn_dtype: torch.dtype = torch.float32) -> nn.Module:
    """A copy of a :class:`~dmvsnet.model.network.DMVSNet` rewritten for fast inference (eval only):
    BatchNorm folded, the two 3-D CNN branches as one grouped network, the compiled warp-and-correlate,
    the full-resolution ends of the 3-D CNNs in row bands (:mod:`dmvsnet.model.banded`). ``model``
    itself is left as it is (its ``state_dict`` keeps the trained layout, for saving).
    ``cnn_dtype`` torch.bfloat16: the feature pyramid and the merged 3-D CNNs compute in bfloat16 (not
    exact; fast on CPUs with AMX). The single-branch variants' 3-D CNNs, which are not merged, stay
    float32."""
    model = copy.deepcopy(model).eval()
    _fold_module(model.feature)
    if cnn_dtype != torch.float32:
        model.feature = CastFeatures(model.feature, cnn_dtype)
    for attr in ("cost_regularization", "cost_regularization_refine"):
        nets: List[nn.Module] = list(getattr(model, attr))
        setattr(model, attr, nn.ModuleList(
            [FastDualRegNet(n, cnn_dtype)
             if isinstance(n, DualBranch) and isinstance(n.cosR_small, (CostRegNet3d, RefineRegNet))
             else _fold_module(n) for n in nets]))
    for p in model.parameters():
        p.requires_grad_(False)
    model.fast_inference = True
    return model


__all__ = ["fold_batchnorm", "FusedConv", "FastDualRegNet", "CastFeatures", "prepare_for_inference"]
