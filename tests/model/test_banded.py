"""The full-resolution ends of the fast 3-D CNN computed in row bands equal the whole layers."""
import pytest
import torch
import torch.nn as nn

from dmvsnet.model.banded import band_rows, conv_from_bands, is_row_upsampler, upsample_add_
from dmvsnet.model.compiled_correlation import PreparedCorrelation, fused_correlation_volume
from dmvsnet.model.fast import FusedConv


def _fused(module: nn.Module, relu: bool = True, groups: int = 1) -> FusedConv:
    gen = torch.Generator().manual_seed(module.weight.shape[0])
    weight = torch.randn(module.weight.shape, generator=gen)
    bias = torch.randn(weight.shape[1] * groups if module.transposed else weight.shape[0], generator=gen)
    return FusedConv(module, weight, bias, groups, relu)


@pytest.mark.parametrize("dims,band_bytes", [(3, 1), (3, 2000), (3, 10 ** 9), (2, 1), (2, 3000)])
def test_upsample_added_into_the_skip_band_by_band_equals_the_whole_layer(dims, band_bytes):
    conv = (nn.ConvTranspose3d if dims == 3 else nn.ConvTranspose2d)(
        8, 4, 3, stride=2, padding=1, output_padding=1, bias=False, groups=2)
    layer = _fused(conv, groups=2)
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


def _scene(cameras, features, h=20, w=24, depths=5, seed=7):
    gen = torch.Generator().manual_seed(seed)
    projs = cameras(4, h, w)
    feats = [features(8, h, w, gen) for _ in range(4)]
    depth = 60 + 10 * torch.rand(1, 1, h, w, generator=gen) + 3.0 * torch.arange(depths).view(1, -1, 1, 1)
    return feats, projs, depth


@pytest.mark.parametrize("tile", [1, 2])
def test_prepared_correlation_bands_are_rows_of_the_volume(cameras, features, tile):
    feats, projs, depth = _scene(cameras, features)
    with torch.no_grad():
        whole = fused_correlation_volume(feats[0], feats[1:], projs, depth, 2, tile)
        prepared = PreparedCorrelation(feats[0], feats[1:], projs, depth, 2, tile)
        for a, b in ((0, 3), (3, 11), (11, 20), (19, 20)):
            band = prepared.band(a, b)
            assert band.is_contiguous(memory_format=torch.channels_last_3d)
            torch.testing.assert_close(band, whole[..., a:b, :], rtol=0, atol=0)
    prepared.release()
    with pytest.raises(RuntimeError, match="released"):
        prepared.band(0, 1)


@pytest.mark.parametrize("band_bytes", [1, 4000, 10 ** 9])
def test_first_layer_from_bands_equals_the_layer_on_the_whole_volume(cameras, features, band_bytes):
    feats, projs, depth = _scene(cameras, features, seed=band_bytes % 97)
    layer = _fused(nn.Conv3d(4, 8, 3, padding=1, bias=False, groups=2), groups=2)
    with torch.no_grad():
        want = layer(fused_correlation_volume(feats[0], feats[1:], projs, depth, 2, tile=2))
        prepared = PreparedCorrelation(feats[0], feats[1:], projs, depth, 2, tile=2)
        got = conv_from_bands(layer, prepared, band_bytes=band_bytes)
    assert got.is_contiguous(memory_format=torch.channels_last_3d)
    torch.testing.assert_close(got, want, rtol=1e-6, atol=1e-6)
    with pytest.raises(RuntimeError, match="released"):  # the volume's features are freed after it
        prepared.band(0, 1)
