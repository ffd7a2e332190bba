"""Convolution + BatchNorm + ReLU blocks.

Attribute names (``conv``, ``bn``) follow the released checkpoints so their state_dicts load as is.
"""
from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F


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
        x = self.conv(x)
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
