"""The photometric loss: zero for a perfect match, smallest at the true depth, occlusion-robust."""
import pytest
import torch

from dmvsnet.adaptation.photometric import (edge_aware_smoothness, photometric_error, photometric_loss,
                                            reprojection_error, resized_views, ssim_dissimilarity)
from plane_views import DEPTH, F, H, W
from plane_views import source_matrix as _matrix
from plane_views import texture as _texture


def test_ssim_dissimilarity_is_zero_for_equal_images_and_grows_with_noise():
    x = _texture()
    assert float(ssim_dissimilarity(x, x).abs().max()) < 1e-6
    noisy = (x + 0.2 * torch.randn_like(x)).clamp(0, 1)
    d = ssim_dissimilarity(x, noisy)
    assert float(d.mean()) > 0.05 and float(d.min()) >= 0 and float(d.max()) <= 1
    assert photometric_error(x, noisy, 0.0).shape == (1, 1, H, W)


def test_the_true_depth_has_the_smallest_reprojection_error():
    # the source camera 1 unit to the right sees the plane at DEPTH shifted by F / DEPTH = 2 px
    reference, source = _texture(), _texture(shift=F / DEPTH)
    images = torch.stack([reference, source], 1)
    errors = {}
    for depth in (DEPTH * 0.8, DEPTH, DEPTH * 1.25):
        error, seen = reprojection_error(images, torch.full((1, H, W), depth), [_matrix(1.0)], 0.85)
        errors[depth] = float(error[seen].mean())
    assert errors[DEPTH] < 1e-3 < min(errors[DEPTH * 0.8], errors[DEPTH * 1.25])


def test_each_pixel_keeps_its_best_source():
    reference = _texture()
    good, garbage = _texture(shift=F / DEPTH), torch.rand(1, 3, H, W)
    error, seen = reprojection_error(torch.stack([reference, garbage, good], 1),
                                     torch.full((1, H, W), DEPTH), [_matrix(1.0), _matrix(1.0)], 0.85)
    # (beside the first seen columns SSIM's window still reads the border)
    assert float(error[0, :, 4:].max()) < 1e-3
    assert not bool(seen[0, :, :2].any())  # the first columns project outside both sources


def test_gradient_descent_on_the_depth_moves_it_to_the_truth():
    reference, source = _texture(), _texture(shift=F / DEPTH)
    images = torch.stack([reference, source], 1)
    depth = torch.full((1, H, W), DEPTH * 1.1, requires_grad=True)
    optimizer = torch.optim.Adam([depth], lr=0.05)
    for _ in range(150):
        loss = photometric_loss([depth], images, [[_matrix(1.0)]], [1.0], 0.85)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    inner = depth.detach()[0, 4:-4, 8:-4]
    assert float((inner - DEPTH).abs().median()) < 0.02 * DEPTH


def test_stages_are_judged_at_their_own_size_and_weights_must_match():
    images = torch.stack([_texture(), _texture(shift=F / DEPTH)], 1)
    coarse = torch.full((1, H // 2, W // 2), DEPTH)
    assert resized_views(images, H // 2, W // 2).shape == (1, 2, 3, H // 2, W // 2)
    loss = photometric_loss([coarse, torch.full((1, H, W), DEPTH)], images,
                            [[_matrix(1.0, 2)], [_matrix(1.0)]], [1.0, 1.0], 0.85)
    assert float(loss) < 0.05
    wrong = photometric_loss([coarse * 1.3, torch.full((1, H, W), DEPTH)], images,
                             [[_matrix(1.0, 2)], [_matrix(1.0)]], [1.0, 0.0], 0.85)
    assert float(wrong) > float(loss)
    with pytest.raises(ValueError, match="2 stage weights for 1 stages"):
        photometric_loss([coarse], images, [[_matrix(1.0, 2)]], [1.0, 1.0], 0.85)


def test_smoothness_is_scale_free_and_forgives_jumps_at_image_edges():
    flat = torch.full((1, H, W), 5.0)
    step = flat.clone()
    step[:, :, W // 2:] = 10.0  # a depth edge ...
    plain = torch.full((1, 3, H, W), 0.5)
    edged = plain.clone()
    edged[..., W // 2:] = 1.0  # ... where the image has one too
    assert float(edge_aware_smoothness(flat, plain)) == 0.0
    assert float(edge_aware_smoothness(step, edged)) < float(edge_aware_smoothness(step, plain))
    assert float(edge_aware_smoothness(step * 7, plain)) == pytest.approx(
        float(edge_aware_smoothness(step, plain)), rel=1e-5)
    noisy = DEPTH + torch.rand((1, H, W), generator=torch.Generator().manual_seed(0))
    images = torch.stack([_texture(), _texture(shift=F / DEPTH)], 1)
    args = ([noisy], images, [[_matrix(1.0)]], [2.0], 0.85)
    added = float(photometric_loss(*args, smooth_weight=0.1)) - float(photometric_loss(*args))
    assert added == pytest.approx(2.0 * 0.1 * float(edge_aware_smoothness(noisy, images[:, 0])), rel=1e-4)
    assert added > 0
