import torch

from dmvsnet.model.dual_depth import (checkerboard_mask, checkerboard_select, dual_checkerboard_select,
                                      interval_confidence)
from dmvsnet.model.hypotheses import refinement_hypotheses


def test_checkerboard_select_eq7():
    lo = torch.zeros(3, 4)
    hi = torch.ones(3, 4)
    out = checkerboard_select(lo, hi)
    for y in range(3):
        for x in range(4):
            assert out[y, x] == (0 if x % 2 == y % 2 else 1)
    assert checkerboard_mask(2, 2).tolist() == [[True, False], [False, True]]


def test_dual_select_uses_branch_by_row():
    dual = torch.tensor([1.0, 2.0, 10.0, 20.0]).view(1, 4, 1, 1).expand(1, 4, 2, 2)
    out = dual_checkerboard_select(dual)[0]
    assert out.tolist() == [[1.0, 2.0], [20.0, 10.0]]


def test_confidence_decreases_with_spread():
    tight = torch.tensor([5.0, 5.01, 5.0, 5.01]).view(1, 4, 1, 1)
    wide = torch.tensor([4.0, 6.0, 4.0, 6.0]).view(1, 4, 1, 1)
    ct, cw = interval_confidence(tight, torch.tensor(0.1)), interval_confidence(wide, torch.tensor(0.1))
    assert 0 < cw.item() < ct.item() <= 1


def test_refinement_hypotheses_bracket_dual_depths():
    dual = torch.tensor([10.0, 12.0, 20.0, 21.0]).view(1, 4, 1, 1).expand(1, 4, 4, 2).contiguous()
    hyp = refinement_hypotheses(dual)[0]
    assert hyp[:, 0, 0].tolist() == [6.0, 8.0, 10.0, 12.0]     # row 0, even x: branch 1, lower rungs
    assert hyp[:, 0, 1].tolist() == [10.0, 12.0, 14.0, 16.0]   # row 0, odd x: upper rungs
    assert hyp[:, 1, 0].tolist() == [20.0, 21.0, 22.0, 23.0]   # row 1 (branch 2), even x: upper
    assert hyp[:, 2, 0].tolist() == [-4.0, 2.0, 8.0, 14.0]     # row 2: branch 1 widened to (8, 14), lower
    assert (hyp[1:] >= hyp[:-1]).all()                          # ascending in every pixel
