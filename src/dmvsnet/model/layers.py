"""Convolution + BatchNorm + ReLU blocks.

Attribute names (``conv``, ``bn``) follow the released checkpoints so their state_dicts load as is.

3-D convolutions on the CPU go through :func:`conv3d`: for a batch of one, PyTorch sends ungrouped 3-D
convolutions of these small volumes to its reference kernel (and oneDNN's ungrouped kernel is slow at
batch 1 too), while oneDNN's grouped kernel is much faster, forward and backward (docs/training.md,
"Training on a CPU"). A convolution equals a 2-group convolution of its input repeated twice, each
group producing half of the output channels, so that is what runs; the arithmetic is the same up to
float32 summation order.
"""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F


def _split_groups(conv: nn.Module, x: torch.Tensor) -> bool:
    """Whether ``conv`` on ``x`` is run as the 2-group convolution of the repeated input."""
    # a module with forward hooks (e.g. the MAC counter's) runs itself so its hooks see the call; bf16
    # (autocast) always takes oneDNN's kernels already; a trace (ONNX export) keeps the plain convolution,
    # which other runtimes run well
    return (x.device.type == "cpu" and x.shape[0] == 1 and conv.groups == 1 and not conv._forward_hooks
            and x.dtype == torch.float32 and not torch.is_autocast_enabled("cpu")
            and not torch.jit.is_tracing())


def _bf16_weight_grad_broken(conv: nn.Module, x: torch.Tensor) -> bool:
    """Whether bf16 autocast would give ``conv`` on ``x`` a garbage weight gradient.

    PyTorch 2.13's CPU bf16 backward of a stride-1 ``conv3d`` whose input has depth 2 (16 or more
    channels) reads uninitialised memory: the weight gradient changes from call to call, now and then
    inf or NaN (``tests/model/test_layers.py`` pins it). The U-Net hits it in the last cascade stage (8
    hypotheses halve twice to 2), so such a convolution runs in float32; it is tiny.
    """
    return (x.device.type == "cpu" and torch.is_autocast_enabled("cpu") and x.shape[2] == 2
            and isinstance(conv, nn.Conv3d) and conv.stride[0] == 1 and conv.weight.requires_grad)


def conv3d(conv: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """``conv(x)`` for an ``nn.Conv3d`` or ``nn.ConvTranspose3d`` with the fast CPU kernel where it
    applies (see the module doc). x: ``(B, C, D, H, W)``; channels-last 3-D input gives the fastest
    kernels and a channels-last output."""
    if _bf16_weight_grad_broken(conv, x):
        with torch.autocast("cpu", enabled=False):
            return conv(x.float())
    if not _split_groups(conv, x):
        return conv(x)
    x2 = torch.cat((x, x), 1)
    w, bias = conv.weight, conv.bias
    transposed = isinstance(conv, nn.ConvTranspose3d)
    odd = conv.out_channels % 2
    if odd:  # one zero output channel more, dropped afterwards (e.g. a single-depth probability layer)
        w = torch.cat((w, w.new_zeros((w.shape[0], 1) + w.shape[2:]) if transposed
                       else w.new_zeros((1,) + w.shape[1:])), 1 if transposed else 0)
        bias = None if bias is None else torch.cat((bias, bias.new_zeros(1)))
    if transposed:
        # weight (C_in, C_out, k...): group g maps its input copy to output channels of half g
        half = w.shape[1] // 2
        w = torch.cat((w[:, :half], w[:, half:]), 0)
        y = F.conv_transpose3d(x2, w, bias, conv.stride, conv.padding, conv.output_padding, 2, conv.dilation)
    else:
        # weight (C_out, C_in, k...): its two halves along C_out are already the two groups' weights
        y = F.conv3d(x2, w, bias, conv.stride, conv.padding, conv.dilation, 2)
    return y[:, :conv.out_channels] if odd else y


class _ConvBNReLU(nn.Module):
    conv_cls = nn.Conv2d
    bn_cls = nn.BatchNorm2d
    transposed = False

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int = 3, stride: int = 1,
                 padding: int = 1, output_padding: int = 0, relu: bool = True, bn: bool = True,
                 bn_momentum: float = 0.1):
        super().__init__()
        extra = {"output_padding": output_padding} if self.transposed else {}
        self.conv = self.conv_cls(in_channels, out_channels, kernel_size, stride=stride, padding=padding,
                                  bias=not bn, **extra)
        self.bn = self.bn_cls(out_channels, momentum=bn_momentum) if bn else None
        self.relu = relu

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = conv3d(self.conv, x) if self.conv.weight.dim() == 5 else self.conv(x)
        if self.bn is not None:
            x = self.bn(x)
        return F.relu(x, inplace=True) if self.relu else x


class ConvBNReLU2d(_ConvBNReLU):
    """2-D conv -> BN -> ReLU."""


class DeconvBNReLU2d(_ConvBNReLU):
    """2-D transposed conv -> BN -> ReLU (stride 2, padding 1, output_padding 1 doubles H and W)."""

    conv_cls = nn.ConvTranspose2d
    transposed = True


class ConvBNReLU3d(_ConvBNReLU):
    """3-D conv -> BN -> ReLU."""

    conv_cls = nn.Conv3d
    bn_cls = nn.BatchNorm3d


class DeconvBNReLU3d(_ConvBNReLU):
    """3-D transposed conv -> BN -> ReLU (stride 2, padding 1, output_padding 1 doubles D, H and W)."""

    conv_cls = nn.ConvTranspose3d
    bn_cls = nn.BatchNorm3d
    transposed = True


__all__ = ["ConvBNReLU2d", "DeconvBNReLU2d", "ConvBNReLU3d", "DeconvBNReLU3d"]
