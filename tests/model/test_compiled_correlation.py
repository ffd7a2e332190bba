"""The fused compiled warp-and-correlate against the torch warp (grid_sample) + group correlation."""
import pytest
import torch

from dmvsnet.model.compiled_correlation import fused_correlation_volume
from dmvsnet.model.cost_volume import correlation_volume


@pytest.mark.parametrize("channels,groups,depths", [(16, 2, 6), (8, 2, 4), (12, 4, 3)])
def test_matches_torch_correlation_volume(channels, groups, depths, cameras, features):
    h, w = 24, 40
    gen = torch.Generator().manual_seed(channels)
    projs = cameras(4, h, w)
    feats = [features(channels, h, w, gen) for _ in range(4)]
    depth = 60 + 10 * torch.rand(1, 1, h, w, generator=gen) + 3.0 * torch.arange(depths).view(1, -1, 1, 1)
    with torch.no_grad():
        want = correlation_volume(feats[0], feats[1:], projs, depth, groups)
        got = fused_correlation_volume(feats[0], feats[1:], projs, depth, groups)
    assert got.shape == want.shape == (1, groups, depths, h, w)
    outside = (want == 0).float().mean().item()
    assert 0.01 < outside < 0.9  # the check covers samples beyond the border too
    torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-5)


def test_batch_items_use_their_own_cameras_and_no_source_gives_zeros(cameras, features):
    h, w = 16, 24
    gen = torch.Generator().manual_seed(3)
    projs = cameras(3, h, w)
    swapped = [torch.cat([p, q]) for p, q in zip(projs, [projs[1], projs[0]])]  # sources 1, 2 and 2, 1
    feats = [features(8, h, w, gen).repeat(2, 1, 1, 1) for _ in range(3)]
    depth = (50 + 2.0 * torch.arange(3)).view(1, -1, 1, 1).expand(2, 3, h, w).contiguous()
    with torch.no_grad():
        want = correlation_volume(feats[0], feats[1:], swapped, depth)
        got = fused_correlation_volume(feats[0], feats[1:], swapped, depth)
        empty = fused_correlation_volume(feats[0], [], [], depth)
    torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-5)
    assert got.is_contiguous(memory_format=torch.channels_last_3d)
    assert not torch.equal(got[0], got[1])
    assert empty.shape == (2, 2, 3, h, w) and not empty.any()


def test_tile_channels_equals_repeat_in_channels_last_format():
    from dmvsnet.model.compiled_correlation import tile_channels
    gen = torch.Generator().manual_seed(5)
    plain = torch.randn(2, 2, 3, 5, 7, generator=gen)
    for volume in (plain, plain.contiguous(memory_format=torch.channels_last_3d)):
        tiled = tile_channels(volume, 8)
        assert tiled.is_contiguous(memory_format=torch.channels_last_3d)
        torch.testing.assert_close(tiled, volume.repeat(1, 8, 1, 1, 1), rtol=0, atol=0)


def test_non_finite_hypotheses_sample_nothing(cameras, features):
    """The sums are compiled with reassociation but without finite-math assumptions: a NaN or infinite
    depth still lands outside every source view and adds nothing, as grid_sample's zero padding does
    for such a hypothesis, and the other pixels keep their values."""
    h, w = 16, 24
    gen = torch.Generator().manual_seed(8)
    projs = cameras(3, h, w)
    feats = [features(8, h, w, gen) for _ in range(3)]
    depth = (400 + 20.0 * torch.arange(3)).view(1, -1, 1, 1).expand(1, 3, h, w).contiguous()
    broken = depth.clone()
    broken[0, 1, 8, 12], broken[0, 0, 6, 10] = float("nan"), float("inf")
    with torch.no_grad():
        want = fused_correlation_volume(feats[0], feats[1:], projs, depth)
        got = fused_correlation_volume(feats[0], feats[1:], projs, broken)
    assert torch.isfinite(got).all()
    assert not got[0, :, 1, 8, 12].any() and not got[0, :, 0, 6, 10].any()
    assert want[0, :, 1, 8, 12].abs().sum() > 0 and want[0, :, 0, 6, 10].abs().sum() > 0
    keep = torch.ones_like(got, dtype=torch.bool)
    keep[0, :, 1, 8, 12] = keep[0, :, 0, 6, 10] = False
    assert torch.equal(got[keep], want[keep])
