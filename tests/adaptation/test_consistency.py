"""Cross-view consistency: zero where two views' depths agree, the relative disagreement where they do
not, a gradient that moves the reference depth towards agreement, and disagreements above the cap
left out."""
import numpy as np
import pytest
import torch

from dmvsnet.adaptation.consistency import DepthMemory, consistency_error, consistency_loss, pixel_projection
from plane_views import DEPTH, F, H, W, intrinsic, source_extrinsic, source_matrix

BASELINE = 2.0


def _cameras():
    return intrinsic(), torch.eye(4), source_extrinsic(BASELINE)


def _other_from_ref():
    return source_matrix(BASELINE)


def test_a_plane_lands_with_its_disparity_and_depth():
    x, y, z = pixel_projection(torch.full((1, H, W), DEPTH), _other_from_ref())
    assert torch.allclose(z, torch.full_like(z, DEPTH))
    assert torch.allclose(x[0, 5, 10], torch.tensor(10 - F * BASELINE / DEPTH))
    assert torch.allclose(y[0, 5], torch.tensor(5.0))


def test_error_is_the_relative_disagreement_and_its_gradient_moves_towards_agreement():
    other, known = torch.full((1, H, W), DEPTH), torch.ones(1, H, W, dtype=torch.bool)
    matrix = _other_from_ref()
    agree, counted = consistency_error(torch.full((1, H, W), DEPTH), other, known, matrix, cap=0.05)
    assert counted[0, :, 6:].all() and not counted[0, :, :4].any()  # (the first columns land outside)
    assert float(agree[counted].abs().max()) < 1e-6
    depth = torch.full((1, H, W), DEPTH * 1.02, requires_grad=True)
    error, counted = consistency_error(depth, other, known, matrix, cap=0.05)
    assert error[counted].mean().item() == pytest.approx(0.02, rel=1e-3)
    error[counted].mean().backward()
    assert (depth.grad[counted] > 0).all()  # descending the gradient brings the depth down to DEPTH
    far, counted = consistency_error(torch.full((1, H, W), DEPTH * 1.1), other, known, matrix, cap=0.05)
    assert not counted.any()  # (10 % off: an occlusion, or a view still far off; not pulled)
    unknown, counted = consistency_error(torch.full((1, H, W), DEPTH), other, torch.zeros_like(known), matrix,
                                         cap=0.05)
    assert not counted.any()


def test_memory_keeps_each_crop_where_it_was_predicted_and_the_loss_uses_what_it_holds():
    k, e_ref, e_other = _cameras()
    memory = DepthMemory()
    ref_depth = torch.full((1, H, W), DEPTH * 1.02)
    assert float(consistency_loss(ref_depth, [0, 1], k[None], e_ref[None], memory)) == 0.0  # nothing held
    memory.store(1, torch.full((16, 24), DEPTH), (8, 24), (H, W), k.numpy(), e_other.numpy())
    depth, held, _, _ = memory.get(1)
    assert held.sum() == 16 * 24 and held[8:24, 24:].all() and float(depth[8:24, 24:].mean()) == DEPTH
    loss = consistency_loss(ref_depth, [0, 1, 1], k[None], e_ref[None], memory)
    assert float(loss) == pytest.approx(0.02, rel=1e-3)
    np.testing.assert_array_equal(memory.get(0), None)
