"""Multiply-accumulate count of a forward pass, from forward hooks on the convolutions."""
from __future__ import annotations

import numpy as np
import torch
import torch.nn as nn

_CONVS = (nn.Conv2d, nn.Conv3d, nn.ConvTranspose2d, nn.ConvTranspose3d)


_NORMS = (nn.BatchNorm2d, nn.BatchNorm3d)


def _measure(model: nn.Module, height: int, width: int, views: int, convention: str = "true") -> int:
    total = 0

    def hook(mod, inputs, output):
        nonlocal total
        if isinstance(mod, _NORMS):
            total += 2 * inputs[0].numel() if convention == "thop" else 0
            return
        k = int(np.prod(mod.weight.shape[2:]))
        if convention == "thop":  # output elements x input channels x kernel, transposed convs included
            total += output.numel() * mod.in_channels // mod.groups * k
        elif isinstance(mod, (nn.ConvTranspose2d, nn.ConvTranspose3d)):
            total += inputs[0].numel() * mod.weight.shape[1] * k
        else:
            total += output.numel() * mod.weight.shape[1] * k

    handles = [m.register_forward_hook(hook) for m in model.modules() if isinstance(m, _CONVS + _NORMS)]
    try:
        dev = next(model.parameters()).device
        images = torch.rand(1, views, 3, height, width, device=dev)
        f = 1.2 * width
        k = torch.tensor([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1]], device=dev)
        intr = k.expand(1, views, 3, 3).clone()
        extr = torch.eye(4, device=dev).expand(1, views, 4, 4).clone()
        extr[0, :, 0, 3] = -10.0 * torch.arange(views, dtype=torch.float32)
        planes = torch.linspace(500, 900, model.options.num_depth, device=dev).unsqueeze(0)
        with torch.no_grad():
            model(images, intr, extr, planes)
    finally:
        for h in handles:
            h.remove()
    return total


def count_macs(model: nn.Module, height: int, width: int, views: int = 5, convention: str = "true") -> int:
    """Convolution MACs (incl. transposed) of one prediction at ``height x width`` with ``views`` views.

    ``convention='true'`` counts each multiply-accumulate once; ``'thop'`` counts as the thop profiler
    does (output size x input channels x kernel for transposed convolutions too, plus 2 per
    BatchNorm element), which is how the paper's Table 8 figure (502 G) was obtained.

    Every layer's output grows with the pixel count and only the feature network with the number of
    views, so the count is measured on a small input with 2 and 3 views and scaled exactly.
    """
    if height % 32 or width % 32:
        raise ValueError("height and width must be multiples of 32")
    h, w = 64, 64
    m2, m3 = _measure(model, h, w, 2, convention), _measure(model, h, w, 3, convention)
    per_view = m3 - m2
    shared = m2 - 2 * per_view
    return int(round((shared + per_view * views) * (height * width) / (h * w)))


__all__ = ["count_macs"]
