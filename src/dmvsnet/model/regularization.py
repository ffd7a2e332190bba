"""3-D CNN cost regularisation: the U-Nets that turn a cost volume into probability logits.

``CostRegNet3d`` is the first-pass network (a 3-level 3-D U-Net); ``RefineRegNet`` is the one of the
cascade dual-depth pass, whose volume has only 4 hypotheses: after two strided 3-D convolutions its
depth axis is 1, so the bottom level runs as 2-D convolutions. ``DualBranch`` holds the two branches
(``cosR_small``, ``cosR_huge``) whose outputs are concatenated along channels; ``SingleBranch`` the one
branch of the single-branch variants.
"""
from __future__ import annotations

from typing import Callable, Optional

import torch
import torch.nn as nn

from dmvsnet.model.layers import ConvBNReLU2d, ConvBNReLU3d, DeconvBNReLU2d, DeconvBNReLU3d, conv3d


LayerFn = Callable[[str, torch.Tensor], torch.Tensor]
UpAddFn = Callable[[str, torch.Tensor, torch.Tensor], torch.Tensor]


def unet_forward(layer: LayerFn, x: torch.Tensor, refine: bool, inplace: bool = False,
                 up_add: Optional[UpAddFn] = None) -> torch.Tensor:
    """The U-Net's topology, written once for the trained network and the fast inference rewrite.

    Args:
        layer: runs the named layer (``conv0`` ... ``conv11``, ``prob``) on a tensor.
        x: ``(B, C, D, H, W)`` volume; refine: the bottom level is 2-D (depth axis 1 there).
        inplace: add the skip connections in place (inference only: autograd needs the ReLU outputs).
        up_add: ``up_add(name, t, skip)`` returns the upsampling layer ``name`` (``conv7``, ``conv9``,
            ``conv11``) of ``t`` plus ``skip``, and may reuse ``skip``'s memory (inference only);
            default: the layer's output plus the skip.
    """
    def add(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return a.add_(b) if inplace else a + b

    if up_add is None:
        def up_add(name: str, t: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
            return add(layer(name, t), skip)

    conv0 = layer("conv0", x)
    del x
    conv2 = layer("conv2", layer("conv1", conv0))
    conv4 = layer("conv4", layer("conv3", conv2))
    if refine:
        conv4 = conv4.squeeze(2)
    y = up_add("conv7", layer("conv6", layer("conv5", conv4)), conv4)
    del conv4
    if refine:
        y = y.unsqueeze(2)
    y = up_add("conv9", y, conv2)
    del conv2
    y = up_add("conv11", y, conv0)
    del conv0
    return layer("prob", y)


class _UNet(nn.Module):
    """The shared shape of both U-Nets: a 3-D encoder of two strided levels (conv0-conv4), a bottom
    level, and 3-D decoder levels with skip connections; subclasses build the bottom level.

    On the CPU the volume runs in channels-last 3-D layout, where oneDNN's kernels are fastest (in
    float32; under bf16 autocast the layout is left as it comes, as released)."""

    refine = False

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

    def _layer(self, name: str, x: torch.Tensor) -> torch.Tensor:
        module = getattr(self, name)
        return conv3d(module, x) if name == "prob" else module(x)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, G, D, H, W)`` volume -> ``(B, K, D, H, W)`` logits (contiguous)."""
        # (memory layouts mean nothing to a trace for ONNX, whose runtime picks its own)
        if x.device.type == "cpu" and not torch.is_autocast_enabled("cpu") and not torch.jit.is_tracing():
            x = x.contiguous(memory_format=torch.channels_last_3d)
        return unet_forward(self._layer, x, self.refine).contiguous()


class CostRegNet3d(_UNet):
    """``(B, G, D, H, W)`` similarity volume -> ``(B, K, D, H, W)`` logits; D, H, W divisible by 8."""

    def __init__(self, in_channels: int = 2, base_channels: int = 8, out_channels: int = 2):
        super().__init__(in_channels, base_channels, out_channels)

    def _build_bottom(self, c: int) -> None:
        self.conv5 = ConvBNReLU3d(4 * c, 8 * c, stride=2)
        self.conv6 = ConvBNReLU3d(8 * c, 8 * c)
        self.conv7 = DeconvBNReLU3d(8 * c, 4 * c, stride=2, output_padding=1)


class RefineRegNet(_UNet):
    """``(B, G, 4, H, W)`` volume of the 4 refinement hypotheses -> ``(B, K, 4, H, W)`` logits."""

    refine = True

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
        return super().forward(x)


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


__all__ = ["unet_forward", "CostRegNet3d", "RefineRegNet", "DualBranch", "SingleBranch"]
