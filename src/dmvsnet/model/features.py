"""Feature pyramid with doubled output channels.

Each stage's output is split in two halves: the first feeds the dual-depth pass, the second (the
``_c`` half of the release) feeds the cascade dual-depth (refinement) pass of the same stage.
"""
from __future__ import annotations

from typing import List, Tuple

import torch
import torch.nn as nn
import torch.nn.functional as F

from dmvsnet.model.layers import ConvBNReLU2d


class FeaturePyramid(nn.Module):
    """FPN over 3 scales (1/4, 1/2, 1) with ``2 * [4c, 2c, c]`` output channels (c = base_channels).

    Input ``(B, 3, H, W)``; output per stage (coarse first) a pair ``(match, refine)`` with shapes
    ``(B, 4c, H/4, W/4)``, ``(B, 2c, H/2, W/2)``, ``(B, c, H, W)``.
    """

    def __init__(self, base_channels: int = 8, doubled: bool = True):
        super().__init__()
        c = base_channels
        k = 2 if doubled else 1
        self.doubled = doubled
        self.conv0 = nn.Sequential(ConvBNReLU2d(3, c, 3, 1, 1), ConvBNReLU2d(c, c, 3, 1, 1))
        self.conv1 = nn.Sequential(ConvBNReLU2d(c, 2 * c, 5, 2, 2), ConvBNReLU2d(2 * c, 2 * c, 3, 1, 1),
                                   ConvBNReLU2d(2 * c, 2 * c, 3, 1, 1))
        self.conv2 = nn.Sequential(ConvBNReLU2d(2 * c, 4 * c, 5, 2, 2), ConvBNReLU2d(4 * c, 4 * c, 3, 1, 1),
                                   ConvBNReLU2d(4 * c, 4 * c, 3, 1, 1))
        self.out1 = nn.Conv2d(4 * c, 4 * c * k, 1, bias=False)
        self.inner1 = nn.Conv2d(2 * c, 4 * c, 1, bias=True)
        self.inner2 = nn.Conv2d(c, 4 * c, 1, bias=True)
        self.out2 = nn.Conv2d(4 * c, 2 * c * k, 3, padding=1, bias=False)
        self.out3 = nn.Conv2d(4 * c, c * k, 3, padding=1, bias=False)
        self.out_channels = [4 * c, 2 * c, c]

    def _split(self, x: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        if not self.doubled:
            return x, x
        half = x.shape[1] // 2
        return x[:, :half], x[:, half:]

    def forward(self, image: torch.Tensor) -> List[Tuple[torch.Tensor, torch.Tensor]]:
        conv0 = self.conv0(image)
        outs, inner = self._coarse(conv0)
        outs.append(self._fine(conv0, inner))
        return outs

    def _coarse(self, conv0: torch.Tensor):
        conv1 = self.conv1(conv0)
        conv2 = self.conv2(conv1)
        outs = [self._split(self.out1(conv2))]
        inner = F.interpolate(conv2, scale_factor=2.0, mode="nearest") + self.inner1(conv1)
        outs.append(self._split(self.out2(inner)))
        return outs, inner

    def _fine(self, conv0: torch.Tensor, inner: torch.Tensor) -> Tuple[torch.Tensor, torch.Tensor]:
        return self._split(self._fine_map(conv0, inner))

    def _fine_map(self, conv0: torch.Tensor, inner: torch.Tensor) -> torch.Tensor:
        inner = F.interpolate(inner, scale_factor=2.0, mode="nearest") + self.inner2(conv0)
        return self.out3(inner)

    # --- the finest level later (inference memory) -----------------------------------------------
    def coarse_levels(self, image: torch.Tensor) -> Tuple[List[Tuple[torch.Tensor, torch.Tensor]],
                                                          torch.Tensor]:
        """The two coarse levels of :meth:`forward`, and what :meth:`fine_level` needs besides the
        image: the ``(B, 4c, H/2, W/2)`` top-down map, a quarter of the finest level's size. A
        prediction then holds the finest maps of its views only from the stage that reads them."""
        return self._coarse(self.conv0(image))

    def fine_level(self, image: torch.Tensor, inner: torch.Tensor, band_bytes: int = 0
                   ) -> Tuple[torch.Tensor, torch.Tensor]:
        """The finest level of :meth:`forward` from the image and :meth:`coarse_levels`' map (the
        two full-resolution layers of ``conv0`` are computed again: ~3 % of the pyramid's work).

        ``band_bytes`` > 0: computed in bands of rows whose widest map (the ``4c``-channel top-down
        sum) holds about that many bytes, so the full-resolution intermediates never exist whole;
        each band reads 4 more rows on either side (the three 3x3 layers between image and output
        need 3; 4 keeps the band on even rows of the half-size map) and keeps only its own."""
        if band_bytes <= 0:
            return self._fine(self.conv0(image), inner)
        b, _, h, w = image.shape
        per_row = 2 * b * inner.shape[1] * w * inner.element_size()
        step = max(2, band_bytes // max(1, per_row))
        step -= step % 2
        out = None
        for a in range(0, h, step):
            stop = min(a + step, h)
            lo, hi = max(a - 4, 0), min(stop + 4, h)  # 3 rows of halo, widened to even rows for inner
            band = self._fine_map(self.conv0(image[..., lo:hi, :]), inner[..., lo // 2: (hi + 1) // 2, :])
            if out is None:
                out = torch.empty(band.shape[:2] + (h, w), dtype=band.dtype)
            out[..., a:stop, :].copy_(band[..., a - lo: stop - lo, :])
            del band
        return self._split(out)


__all__ = ["FeaturePyramid"]
