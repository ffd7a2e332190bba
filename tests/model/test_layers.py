"""The CPU 3-D convolution path (a 2-group convolution of the repeated input) equals PyTorch's own."""
import pytest
import torch
import torch.nn as nn

from dmvsnet.model.layers import conv3d


@pytest.mark.parametrize("transposed", [False, True])
@pytest.mark.parametrize("cin,cout,stride",
                         [(2, 8, 1), (8, 16, 2), (16, 8, 1), (8, 2, 1), (8, 1, 1), (4, 3, 2)])
def test_matches_plain_convolution_and_gradients(transposed, cin, cout, stride):
    torch.manual_seed(cin * cout + stride)
    if transposed:
        conv = nn.ConvTranspose3d(cin, cout, 3, stride=stride, padding=1, output_padding=stride - 1,
                                  bias=False)
    else:
        conv = nn.Conv3d(cin, cout, 3, stride=stride, padding=1, bias=False)
    x = torch.randn(1, cin, 8, 12, 16).contiguous(memory_format=torch.channels_last_3d).requires_grad_()
    want = conv(x)
    got = conv3d(conv, x)
    assert got.shape == want.shape
    assert (got - want).abs().max() <= 1e-5 * want.abs().max()
    g = torch.randn_like(want)
    gx_want, gw_want = torch.autograd.grad(want, (x, conv.weight), g)
    gx_got, gw_got = torch.autograd.grad(got, (x, conv.weight), g)
    assert (gx_got - gx_want).abs().max() <= 1e-5 * gx_want.abs().max()
    assert (gw_got - gw_want).abs().max() <= 1e-5 * gw_want.abs().max()


def test_batches_above_one_use_the_module_itself():
    conv = nn.Conv3d(4, 8, 3, padding=1)
    x = torch.randn(2, 4, 4, 6, 6)
    assert torch.equal(conv3d(conv, x), conv(x))


@pytest.mark.parametrize("depth", [1, 2, 3, 4])
def test_bf16_autocast_weight_gradient_is_repeatable_and_close_to_float32(depth):
    # PyTorch's CPU bf16 conv3d backward with an input of depth 2 returns a different, often inf or NaN,
    # weight gradient on each call; the wrapper must not
    torch.manual_seed(depth)
    conv = nn.Conv3d(32, 32, 3, padding=1, bias=False)
    x = torch.randn(1, 32, depth, 4, 8)
    g = torch.randn(1, 32, depth, 4, 8)
    want = torch.autograd.grad(conv(x), conv.weight, g)[0]
    grads = []
    for _ in range(4):
        with torch.autocast("cpu", dtype=torch.bfloat16):
            y = conv3d(conv, x)
        grads.append(torch.autograd.grad(y, conv.weight, g)[0].float())
    for got in grads:
        assert torch.isfinite(got).all()
        assert (got - want).abs().max() <= 0.02 * want.abs().max()
