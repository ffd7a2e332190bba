"""BatchNorm statistics recomputed over samples: a plain average, independent of the state before."""
import pytest
import torch
from support.tiny_model import TINY, tiny_inputs

from dmvsnet.model import DMVSNet
from dmvsnet.training.batchnorm_stats import batchnorm_layers, recompute_batchnorm_stats


def _forward(model, batch):
    return model(*batch)


def test_statistics_are_the_average_over_the_samples_whatever_they_were_before():
    torch.manual_seed(0)
    model = DMVSNet(TINY).eval()
    layers = batchnorm_layers(model)
    momenta = [m.momentum for m in layers]
    weights = {k: v.clone() for k, v in model.state_dict().items()
               if "running" not in k and "num_batches" not in k}
    images, k, e, planes = tiny_inputs()
    batches = [(images * s, k, e, planes) for s in (0.5, 1.0)]
    for m in layers:  # garbage left by training
        m.running_mean.fill_(7.0)
        m.running_var.fill_(3.0)
    assert recompute_batchnorm_stats(model, batches, _forward) == 2
    first = [m.running_mean.clone() for m in layers]
    assert not model.training and [m.momentum for m in layers] == momenta
    assert all(torch.isfinite(t).all() and not torch.allclose(t, torch.full_like(t, 7.0)) for t in first)
    # the same samples in the other order give the same statistics: each counts the same
    recompute_batchnorm_stats(model, batches[::-1], _forward)
    for a, m in zip(first, layers):
        torch.testing.assert_close(m.running_mean, a, rtol=1e-5, atol=1e-6)
    # the first layer's mean is the plain mean of its per-call means (each view of each sample is one
    # call of the feature network)
    conv0 = model.feature.conv0[0]
    with torch.no_grad():
        calls = [conv0.conv(im[:, v]).mean(dim=(0, 2, 3)) for im, *_ in batches for v in range(im.shape[1])]
    torch.testing.assert_close(conv0.bn.running_mean, torch.stack(calls).mean(0), rtol=1e-4, atol=1e-5)
    assert all(torch.equal(model.state_dict()[n], w) for n, w in weights.items())  # weights untouched
    with pytest.raises(ValueError, match="no batches"):
        recompute_batchnorm_stats(model, [], _forward)
