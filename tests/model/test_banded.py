"""The full-resolution ends of the fast 3-D CNN computed in row bands equal the whole layers."""
import pytest
import torch
import torch.nn as nn
from support.tiny_model import TINY, tiny_inputs

from dmvsnet.model import DMVSNet
from dmvsnet.model.banded import (ConvRows, TiledRows, UpAddRows, band_rows, is_row_upsampler, materialize,
                                  upsample_add_)
from dmvsnet.model.compiled_correlation import tile_channels
from dmvsnet.model.inference_rewrite import FastDualRegNet, FusedConv, prepare_for_inference
from dmvsnet.model.features import FeaturePyramid

CL = torch.channels_last_3d


def _fused(module: nn.Module, relu: bool = True, groups: int = 1) -> FusedConv:
    gen = torch.Generator().manual_seed(module.weight.shape[0])
    weight = torch.randn(module.weight.shape, generator=gen)
    bias = torch.randn(weight.shape[1] * groups if module.transposed else weight.shape[0], generator=gen)
    return FusedConv(module, weight, bias, groups, relu)


def _up(dims: int, cin: int = 8, cout: int = 4) -> FusedConv:
    conv = (nn.ConvTranspose3d if dims == 3 else nn.ConvTranspose2d)(
        cin, cout, 3, stride=2, padding=1, output_padding=1, bias=False, groups=2)
    return _fused(conv, groups=2)


@pytest.mark.parametrize("dims,band_bytes", [(3, 1), (3, 2000), (3, 10 ** 9), (2, 1), (2, 3000)])
def test_upsample_added_into_the_skip_band_by_band_equals_the_whole_layer(dims, band_bytes):
    layer = _up(dims)
    gen = torch.Generator().manual_seed(dims)
    spatial = (3, 7, 5) if dims == 3 else (7, 5)
    x = torch.randn((1, 8) + spatial, generator=gen)
    skip = torch.randn((1, 4) + tuple(2 * s for s in spatial), generator=gen)
    want = layer(x) + skip
    got = upsample_add_(layer, x, skip.clone(), band_bytes)
    torch.testing.assert_close(got, want, rtol=1e-6, atol=1e-6)
    assert band_rows(layer, x, band_bytes) % 2 == 0


def test_only_row_doubling_transposed_convolutions_are_banded():
    plain = _fused(nn.Conv3d(4, 4, 3, padding=1, bias=False))
    other = _fused(nn.ConvTranspose3d(4, 4, 4, stride=2, padding=1, bias=False))
    assert not is_row_upsampler(plain) and not is_row_upsampler(other)
    with pytest.raises(ValueError, match="kernel 3, stride 2"):
        upsample_add_(other, torch.zeros(1, 4, 2, 3, 3), torch.zeros(1, 4, 4, 6, 6))
    with pytest.raises(ValueError, match="kernel 3, padding 1 and stride 1 or 2"):
        ConvRows(_fused(nn.Conv3d(4, 4, 5, padding=2, bias=False)), TiledRows(torch.zeros(1, 2, 2, 4, 4), 2))


def _volume(rows: int, seed: int = 3) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    return torch.randn(1, 2, 4, rows, 6, generator=gen).contiguous(memory_format=CL)


@pytest.mark.parametrize("rows", [9, 10])  # odd and even row counts (a stride-2 layer rounds up)
@pytest.mark.parametrize("band_bytes", [1, 5000, 10 ** 9])
def test_strided_layer_of_a_streamed_first_layer_equals_the_whole_layers(rows, band_bytes):
    volume = _volume(rows)
    first = _fused(nn.Conv3d(4, 8, 3, padding=1, bias=False, groups=2), groups=2)
    second = _fused(nn.Conv3d(8, 6, 3, stride=2, padding=1, bias=False))
    want_first = first(tile_channels(volume, 2))
    want = second(want_first)
    streamed = ConvRows(first, TiledRows(volume, 2))
    assert streamed.shape == tuple(want_first.shape)
    got_first = materialize(streamed, band_bytes)
    assert got_first.is_contiguous(memory_format=CL)
    torch.testing.assert_close(got_first, want_first, rtol=1e-6, atol=1e-6)
    strided = ConvRows(second, streamed)
    assert strided.shape == tuple(want.shape)
    torch.testing.assert_close(materialize(strided, band_bytes), want, rtol=1e-6, atol=1e-5)


@pytest.mark.parametrize("band_bytes", [1, 7000, 10 ** 9])
def test_last_layer_of_an_upsampled_sum_with_a_streamed_skip_equals_the_whole_layers(band_bytes):
    volume = _volume(10, seed=band_bytes % 89)
    first = _fused(nn.Conv3d(4, 4, 3, padding=1, bias=False, groups=2), groups=2)
    up = _up(3, 8, 4)
    head = _fused(nn.Conv3d(4, 2, 3, padding=1, bias=False), relu=False)
    y = torch.randn(1, 8, 2, 5, 3, generator=torch.Generator().manual_seed(1)).contiguous(memory_format=CL)
    want = head(up(y) + first(tile_channels(volume, 2)))
    source = UpAddRows(up, y, ConvRows(first, TiledRows(volume, 2)))
    got = materialize(ConvRows(head, source), band_bytes)
    torch.testing.assert_close(got, want, rtol=1e-6, atol=1e-5)
    source.release()
    assert source.skip.source.volume is None  # the volume is dropped with the chain


@pytest.mark.parametrize("band_bytes", [1, 20000, 10 ** 9])
def test_finest_features_in_bands_equal_the_whole_pyramid(band_bytes):
    torch.manual_seed(5)
    pyramid = FeaturePyramid(8).eval()
    image = torch.rand(1, 3, 40, 24)
    with torch.no_grad():
        want = pyramid(image)[-1]
        _, inner = pyramid.coarse_levels(image)
        got = pyramid.fine_level(image, inner, band_bytes)
    for g, w in zip(got, want):
        torch.testing.assert_close(g, w, rtol=1e-6, atol=1e-6)


def test_streaming_every_first_layer_keeps_the_fast_path_equal_to_the_plain_network():
    """``stream_bytes`` 0 recomputes every first layer where it is read (as the last stage of a large
    image does): the depth maps stay the plain network's."""
    torch.manual_seed(11)
    model = DMVSNet(TINY).eval()
    fast = prepare_for_inference(model)
    nets = [n for n in fast.modules() if isinstance(n, FastDualRegNet)]
    assert nets
    for n in nets:
        n.stream_bytes = 0
    calls = []
    original = ConvRows.take

    def counted(self, a, b):
        calls.append(self.layer)
        return original(self, a, b)

    ConvRows.take = counted
    try:
        with torch.no_grad():
            plain, streamed = model(*tiny_inputs()).depth, fast(*tiny_inputs()).depth
    finally:
        ConvRows.take = original
    assert sum(1 for layer in calls if layer is nets[0].conv0) >= 2  # conv0 read by conv1 and by prob
    assert ((plain - streamed).abs() / plain).max().item() < 1e-4
