"""The 3-D CNN's full-resolution ends computed in bands of rows, for inference memory.

At the last stage the U-Net's first layer (``conv0``: 16 channels x D x H x W, 0.5 GB at 1152x864)
and its last decoder level (``relu(deconv(y)) + conv0``, then ``prob``) are the largest tensors of a
prediction, while the cost volume they start from has only ``groups`` (2) channels. So the volume is
kept whole and the rest is computed as *row sources*, objects that give any band of rows of their
tensor on demand:

* :class:`TiledRows`: rows of the volume, its channels tiled for the merged first layer;
* :class:`ConvRows`: rows of a convolution of another source (stride 1 or 2 along the rows), which
  reads the source's rows with the one-row halo a 3x3x3 kernel needs;
* :class:`UpAddRows`: rows of an upsampling layer plus a skip connection given as a source.

:func:`materialize` computes a source's whole tensor band by band. A first layer of at most
:data:`STREAM_BYTES` is materialized; a larger one never exists whole: ``conv1`` is materialized from
its rows, and ``conv11``'s sum with it is a source that ``prob`` reads, so conv0 is computed twice
(a cheap 2-to-16-channel layer) instead of being held. :func:`upsample_add_` adds the other upsampling
layers into their (whole) skip connections in place, band by band.

A convolution of kernel 3, padding 1 and stride ``s`` along the rows gives output row ``o`` from
input rows ``s o - 1 .. s o + 1`` (zeros beyond the image, as its padding).

A transposed convolution of kernel 3, stride 2, padding 1 and output padding 1 along the rows (as
every upsampling layer of the network is) gives output row ``o`` from input rows ``(o + 1 - k) / 2``
for the taps ``k`` where that is an integer: row ``o / 2`` for even ``o``, rows ``(o - 1) / 2`` and
``(o + 1) / 2`` for odd ``o``. The values are the whole layer's, summed in the same order per output
element.
"""
from __future__ import annotations

from typing import Optional

import torch
import torch.nn as nn

from dmvsnet.model.compiled_correlation import tile_channels

BAND_BYTES = 32 * 2 ** 20  # a band's output at most about this (small enough to stay out of the peak)
# a first layer whose whole output would be larger is never kept: it is recomputed, a band at a time,
# from the (G-channel, 8x smaller) volume where the second layer and the last skip connection read it
STREAM_BYTES = 256 * 2 ** 20


def is_row_upsampler(layer: nn.Module) -> bool:
    """Whether ``layer`` (a :class:`~dmvsnet.model.inference_rewrite.FusedConv`) is a transposed
    convolution that doubles the rows as banding assumes."""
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


def _check_upsampler(layer: nn.Module, x: torch.Tensor, skip_rows: int) -> None:
    if not is_row_upsampler(layer):
        raise ValueError("banded upsampling needs a transposed convolution of kernel 3, stride 2, "
                         "padding 1 and output padding 1 along the rows")
    if skip_rows != 2 * x.shape[-2]:
        raise ValueError(f"skip has {skip_rows} rows; the layer makes {2 * x.shape[-2]}")


def _upsampled_rows(layer: nn.Module, x: torch.Tensor, c: int, d: int) -> torch.Tensor:
    """Rows ``[c, d)`` of ``layer(x)``, a row-doubling transposed convolution: output row ``o`` reads
    input row ``o / 2`` (``o`` even) or rows ``(o - 1) / 2`` and ``(o + 1) / 2`` (``o`` odd)."""
    i0, i1 = c // 2, min(d // 2 + 1, x.shape[-2])
    return layer(_dense(x[..., i0:i1, :]))[..., c - 2 * i0: d - 2 * i0, :]


def upsample_add_(layer: nn.Module, x: torch.Tensor, skip: torch.Tensor,
                  band_bytes: int = BAND_BYTES) -> torch.Tensor:
    """``skip += layer(x)`` in place, band by band along the rows; returns ``skip``.

    Args:
        layer: a row-doubling transposed convolution (:func:`is_row_upsampler`) with its bias and ReLU.
        x: ``(B, C, [D,] H, W)`` input; skip: ``(B, C', [D',] 2H, W')``, the shape of ``layer(x)``.
    """
    _check_upsampler(layer, x, skip.shape[-2])
    step = band_rows(layer, x, band_bytes)
    for a in range(0, skip.shape[-2], step):
        b = min(a + step, skip.shape[-2])
        skip[..., a:b, :].add_(_upsampled_rows(layer, x, a, b))
    return skip


class ConvRows:
    """``layer(source)`` as rows computed on demand: a convolution of kernel 3 and padding 1 along the
    rows, stride 1 or 2 there (output row ``o`` reads input rows ``s o - 1 .. s o + 1``).

    ``source`` is any row source (this class, :class:`TiledRows`, :class:`UpAddRows`): ``shape``,
    ``take(a, b)`` (its rows ``[a, b)``), ``band_cost()`` (bytes held per output row while taking)
    and ``release()``.
    """

    def __init__(self, layer: nn.Module, source, dtype: Optional[torch.dtype] = None):
        if layer.weight.shape[-2] != 3 or layer.padding[-2] != 1 or layer.stride[-2] not in (1, 2):
            raise ValueError("banded convolution needs kernel 3, padding 1 and stride 1 or 2 along the rows")
        self.layer, self.source, self.dtype = layer, source, dtype
        spatial = source.shape[2:]
        strides = layer.stride[-len(spatial):]
        self.shape = (source.shape[0], layer.weight.shape[0]) + tuple(
            (n - 1) // s + 1 for n, s in zip(spatial, strides))
        self.element_size = torch.finfo(dtype or layer.weight.dtype).bits // 8

    def band_cost(self) -> int:
        return _row_bytes(self.shape, self.element_size) + self.layer.stride[-2] * self.source.band_cost()

    def take(self, a: int, b: int) -> torch.Tensor:
        s = self.layer.stride[-2]
        lo = max(s * (a - 1), 0)  # a multiple of s, so the band's output rows are whole rows of the layer's
        hi = min(s * (b - 1) + 2, self.source.shape[-2])
        x = self.source.take(lo, hi)
        if self.dtype is not None:
            x = x.to(self.dtype)
        off = a - lo // s
        return self.layer(_dense(x))[..., off: off + b - a, :]

    def release(self) -> None:
        self.source.release()


class TiledRows:
    """A whole cost volume's rows with its channels tiled for the merged first layer
    (:func:`~dmvsnet.model.compiled_correlation.tile_channels`), a row source (see :class:`ConvRows`).
    The untiled volume is small (``groups`` channels); the tiled one, and the first layer's output,
    are what would not be."""

    def __init__(self, volume: torch.Tensor, tile: int):
        self.volume, self.tile = volume, tile
        self.shape = (volume.shape[0], tile * volume.shape[1]) + tuple(volume.shape[2:])

    def band_cost(self) -> int:
        return _row_bytes(self.shape, self.volume.element_size()) * 2

    def take(self, a: int, b: int) -> torch.Tensor:
        return tile_channels(self.volume[..., a:b, :], self.tile)

    def release(self) -> None:
        self.volume = None


class UpAddRows:
    """``layer(x) + skip`` as rows computed on demand, ``layer`` a row-doubling transposed convolution
    (:func:`is_row_upsampler`) and ``skip`` a row source of that shape (see :class:`ConvRows`)."""

    def __init__(self, layer: nn.Module, x: torch.Tensor, skip):
        _check_upsampler(layer, x, skip.shape[-2])
        self.layer, self.x, self.skip, self.shape = layer, x, skip, tuple(skip.shape)

    def band_cost(self) -> int:
        return _row_bytes(self.shape, self.x.element_size()) + self.skip.band_cost()

    def take(self, c: int, d: int) -> torch.Tensor:
        return _upsampled_rows(self.layer, self.x, c, d).add_(self.skip.take(c, d))

    def release(self) -> None:
        self.skip.release()


def _dense(x: torch.Tensor) -> torch.Tensor:
    """``x`` dense in channels-last order: a band cut from a channels-last tensor is strided, and a
    strided input would send the convolution to a slow kernel."""
    return x.contiguous(memory_format=torch.channels_last_3d if x.dim() == 5 else torch.channels_last)


def _row_bytes(shape, element_size: int) -> int:
    n = element_size
    for size in shape:
        n *= size
    return n // shape[-2]


def materialize(source, band_bytes: int = BAND_BYTES) -> torch.Tensor:
    """A row source's whole tensor (channels-last), computed band by band."""
    rows = source.shape[-2]
    step = max(1, band_bytes // max(1, source.band_cost()))
    out = None
    for a in range(0, rows, step):
        b = min(a + step, rows)
        band = source.take(a, b)
        if out is None:
            fmt = torch.channels_last_3d if band.dim() == 5 else torch.channels_last
            out = torch.empty(band.shape[:-2] + (rows, band.shape[-1]), dtype=band.dtype, memory_format=fmt)
        out[..., a:b, :].copy_(band)
        del band
    return out


__all__ = ["BAND_BYTES", "STREAM_BYTES", "ConvRows", "TiledRows", "UpAddRows", "band_rows",
           "is_row_upsampler", "materialize", "upsample_add_"]
