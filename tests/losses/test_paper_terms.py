"""The paper's losses on hand-made tensors with known values."""
import pytest
import torch
import torch.nn.functional as F

from dmvsnet.losses import (LossOptions, checkerboard_maps, coverage_loss, dmvsnet_loss, estimation_loss,
                            half_pixel_average, interval_loss, pass_loss, regression_loss, subpixel_loss)
from dmvsnet.model.network import StageOutput


def smooth_l1(x: float) -> float:
    x = abs(x)
    return 0.5 * x * x if x < 1 else x - 0.5


def test_regression_loss_is_masked_weighted_mean():
    est = torch.tensor([1.0, 3.0, 0.5])
    gt = torch.zeros(3)
    mask = torch.tensor([True, False, True])
    expected = 2.0 * (smooth_l1(1.0) + smooth_l1(0.5)) / 2
    assert regression_loss(est, gt, mask, 2.0).item() == pytest.approx(expected)


def test_regression_loss_of_empty_mask_is_zero_with_gradient():
    est = torch.tensor([5.0, 7.0], requires_grad=True)
    loss = regression_loss(est, torch.zeros(2), torch.zeros(2, dtype=torch.bool), 1.0)
    loss.backward()
    assert loss.item() == 0.0 and torch.equal(est.grad, torch.zeros(2))


def test_estimation_loss_sums_every_depth_channel():
    gt = torch.full((1, 2, 2), 500.0)
    offsets = torch.tensor([0.5, -0.5, 2.0, 0.0]).view(1, 4, 1, 1)
    depths = gt.unsqueeze(1) + offsets
    valid = torch.ones(1, 2, 2, dtype=torch.bool)
    per_depth = [smooth_l1(o) for o in (0.5, -0.5, 2.0, 0.0)]
    assert estimation_loss(depths, gt, valid, 0.5).item() == pytest.approx(0.5 * sum(per_depth))
    # the release's form: 2 x masked mean over each branch's two depths
    gt2, valid2 = gt.unsqueeze(1).expand(1, 2, 2, 2), valid.unsqueeze(1).expand(1, 2, 2, 2)
    two_means = 2 * regression_loss(depths[:, :2], gt2, valid2, 0.5) \
        + 2 * regression_loss(depths[:, 2:], gt2, valid2, 0.5)
    assert estimation_loss(depths, gt, valid, 0.5).item() == pytest.approx(two_means.item())


@pytest.mark.parametrize("a, b, expected", [
    (0.0, 2.0, 0.0),          # interval 2 = larger deviation 2: zero
    (-1.0, 1.0, smooth_l1(1.0)),  # straddling symmetric: interval 2, deviation 1
    (1.0, 3.0, smooth_l1(1.0)),   # both beyond: interval 2, deviation 3
    (4.0, 4.0, smooth_l1(4.0)),   # collapsed pair 4 away: interval 0, deviation 4
])
def test_interval_loss_eq6(a, b, expected):
    gt = torch.full((1, 1, 3), 700.0)
    pair = torch.stack([gt + a, gt + b], 1)
    valid = torch.ones(1, 1, 3, dtype=torch.bool)
    assert interval_loss(pair, gt, valid, 1.0).item() == pytest.approx(expected, abs=1e-6)


def test_interval_loss_target_is_not_detached():
    gt = torch.zeros(1, 1, 1)
    pair = torch.tensor([[[[1.0]], [[3.0]]]], requires_grad=True)
    interval_loss(pair, gt, torch.ones(1, 1, 1, dtype=torch.bool), 1.0).backward()
    # d/db of smooth_l1(|a-b| - max(|a|,|b|)) = smooth_l1'(2 - 3) * (1 - 1) = 0; d/da = -1 * (-1) = 1
    assert pair.grad.flatten().tolist() == pytest.approx([1.0, 0.0])


@pytest.mark.parametrize("a, b", [(1.0, 3.0), (-2.0, -0.5), (-1.0, 3.0), (2.0, 2.5)])
def test_released_interval_loss_only_pulls_the_nearer_depth(a, b):
    """As released, L_int equals smooth-L1 of the nearer depth's distance to the truth, wherever it is."""
    gt = torch.zeros(1, 1, 1)
    pair = torch.tensor([[[[a]], [[b]]]])
    nearer = min(abs(a), abs(b))
    assert interval_loss(pair, gt, torch.ones(1, 1, 1, dtype=torch.bool), 1.0).item() == \
        pytest.approx(smooth_l1(nearer), abs=1e-6)


def test_detached_interval_target_widens_a_missing_interval_and_narrows_a_covering_one():
    gt = torch.zeros(1, 1, 1)
    valid = torch.ones(1, 1, 1, dtype=torch.bool)
    missing = torch.tensor([[[[1.0]], [[3.0]]]], requires_grad=True)  # both beyond the truth
    interval_loss(missing, gt, valid, 1.0, "detached").backward()
    # a gradient step moves a down (towards and past the truth) and b up: the interval widens
    assert missing.grad.flatten().tolist() == pytest.approx([1.0, -1.0])
    covering = torch.tensor([[[[-1.0]], [[4.0]]]], requires_grad=True)  # interval 5, larger deviation 4
    interval_loss(covering, gt, valid, 1.0, "detached").backward()
    assert covering.grad.flatten().tolist() == pytest.approx([-1.0, 1.0])  # a step narrows it
    with pytest.raises(ValueError, match="target must be one of"):
        interval_loss(missing, gt, valid, 1.0, "halfway")


def test_half_pixel_average_equals_grid_sample_and_hand_average():
    torch.manual_seed(0)
    x = torch.rand(2, 5, 7) * 100
    h, w = x.shape[1:]
    ys, xs = torch.meshgrid(torch.arange(h - 1) + 0.5, torch.arange(w - 1) + 0.5, indexing="ij")
    grid = torch.stack((xs / ((w - 1) / 2) - 1, ys / ((h - 1) / 2) - 1), -1).expand(2, h - 1, w - 1, 2)
    sampled = F.grid_sample(x.unsqueeze(1), grid, mode="bilinear", align_corners=True)[:, 0]
    assert torch.allclose(half_pixel_average(x), sampled, atol=1e-4)
    assert half_pixel_average(torch.tensor([[[1.0, 2.0], [3.0, 4.0]]])).item() == 2.5


def test_subpixel_loss_counts_cells_with_four_valid_pixels():
    depth = torch.tensor([[[1.0, 2.0, 9.0], [3.0, 4.0, 9.0]]])
    gt = torch.zeros(1, 2, 3)
    valid = torch.ones(1, 2, 3, dtype=torch.bool)
    both = (smooth_l1(2.5) + smooth_l1(6.0)) / 2
    assert subpixel_loss(depth, gt, valid, 1.0).item() == pytest.approx(both)
    valid[0, 0, 2] = False  # the second cell loses a pixel: only the first counts
    assert subpixel_loss(depth, gt, valid, 2.0).item() == pytest.approx(2 * smooth_l1(2.5))


def test_checkerboard_maps_alternate_min_and_max():
    lo = torch.full((1, 2, 2), 1.0)
    pair = torch.stack([lo + 2, lo], 1)  # channel order must not matter
    first, second = checkerboard_maps(pair)
    assert first[0].tolist() == [[1.0, 3.0], [3.0, 1.0]]
    assert second[0].tolist() == [[3.0, 1.0], [1.0, 3.0]]


def test_pass_loss_terms_and_geometry_switch():
    gt = torch.full((1, 2, 2), 600.0)
    valid = torch.ones(1, 2, 2, dtype=torch.bool)
    # branch 1 straddles by +-1, branch 2 both +2
    depths = torch.stack([gt - 1, gt + 1, gt + 2, gt + 2], 1)
    full = pass_loss(depths, gt, valid, 1.0)
    assert full.est.item() == pytest.approx(2 * smooth_l1(1) + 2 * smooth_l1(2))
    assert full.int.item() == pytest.approx(smooth_l1(1.0) + smooth_l1(2.0))
    # branch 1's checkerboard maps average to gt at every half pixel; branch 2's are gt + 2
    assert full.sub.item() == pytest.approx(2 * smooth_l1(0.0) + 2 * smooth_l1(2.0))
    plain = pass_loss(depths, gt, valid, 1.0, LossOptions(geometry=False))
    assert plain.int.item() == 0 and plain.sub.item() == 0 and plain.est.item() == full.est.item()
    single = pass_loss(depths[:, :1], gt, valid, 1.0)
    assert single.est.item() == pytest.approx(smooth_l1(1)) and single.int.item() == 0


def _stage(gt: torch.Tensor, offset: float, refined: bool) -> StageOutput:
    dual = gt.unsqueeze(1) + torch.tensor([offset, -offset, offset, -offset]).view(1, 4, 1, 1)
    return StageOutput(dual, dual.clone() if refined else None, gt, gt, torch.tensor(1.0))


def test_dmvsnet_loss_applies_stage_weights_on_both_passes_and_masks():
    sizes = [(2, 4), (4, 8), (8, 16)]
    gts = [torch.full((1, h, w), 650.0) for h, w in sizes]
    masks = [torch.ones(1, h, w) for h, w in sizes]
    one_pass = pass_loss(_stage(gts[0], 1.5, False).dual, gts[0], masks[0] > 0.5, 1.0).total.item()
    both = dmvsnet_loss([_stage(g, 1.5, True) for g in gts], gts, masks)
    assert both.total.item() == pytest.approx(2 * (0.5 + 1 + 2) * one_pass, rel=1e-6)
    first_only = dmvsnet_loss([_stage(g, 1.5, False) for g in gts], gts, masks)
    assert first_only.total.item() == pytest.approx((0.5 + 1 + 2) * one_pass, rel=1e-6)
    # errors where the mask is 0 do not count
    bad = [_stage(g, 1.5, True) for g in gts]
    for s, m in zip(bad, masks):
        s.dual[..., 0] += 1000.0
        s.dual_refined[..., 0] += 1000.0
        m[..., 0] = 0.0
        m[..., 1] = 0.4  # <= 0.5 is invalid too
    masked = dmvsnet_loss(bad, gts, masks)
    assert torch.isfinite(masked.total) and masked.est.item() == pytest.approx(both.est.item(), rel=1e-5)


def test_dmvsnet_loss_rejects_mismatched_ground_truth():
    gts = [torch.zeros(1, 2, 4), torch.zeros(1, 4, 8), torch.zeros(1, 8, 16)]
    stages = [_stage(g, 1.0, True) for g in gts]
    with pytest.raises(ValueError, match="does not match"):
        dmvsnet_loss(stages, [gts[0], gts[0], gts[2]], [torch.ones_like(g) for g in gts])


def test_coverage_loss_is_zero_inside_and_pushes_the_missed_end_outward():
    gt = torch.full((1, 1, 2), 10.0)
    valid = torch.ones(1, 1, 2, dtype=torch.bool)
    pair = torch.tensor([[[[9.0, 12.0]], [[11.0, 14.0]]]], requires_grad=True)  # (1, 2, 1, 2)
    loss = coverage_loss(pair, gt, valid, 1.0)
    # pixel 0: [9, 11] holds 10; pixel 1: [12, 14] misses it by 2 (smooth-L1: 1.5); mean over 2 pixels
    assert float(loss.detach()) == pytest.approx(0.75)
    loss.backward()
    g = pair.grad[0, :, 0]
    assert torch.equal(g[:, 0], torch.zeros(2))
    assert float(g[0, 1]) > 0 and float(g[1, 1]) == 0  # only the missed end (12, the lower) moves, down


def test_pass_loss_adds_weighted_coverage_only_when_asked():
    torch.manual_seed(0)
    depths = torch.rand(1, 4, 6, 6) * 4 + 8
    gt = torch.rand(1, 6, 6) * 4 + 8
    valid = torch.ones(1, 6, 6, dtype=torch.bool)
    base = pass_loss(depths, gt, valid, 2.0)
    assert float(base.cover) == 0
    with_cov = pass_loss(depths, gt, valid, 2.0, LossOptions(coverage_weight=3.0))
    expected = sum(coverage_loss(p, gt, valid, 6.0) for p in depths.split(2, dim=1))
    assert float(with_cov.cover) == pytest.approx(float(expected)) and float(expected) > 0
    assert float(with_cov.total) == pytest.approx(float(base.total + expected))


def _fitted_coverage(coverage_weight: float, target: str = "released") -> float:
    """Share of pixels whose truth lies in one branch's interval after fitting its two depths (constant
    offsets, as a network that cannot see the error would place them) to unpredictable errors."""
    g = torch.Generator().manual_seed(0)
    offsets = torch.tensor([-1.0, 1.0], requires_grad=True)
    opt = torch.optim.Adam([offsets], lr=0.5)
    valid = torch.ones(4, 16, 16, dtype=torch.bool)
    for _ in range(300):
        truth = torch.randn(4, 16, 16, generator=g) * 20
        loss = pass_loss(offsets.view(1, 2, 1, 1).expand(4, 2, 16, 16), truth, valid, 1.0,
                         LossOptions(interval_target=target, coverage_weight=coverage_weight)).total
        opt.zero_grad()
        loss.backward()
        opt.step()
    lo, hi = float(offsets.detach().min()), float(offsets.detach().max())
    truth = torch.randn(64, 16, 16, generator=g) * 20
    return float(((truth >= lo) & (truth <= hi)).float().mean())


def test_the_papers_losses_cover_a_fixed_share_and_coverage_weight_widens_it():
    released, detached = _fitted_coverage(0.0), _fitted_coverage(0.0, "detached")
    weighted = _fitted_coverage(4.0)
    assert 0.15 < released < 0.35
    assert released < detached < 0.45
    assert weighted > 0.55
