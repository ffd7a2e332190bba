"""The self-supervised interval term on a hand-made case: a textured plane seen from two cameras. The
photometric profile's minimum is the plane's depth, the plausible width grows where the texture
constrains the depth less, and the term is zero for an interval centred on the minimum with that width,
positive for a collapsed one, whose gradient opens it around the minimum."""
import pytest
import torch

from dmvsnet.adaptation.interval import (RELATIVE_STEP, photometric_interval_loss, photometric_profile,
                                         photometric_target)
from plane_views import DEPTH, F, H, W
from plane_views import source_matrix as _matrix
from plane_views import texture as _texture

BASELINE = 10.0  # 20 px of disparity at DEPTH: a 0.5 % depth step moves a pixel 0.1 px


def _target(start: float, baseline: float = BASELINE, tolerance: float = 0.01):
    images = torch.stack([_texture(), _texture(shift=baseline * F / DEPTH)], 1)
    depths, errors = photometric_profile(images, torch.full((1, H, W), start), [_matrix(baseline)], 0.85)
    return depths, errors, photometric_target(depths, errors, tolerance)


def _inner(t: torch.Tensor) -> torch.Tensor:
    return t[0, 4:-4, 24:-4]  # (the columns whose match the source sees, away from SSIM's border)


def test_the_profile_samples_around_the_current_depth_and_its_minimum_is_the_plane():
    depths, errors, (best, width, counted) = _target(DEPTH * 1.01)
    assert depths.shape == (1, 13, H, W) and torch.allclose(depths[0, 6], torch.full((H, W), DEPTH * 1.01))
    assert torch.allclose(depths[0, 7] / depths[0, 6], torch.tensor(1 + RELATIVE_STEP / 1.0))
    assert torch.isinf(errors[0, :, :, :2]).all()  # the first columns land outside the source
    assert bool(_inner(counted).all())
    assert float((_inner(best) / DEPTH - 1).abs().max()) < 0.001  # between samples 0.5 % apart
    assert 0.5 * RELATIVE_STEP * DEPTH < float(_inner(width).min())


def test_width_follows_how_well_the_depth_is_constrained():
    _, _, (_, wide, _) = _target(DEPTH, baseline=BASELINE / 2)  # half the parallax: flatter profile
    _, _, (_, narrow, _) = _target(DEPTH)
    _, _, (_, strict, _) = _target(DEPTH, tolerance=0.002)
    assert float(_inner(wide).median()) > float(_inner(narrow).median()) > float(_inner(strict).median())
    assert float(_inner(strict).min()) >= RELATIVE_STEP * DEPTH * 0.99  # at least one sample step


def test_a_minimum_outside_the_samples_is_not_counted():
    _, _, (_, _, counted) = _target(DEPTH * 1.1)  # the samples reach 3 % either side: 6.8-7.0 % too far
    assert not bool(_inner(counted).any())


def test_the_term_is_zero_when_centred_and_opens_a_collapsed_interval():
    _, _, (best, width, counted) = _target(DEPTH * 1.01)
    centred = torch.stack((best - width / 2, best + width / 2, best + width / 2, best - width / 2), 1)
    assert float(photometric_interval_loss(centred, best, width, counted)) == pytest.approx(0.0, abs=1e-8)
    tiny = 1e-4 * best  # (nearly collapsed: which depth is the lower end stays defined)
    collapsed = torch.stack((best - tiny, best + tiny, best + tiny, best - tiny), 1).requires_grad_(True)
    loss = photometric_interval_loss(collapsed, best, width, counted)
    # each end about half a width off, in steps of 0.5 % (4 steps for 4 %); smooth-L1 is |x| - 0.5 there
    half = (width / 2 - tiny) / (RELATIVE_STEP * best)
    assert float(loss.detach()) == pytest.approx(2 * 2 * float((half[counted] - 0.5).mean()), rel=1e-4)
    loss.backward()
    grad = collapsed.grad  # descending it lowers the lower end and raises the upper one
    assert bool((_inner(grad[:, 0]) > 0).all()) and bool((_inner(grad[:, 1]) < 0).all())
    assert bool((_inner(grad[:, 3]) > 0).all()) and bool((_inner(grad[:, 2]) < 0).all())
    assert float(grad[0, :, ~counted[0]].abs().max()) == 0.0
    single = torch.stack([best], 1)
    assert float(photometric_interval_loss(single, best, width, counted)) == 0.0  # a single-depth pass
