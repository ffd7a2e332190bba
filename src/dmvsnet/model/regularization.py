"""3-D CNN cost regularisation: the U-Nets that turn a cost volume into probability logits.

``CostRegNet3d`` is the first-pass network (a 3-level 3-D U-Net); ``RefineRegNet`` is the one of the
cascade dual-depth pass, whose volume has only 4 hypotheses: after two strided 3-D convolutions its
depth axis is 1, so the bottom level runs as 2-D convolutions. ``DualBranch`` holds the two branches
(``cosR_small``, ``cosR_huge``) whose outputs are concatenated along channels; ``SingleBranch`` the one
branch of the single-branch variants.
"""
from __future__ import annotations

import torch
import torch.nn as nn

from dmvsnet.model.layers import ConvBNReLU2d, ConvBNReLU3d, DeconvBNReLU2d, DeconvBNReLU3d


class _UNet(nn.Module):
    """The shared shape of both U-Nets: a 3-D encoder of two strided levels (conv0-conv4), a bottom
    level, and 3-D decoder levels with skip connections; subclasses build the bottom level."""

    def __init__(self, in_channels: int, base_channels: int, out_channels: int):
        super().__init__()
        c = base_channels
        self.conv0 = ConvBNReLU3d(in_channels, c)
        self.conv1 = ConvBNReLU3d(c, 2 * c, stride=2)
        self.conv2 = ConvBNReLU3d(2 * c, 2 * c)
        self.conv3 = ConvBNReLU3d(2 * c, 4 * c, stride=2)
        self.conv4 = ConvBNReLU3d(4 * c, 4 * c)
        self._build_bottom(c)
        self.conv9 = DeconvBNReLU3d(4 * c, 2 * c, stride=2, output_padding=1)
        self.conv11 = DeconvBNReLU3d(2 * c, c, stride=2, output_padding=1)
        self.prob = nn.Conv3d(c, out_channels, 3, stride=1, padding=1, bias=False)

    def _build_bottom(self, c: int) -> None:
        raise NotImplementedError


class CostRegNet3d(_UNet):
    """``(B, G, D, H, W)`` similarity volume -> ``(B, K, D, H, W)`` logits; D, H, W divisible by 8."""

    def __init__(self, in_channels: int = 2, base_channels: int = 8, out_channels: int = 2):
        super().__init__(in_channels, base_channels, out_channels)

    def _build_bottom(self, c: int) -> None:
        self.conv5 = ConvBNReLU3d(4 * c, 8 * c, stride=2)
        self.conv6 = ConvBNReLU3d(8 * c, 8 * c)
        self.conv7 = DeconvBNReLU3d(8 * c, 4 * c, stride=2, output_padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        conv0 = self.conv0(x)
        conv2 = self.conv2(self.conv1(conv0))
        conv4 = self.conv4(self.conv3(conv2))
        x = self.conv6(self.conv5(conv4))
        x = conv4 + self.conv7(x)
        x = conv2 + self.conv9(x)
        x = conv0 + self.conv11(x)
        return self.prob(x)


class RefineRegNet(_UNet):
    """``(B, G, 4, H, W)`` volume of the 4 refinement hypotheses -> ``(B, K, 4, H, W)`` logits."""

    def __init__(self, in_channels: int = 2, base_channels: int = 8, out_channels: int = 2):
        super().__init__(in_channels, base_channels, out_channels)

    def _build_bottom(self, c: int) -> None:
        # the depth axis is 1 at this level: 2-D convolutions
        self.conv5 = ConvBNReLU2d(4 * c, 8 * c, 3, stride=2, padding=1)
        self.conv6 = ConvBNReLU2d(8 * c, 8 * c, 3, padding=1)
        self.conv7 = DeconvBNReLU2d(8 * c, 4 * c, 3, stride=2, padding=1, output_padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[2] != 4:
            raise ValueError(f"the refinement volume must have 4 hypotheses, got {x.shape[2]}")
        conv0 = self.conv0(x)
        conv2 = self.conv2(self.conv1(conv0))
        conv4 = self.conv4(self.conv3(conv2)).squeeze(2)
        x = conv4 + self.conv7(self.conv6(self.conv5(conv4)))
        x = conv2 + self.conv9(x.unsqueeze(2))
        x = conv0 + self.conv11(x)
        return self.prob(x)


class DualBranch(nn.Module):
    """Two regularisation branches on the same volume; outputs concatenated: ``(B, 2K, D, H, W)``."""

    def __init__(self, net_cls, in_channels: int = 2, base_channels: int = 8, out_channels: int = 2):
        super().__init__()
        self.cosR_small = net_cls(in_channels, base_channels, out_channels)
        self.cosR_huge = net_cls(in_channels, base_channels, out_channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat((self.cosR_small(x), self.cosR_huge(x)), dim=1)


class SingleBranch(nn.Module):
    """One regularisation branch (the single-branch variants), under the first branch's key
    ``cosR_small`` so its weights are named as in the dual-branch network: ``(B, K, D, H, W)``."""

    def __init__(self, net_cls, in_channels: int = 2, base_channels: int = 8, out_channels: int = 2):
        super().__init__()
        self.cosR_small = net_cls(in_channels, base_channels, out_channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.cosR_small(x)


__all__ = ["CostRegNet3d", "RefineRegNet", "DualBranch", "SingleBranch"]
