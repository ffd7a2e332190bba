"""The 3-D CNN's full-resolution ends computed in bands of rows, for inference memory.

The U-Net's first layer reads the cost volume and its last decoder level computes
``relu(deconv(y)) + conv0``; at full resolution these are the largest tensors of a prediction
(conv0 is 16 channels x D x H x W: 0.5 GB for stage 2 at 1152x864, the volume a quarter of that), and
computed whole they exist side by side. In bands of rows only one of them exists whole, plus a band:

* :func:`conv_from_bands`: the first layer from a :class:`~dmvsnet.model.compiled_correlation.
  PreparedCorrelation`, which computes the volume a band (and the one-row halo a 3x3x3 kernel reads)
  at a time, so the volume never exists whole.
* :func:`upsample_add_`: the upsampling layer added into its skip connection in place, band by band.

A stride-1 convolution of kernel 3 and padding 1 gives output rows ``[a, b)`` from input rows
``[a - 1, b]`` (zeros beyond the image, as its padding).

A transposed convolution of kernel 3, stride 2, padding 1 and output padding 1 along the rows (as
every upsampling layer of the network is) gives output row ``o`` from input rows ``(o + 1 - k) / 2``
for the taps ``k`` where that is an integer, so output rows ``[a, b)`` (``a``, ``b`` even) need input
rows ``[a / 2, b / 2]``: the band's own rows and one below. The values are the whole layer's, summed in
the same order per output element.
"""
from __future__ import annotations

import torch
import torch.nn as nn

BAND_BYTES = 32 * 2 ** 20  # a band's output at most about this (small enough to stay out of the peak)


def is_row_upsampler(layer: nn.Module) -> bool:
    """Whether ``layer`` (a :class:`~dmvsnet.model.fast.FusedConv`) is a transposed convolution that
    doubles the rows as banding assumes."""
    if not getattr(layer, "transposed", False):
        return False
    k = layer.weight.shape[-2]
    op = layer.output_padding
    return (k == 3 and layer.stride[-2] == 2 and layer.padding[-2] == 1
            and (op[-2] if isinstance(op, (tuple, list)) else op) == 1)


def band_rows(layer: nn.Module, x: torch.Tensor, band_bytes: int = BAND_BYTES) -> int:
    """Output rows per band (even, at least 2) for ``layer`` on ``x``."""
    row_elems = x.shape[0] * layer.weight.shape[1] * layer.groups * 2 * x.shape[-1]
    for size in x.shape[2:-2]:  # the depth axis of a 3-D layer, doubled too
        row_elems *= 2 * size
    rows_out = 2 * x.shape[-2]
    rows = max(2, band_bytes // max(1, row_elems * x.element_size()))
    return min(rows_out, rows - rows % 2)


def upsample_add_(layer: nn.Module, x: torch.Tensor, skip: torch.Tensor,
                  band_bytes: int = BAND_BYTES) -> torch.Tensor:
    """``skip += layer(x)`` in place, band by band along the rows; returns ``skip``.

    Args:
        layer: a row-doubling transposed convolution (:func:`is_row_upsampler`) with its bias and ReLU.
        x: ``(B, C, [D,] H, W)`` input; skip: ``(B, C', [D',] 2H, W')``, the shape of ``layer(x)``.
    """
    if not is_row_upsampler(layer):
        raise ValueError("banded upsampling needs a transposed convolution of kernel 3, stride 2, "
                         "padding 1 and output padding 1 along the rows")
    rows_in = x.shape[-2]
    if skip.shape[-2] != 2 * rows_in:
        raise ValueError(f"skip has {skip.shape[-2]} rows; the layer makes {2 * rows_in}")
    step = band_rows(layer, x, band_bytes)
    for a in range(0, 2 * rows_in, step):
        b = min(a + step, 2 * rows_in)
        i0, i1 = a // 2, min(b // 2 + 1, rows_in)
        band = layer(x[..., i0:i1, :])
        skip[..., a:b, :].add_(band[..., : b - a, :])
        del band
    return skip


def conv_from_bands(layer: nn.Module, volume, dtype: torch.dtype = torch.float32,
                    band_bytes: int = BAND_BYTES) -> torch.Tensor:
    """``layer(volume.band(0, rows))`` computed band by band; the volume is released afterwards.

    Args:
        layer: a stride-1 3-D convolution of kernel 3 and padding 1 along the rows.
        volume: a :class:`~dmvsnet.model.compiled_correlation.PreparedCorrelation` (``rows``,
            ``band(start, stop)`` -> ``(B, C, D, stop - start, W)``).
        dtype: what the layer computes in (the band is cast to it).
    Returns:
        ``(B, C', D, rows, W)`` in ``channels_last_3d`` format.
    """
    if layer.weight.shape[-2] != 3 or layer.padding[-2] != 1 or layer.stride[-2] != 1:
        raise ValueError("banded convolution needs kernel 3, stride 1 and padding 1 along the rows")
    rows = volume.rows
    per_row = (volume.batch * layer.weight.shape[0] * volume.hypotheses * volume.width
               * torch.finfo(dtype).bits // 8)
    step = max(1, band_bytes // max(1, per_row))
    out = None
    for a in range(0, rows, step):
        b = min(a + step, rows)
        lo, hi = max(a - 1, 0), min(b + 1, rows)
        band = layer(volume.band(lo, hi).to(dtype))
        if out is None:
            out = torch.empty(band.shape[:-2] + (rows, band.shape[-1]), dtype=band.dtype,
                              memory_format=torch.channels_last_3d)
        out[..., a:b, :].copy_(band[..., a - lo: a - lo + b - a, :])
        del band
    volume.release()
    return out


__all__ = ["BAND_BYTES", "band_rows", "conv_from_bands", "is_row_upsampler", "upsample_add_"]
