"""The folded convolutions of the fast path: ReLU fused into oneDNN's convolution, same values."""
import pytest
import torch
import torch.nn as nn
import torch.nn.functional as F

import dmvsnet.model.inference_rewrite as rewrite
from dmvsnet.model.inference_rewrite import FusedConv

pytestmark = pytest.mark.skipif(rewrite._CONV_RELU is None, reason="this PyTorch build has no oneDNN")


def _layer(dims: int, stride: int, groups: int, in_ch: int = 8, out_ch: int = 16):
    conv = (nn.Conv3d if dims == 3 else nn.Conv2d)(in_ch, out_ch, 3, stride, 1, groups=groups)
    gen = torch.Generator().manual_seed(dims * 10 + stride + groups)
    weight = torch.randn(conv.weight.shape, generator=gen)
    bias = torch.randn(out_ch, generator=gen)
    return FusedConv(conv, weight, bias, groups, relu=True), weight, bias


@pytest.mark.parametrize("dims,stride,groups,dtype,layout", [
    (3, 1, 2, torch.float32, "channels_last"), (3, 2, 2, torch.float32, "channels_last"),
    (3, 1, 1, torch.float32, "channels_last"), (2, 1, 1, torch.float32, "channels_last"),
    (2, 2, 1, torch.float32, "channels_last"), (2, 1, 1, torch.float32, "contiguous"),
    (3, 2, 2, torch.bfloat16, "channels_last")])
def test_fused_relu_equals_convolution_then_relu(dims, stride, groups, dtype, layout, monkeypatch):
    """Both layouts the network feeds (the pyramid's first layer reads the image as it comes)."""
    if dtype == torch.bfloat16 and not rewrite._BF16_FUSABLE:
        pytest.skip("this CPU has no bfloat16 convolutions in oneDNN")
    layer, weight, bias = _layer(dims, stride, groups)
    layer = layer.to(dtype)
    fmt = torch.contiguous_format if layout == "contiguous" else \
        torch.channels_last_3d if dims == 3 else torch.channels_last
    shape = (1, 8, 6, 10, 12) if dims == 3 else (2, 8, 10, 12)
    x = torch.randn(shape, generator=torch.Generator().manual_seed(1)).to(dtype).contiguous(memory_format=fmt)
    calls = []
    op = rewrite._CONV_RELU
    monkeypatch.setattr(rewrite, "_CONV_RELU", lambda *a: calls.append(1) or op(*a))
    with torch.no_grad():
        got = layer(x)
        conv = F.conv3d if dims == 3 else F.conv2d
        want = F.relu(conv(x, weight.to(dtype), bias.to(dtype), stride, 1, 1, groups))
    assert calls, "the fused convolution was not used"
    assert got.shape == want.shape and (got == 0).any() and (got > 0).any()
    if dtype == torch.bfloat16:
        tol = dict(rtol=2e-2, atol=2e-2)
    elif dims == 3 and groups == 1:  # PyTorch sends so small an ungrouped 3-D layer to its reference
        tol = dict(rtol=1e-5, atol=1e-4)  # kernel, which sums in another order
    else:  # the plain convolution runs on oneDNN too (equal here; a tolerance for other CPUs' kernels)
        tol = dict(rtol=1e-6, atol=1e-5)
    torch.testing.assert_close(got, want, **tol)


def test_with_gradients_the_layer_runs_unfused(monkeypatch):
    """Training-mode calls (gradients on) never reach the inference-only fused op."""
    layer, weight, bias = _layer(3, 1, 2)
    monkeypatch.setattr(rewrite, "_CONV_RELU", lambda *a: pytest.fail("fused op called with gradients on"))
    x = torch.randn(1, 8, 4, 6, 6, requires_grad=True)
    y = layer(x)
    y.sum().backward()
    assert x.grad is not None and (y >= 0).all()
