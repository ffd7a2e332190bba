"""Depth hypotheses: the plane sweep, the checkerboard-shifted first stage, the cascade ranges and the
cascade dual-depth ladder (paper sec. 4.3)."""
import numpy as np
import pytest
import torch

from dmvsnet.model.dual_depth import checkerboard_mask
from dmvsnet.model.hypotheses import (cascade_hypotheses, depth_floor, initial_hypotheses, plane_sweep_depths,
                                      refinement_hypotheses)
from dmvsnet.model.variants import centred_cascade_hypotheses


def test_plane_sweep_is_uniform_in_depth_or_in_inverse_depth():
    d = plane_sweep_depths(425.0, 2.5, 192, inverse=False)
    assert d.shape == (192,) and d[0] == 425.0 and np.allclose(np.diff(d), 2.5)
    inv = plane_sweep_depths(425.0, 2.5, 192, inverse=True)
    assert inv[0] == np.float32(425.0) and inv[-1] < 425.0 + 192 * 2.5
    assert np.allclose(np.diff(1 / inv.astype(np.float64)), -(1 / 425.0 - 1 / 905.0) / 192, rtol=1e-4)


def test_first_stage_shifts_by_one_interval_with_the_checkerboard():
    planes = torch.from_numpy(plane_sweep_depths(100.0, 1.0, 97, inverse=False))[None]
    hyp, interval = initial_hypotheses(planes, 49, 4, 6, inverse=False)
    assert hyp.shape == (1, 49, 4, 6) and float(interval) == 2.0
    base = torch.linspace(100.0, 196.0, 49)
    cb = checkerboard_mask(4, 6)
    assert torch.allclose(hyp[0, :, cb], (base - 2.0)[:, None].expand(49, int(cb.sum())))
    assert torch.allclose(hyp[0, :, ~cb], (base + 2.0)[:, None].expand(49, int((~cb).sum())))


def test_cascade_ranges_around_the_previous_depth():
    prev = torch.full((1, 2, 2), 50.0)
    hyp, interval = cascade_hypotheses(prev, 8, torch.tensor(1.0), inverse=False, out_shape=(2, 2))
    cb = checkerboard_mask(2, 2)
    near, far = hyp[0, :, 0, 0], hyp[0, :, 0, 1]  # (0, 0) is x%2 == y%2: the near set
    assert cb[0, 0] and not cb[0, 1]
    assert torch.allclose(near, torch.linspace(50 - 5, 50 + 3, 8))
    assert torch.allclose(far, torch.linspace(50 - 3, 50 + 5, 8))
    assert float(interval) == pytest.approx(8 / 7, rel=1e-6)


def test_refinement_takes_four_rungs_of_the_dual_depth_ladder():
    lo, hi = 10.0, 12.0
    dual = torch.tensor([lo, hi, lo, hi]).view(1, 4, 1, 1).expand(1, 4, 4, 2).contiguous()
    hyp = refinement_hypotheses(dual)
    ladder = [lo - 4, lo - 2, lo, hi, hi + 2, hi + 4]
    # row 0 is branch 1; pixel (0, 0) has x%2 == y%2: the lower four rungs, (0, 1) the upper four
    assert torch.allclose(hyp[0, :, 0, 0], torch.tensor(ladder[:4]))
    assert torch.allclose(hyp[0, :, 0, 1], torch.tensor(ladder[2:]))
    wide = [3 * (2 * lo - hi) - 2 * (2 * hi - lo), 2 * (2 * lo - hi) - (2 * hi - lo)]
    assert torch.allclose(hyp[0, :2, 2, 0], torch.tensor(wide))  # row 2: branch 1 widened, 3x the gap


def test_the_depth_floor_keeps_diverged_depths_in_front_of_the_camera():
    # dual depths as far apart as a diverging run produced (112 and 1261 on planes from 112): the
    # widened ladder's lowest rung is 8 lo - 7 hi < 0, and an inverse sweep from below zero crosses 1/0
    planes = torch.from_numpy(plane_sweep_depths(112.0, 6.0, 192, inverse=True))[None]
    floor = depth_floor(planes)
    assert floor.shape == (1, 1, 1) and float(floor) == 56.0
    dual = torch.tensor([112.0, 1261.0, 112.0, 1261.0]).view(1, 4, 1, 1).expand(1, 4, 4, 2).contiguous()
    assert float(refinement_hypotheses(dual).min()) < 0
    hyp = refinement_hypotheses(dual, floor)
    assert float(hyp.min()) == 56.0 and torch.equal(hyp[hyp > 56.0], refinement_hypotheses(dual)[hyp > 56.0])
    prev = torch.tensor([[[1.0, 300.0], [500.0, 2.0]]])
    for sweep in (cascade_hypotheses, centred_cascade_hypotheses):
        bare, _ = sweep(prev, 8, torch.tensor(40.0), True, (2, 2))
        assert not torch.isfinite(bare).all() or float(bare.min()) < 0
        hyp, _ = sweep(prev, 8, torch.tensor(40.0), True, (2, 2), floor)
        assert torch.isfinite(hyp).all() and float(hyp.min()) >= 56.0 * (1 - 1e-6)  # 1 / (1 / x) rounds


def test_the_depth_floor_leaves_ordinary_hypotheses_alone():
    planes = torch.from_numpy(plane_sweep_depths(425.0, 2.5, 192, inverse=True))[None]
    prev = torch.full((1, 4, 4), 600.0) + torch.rand(1, 4, 4)
    for sweep in (cascade_hypotheses, centred_cascade_hypotheses):
        assert torch.equal(sweep(prev, 32, torch.tensor(5.0), True, (8, 8), depth_floor(planes))[0],
                           sweep(prev, 32, torch.tensor(5.0), True, (8, 8))[0])
    dual = torch.tensor([598.0, 603.0, 597.0, 604.0]).view(1, 4, 1, 1).expand(1, 4, 4, 4).contiguous()
    assert torch.equal(refinement_hypotheses(dual, depth_floor(planes)), refinement_hypotheses(dual))
