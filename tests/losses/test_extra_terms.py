"""The terms outside the paper (L_interp, the quantile interval) and the options that switch them on,
on hand-made maps whose values are known."""
import pytest
import torch
import torch.nn.functional as F

from dmvsnet.errors import DMVSNetError
from dmvsnet.losses import (LossOptions, bilinear_in_cells, interpolation_loss, pass_loss, pinball,
                            quantile_interval_loss, selected_depth)
from dmvsnet.model.dual_depth import dual_checkerboard_select


def _grid_sample_at(x: torch.Tensor, u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """x (B, H, W) sampled with grid_sample at (j + u, i + v) of each cell (i, j)."""
    b, h, w = x.shape
    ys, xs = torch.meshgrid(torch.arange(h - 1.0), torch.arange(w - 1.0), indexing="ij")
    px, py = xs + u, ys + v
    grid = torch.stack((px / ((w - 1) / 2) - 1, py / ((h - 1) / 2) - 1), -1)
    return F.grid_sample(x.unsqueeze(1).double(), grid.double(), mode="bilinear", align_corners=True)[:, 0]


def test_bilinear_in_cells_equals_grid_sample_and_its_corners():
    torch.manual_seed(1)
    x = torch.rand(2, 5, 6) * 50
    u, v = torch.rand(2, 2, 4, 5)
    assert torch.allclose(bilinear_in_cells(x, u, v).double(), _grid_sample_at(x, u, v), atol=1e-4)
    zeros, ones = torch.zeros(2, 4, 5), torch.ones(2, 4, 5)
    assert torch.equal(bilinear_in_cells(x, zeros, zeros), x[:, :-1, :-1])
    assert torch.equal(bilinear_in_cells(x, ones, ones), x[:, 1:, 1:])


def _checkerboard(h: int, w: int, amplitude: float) -> torch.Tensor:
    ys, xs = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
    return torch.where((xs + ys) % 2 == 0, amplitude, -amplitude).float().unsqueeze(0)


def test_interpolation_loss_is_four_times_lower_on_saddle_cells_than_one_sided_ones():
    # errors of +-4 alternating like a checkerboard (saddle cells) against +4 everywhere (one-sided):
    # the interpolated error is 4 (1 - 2u)(1 - 2v), whose mean magnitude is a quarter (Appendix A)
    gt = torch.full((1, 64, 64), 500.0)
    valid = torch.ones(1, 64, 64, dtype=torch.bool)
    saddle = interpolation_loss(gt + _checkerboard(64, 64, 4.0), gt, valid, 1.0,
                                torch.Generator().manual_seed(0))
    one_sided = interpolation_loss(gt + 4.0, gt, valid, 1.0, torch.Generator().manual_seed(0))
    assert one_sided.item() == pytest.approx(3.5)  # smooth-L1 of 4
    # E[smooth_l1(4 t)], t = (1 - 2u)(1 - 2v): numerically about 0.63; the paper's 4x is of |error|
    assert 0.5 < saddle.item() < 0.8
    assert saddle.item() < one_sided.item() / 4


def test_interpolation_loss_value_and_gradient_at_known_positions():
    depth = torch.tensor([[[10.0, 12.0], [14.0, 16.0]]], requires_grad=True)
    gt = torch.zeros(1, 2, 2)
    valid = torch.ones(1, 2, 2, dtype=torch.bool)
    loss = interpolation_loss(depth, gt, valid, 2.0, torch.Generator().manual_seed(3))
    u, v = torch.rand(2, 1, 1, 1, generator=torch.Generator().manual_seed(3))
    sample = bilinear_in_cells(depth.detach(), u, v)
    assert loss.item() == pytest.approx(2.0 * (sample.item() - 0.5))  # linear zone of smooth-L1
    loss.backward()
    weights = torch.tensor([[(1 - u) * (1 - v), u * (1 - v)], [(1 - u) * v, u * v]]).view(1, 2, 2)
    assert torch.allclose(depth.grad, 2.0 * weights)


def test_interpolation_loss_counts_only_cells_with_four_valid_pixels():
    depth = torch.full((1, 3, 3), 5.0)
    depth[0, 2, 2] = 1000.0  # only in the bottom-right cell, whose pixel is invalid
    valid = torch.ones(1, 3, 3, dtype=torch.bool)
    valid[0, 2, 2] = False
    loss = interpolation_loss(depth, torch.zeros(1, 3, 3), valid, 1.0, torch.Generator().manual_seed(0))
    assert loss.item() == pytest.approx(4.5)
    none = interpolation_loss(depth, torch.zeros(1, 3, 3), torch.zeros(1, 3, 3, dtype=torch.bool), 1.0)
    assert none.item() == 0.0


def test_selected_depth_is_what_the_network_outputs():
    torch.manual_seed(0)
    dual = torch.rand(1, 4, 4, 6) * 10
    assert torch.equal(selected_depth(dual), dual_checkerboard_select(dual))
    assert torch.equal(selected_depth(dual[:, :1]), dual[:, 0])
    pair = selected_depth(dual[:, :2])
    assert pair[0, 0, 0] == dual[0, :2, 0, 0].min() and pair[0, 0, 1] == dual[0, :2, 0, 1].max()
    with pytest.raises(ValueError, match="depth channels"):
        selected_depth(dual[:, :3])


def test_pass_loss_adds_interpolation_only_when_asked_for_every_variant():
    torch.manual_seed(0)
    depths = torch.rand(1, 4, 6, 6) * 4 + 8
    gt = torch.rand(1, 6, 6) * 4 + 8
    valid = torch.ones(1, 6, 6, dtype=torch.bool)
    assert pass_loss(depths, gt, valid, 2.0).interp.item() == 0
    torch.manual_seed(5)
    with_interp = pass_loss(depths, gt, valid, 2.0, LossOptions(interp_weight=3.0))
    torch.manual_seed(5)
    expected = interpolation_loss(dual_checkerboard_select(depths), gt, valid, 6.0)
    assert with_interp.interp.item() == pytest.approx(expected.item()) and expected.item() > 0
    single = pass_loss(depths[:, :1], gt, valid, 1.0, LossOptions(interp_weight=1.0))
    assert single.interp.item() > 0 and single.int.item() == 0


def test_pinball_and_quantile_interval_settle_at_the_quantiles():
    r = torch.tensor([-2.0, 3.0])
    assert pinball(r, 0.25).tolist() == pytest.approx([1.5, 0.75])
    g = torch.Generator().manual_seed(0)
    pair = torch.tensor([-0.1, 0.1]).view(1, 2, 1, 1).repeat(1, 1, 1, 1).requires_grad_(True)
    opt = torch.optim.Adam([pair], lr=0.05)
    valid = torch.ones(16, 32, 32, dtype=torch.bool)
    for _ in range(400):
        truth = torch.randn(16, 32, 32, generator=g)
        loss = quantile_interval_loss(pair.expand(16, 2, 32, 32), truth, valid, 1.0, 0.1)
        opt.zero_grad()
        loss.backward()
        opt.step()
    lo, hi = sorted(pair.detach().flatten().tolist())
    assert lo == pytest.approx(-1.2816, abs=0.1) and hi == pytest.approx(1.2816, abs=0.1)  # N(0,1) 10 %, 90 %
    with pytest.raises(ValueError, match="tau"):
        quantile_interval_loss(pair, torch.zeros(1, 1, 1), torch.ones(1, 1, 1, dtype=torch.bool), 1.0, 0.5)


def test_loss_options_check_themselves():
    assert LossOptions().interp_weight == 0 and LossOptions().interval_target == "released"
    with pytest.raises(DMVSNetError, match="interval_target"):
        LossOptions(interval_target="halfway")
    with pytest.raises(DMVSNetError, match="interval_quantile must"):
        LossOptions(interval_target="quantile", interval_quantile=0.5)
    with pytest.raises(DMVSNetError, match="interp_weight"):
        LossOptions(interp_weight=-1.0)
    q = LossOptions(interval_target="quantile", interval_quantile=0.2)
    depths = torch.zeros(1, 4, 2, 2)
    gt = torch.ones(1, 2, 2)
    valid = torch.ones(1, 2, 2, dtype=torch.bool)
    # all four depths 1 below the truth: each branch's pinball is 0.2 + 0.8
    assert pass_loss(depths, gt, valid, 1.0, q).int.item() == pytest.approx(2 * (0.2 + 0.8))
