"""The differentiable compiled warp-and-correlate against grid_sample + group correlation: values and
gradients of the reference and source features."""
import pytest
import torch

from dmvsnet.model.cost_volume import correlation_volume
from dmvsnet.model.trainable_correlation import trainable_correlation_volume


@pytest.mark.parametrize("channels,groups,depths,views", [(16, 2, 6, 4), (8, 2, 4, 2), (12, 4, 3, 3)])
def test_values_and_gradients_match_grid_sample(channels, groups, depths, views, cameras, features):
    h, w = 24, 40
    gen = torch.Generator().manual_seed(channels + views)
    projs = cameras(views, h, w)
    feats = [features(channels, h, w, gen).requires_grad_() for _ in range(views)]
    depth = 60 + 10 * torch.rand(1, 1, h, w, generator=gen) + 3.0 * torch.arange(depths).view(1, -1, 1, 1)
    want = correlation_volume(feats[0], feats[1:], projs, depth, groups)
    got = trainable_correlation_volume(feats[0], feats[1:], projs, depth, groups)
    assert got.shape == want.shape == (1, groups, depths, h, w)
    scale = want.abs().max()
    assert (got - want).abs().max() <= 1e-5 * scale
    upstream = torch.randn(want.shape, generator=gen)
    g_want = torch.autograd.grad(want, feats, upstream)
    g_got = torch.autograd.grad(got, feats, upstream)
    assert g_want[0].abs().max() > 0 and g_want[1].abs().max() > 0  # the first source overlaps
    top = max(float(g.abs().max()) for g in g_want)
    for a, b in zip(g_got, g_want):
        assert (a - b).abs().max() <= 1e-5 * top


def test_batch_of_two_is_two_samples(cameras, features):
    h, w, c = 16, 24, 8
    gen = torch.Generator().manual_seed(3)
    projs = [torch.cat([p, p]) for p in cameras(3, h, w)]
    feats = [torch.cat([features(c, h, w, gen), features(c, h, w, gen)]).requires_grad_() for _ in range(3)]
    depth = 60 + 5 * torch.rand(2, 4, h, w, generator=gen)
    both = trainable_correlation_volume(feats[0], feats[1:], projs, depth, 2)
    for i in range(2):
        one = trainable_correlation_volume(feats[0][i:i + 1], [f[i:i + 1] for f in feats[1:]],
                                           [p[i:i + 1] for p in projs],
                                           depth[i:i + 1], 2)
        assert torch.equal(both[i:i + 1], one)
