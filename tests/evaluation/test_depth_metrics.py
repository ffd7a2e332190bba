import numpy as np
import pytest
import torch

from dmvsnet.errors import DMVSNetError
from dmvsnet.evaluation.depth_metrics import cell_geometry, depth_stats, within


def checker(h, w, phase=1):
    y, x = np.mgrid[0:h, 0:w]
    return np.where(x % 2 == y % 2, phase, -phase).astype(float)


def test_checkerboard_is_all_saddle_either_phase():
    ok = np.ones((6, 7), bool)
    for phase in (1, -1):
        c = cell_geometry(checker(6, 7, phase) * 3.0, ok)
        assert (c.cells, c.saddle, c.one_sided) == (5 * 6, 30, 0)


def test_one_sided_and_stripes():
    ok = np.ones((5, 5), bool)
    c = cell_geometry(np.full((5, 5), 2.0), ok)
    assert (c.saddle, c.one_sided) == (0, 16)
    stripes = np.where(np.arange(5)[None, :] % 2 == 0, 1.0, -1.0) * np.ones((5, 1))
    c = cell_geometry(stripes, ok)  # alternating columns: neither pattern
    assert (c.cells, c.saddle, c.one_sided) == (16, 0, 0)


def test_mixed_map_invalid_cells_and_zeros():
    e = np.array([[1.0, -1.0, 1.0],
                  [-1.0, 1.0, 1.0],
                  [1.0, 1.0, 1.0]])
    ok = np.ones((3, 3), bool)
    c = cell_geometry(e, ok)
    assert (c.cells, c.saddle, c.one_sided) == (4, 1, 1)
    ok[0, 0] = False  # removes the saddle cell
    assert cell_geometry(e, ok).saddle == 0 and cell_geometry(e, ok).cells == 3
    z = e.copy()
    z[2, 2] = 0.0  # the one-sided cell has a zero: it becomes neither
    c = cell_geometry(z, np.ones((3, 3), bool))
    assert (c.cells, c.saddle, c.one_sided) == (4, 1, 0)


def test_depth_stats_numbers():
    gt = np.full((4, 4), 500.0)
    err = np.array([[1, -3, 5, -9]] * 4, float)
    valid = np.ones((4, 4), bool)
    valid[3] = False
    s = depth_stats(gt + err, gt, valid)
    assert s.pixels == 12 and s.mean_abs_error == pytest.approx(4.5)
    assert [s.share_under(t) for t in (2, 4, 8)] == [0.25, 0.5, 0.75]
    row = s.row()
    assert row["under_2"] == 0.25 and row["cells"] == 6
    merged = s.merge(s)
    assert merged.pixels == 24 and merged.mean_abs_error == pytest.approx(4.5)


def test_nan_never_averaged():
    gt = np.full((3, 3), 500.0)
    est = gt.copy()
    est[1, 1] = np.nan
    with pytest.raises(DMVSNetError, match="non-finite"):
        depth_stats(est, gt, np.ones((3, 3), bool))
    ok = np.ones((3, 3), bool)
    ok[1, 1] = False
    assert depth_stats(est, gt, ok).pixels == 8  # an invalid NaN pixel is simply not used
    with pytest.raises(DMVSNetError, match="size"):
        depth_stats(est[:2], gt, ok)


def test_within_is_strictly_below_the_threshold_for_arrays_and_tensors():
    errors = [1.0, 2.0, 3.0, float("nan")]
    assert within(np.array(errors), 2.0).tolist() == [True, False, False, False]
    assert within(torch.tensor(errors), 2.0).tolist() == [True, False, False, False]


def test_relative_shares_count_a_missing_estimate_as_a_miss():
    truth = np.full((4, 4), 500.0)
    est = truth * (1 + np.array([0.001, 0.01, 0.03, 0.0]))  # per column: 0.5 %, 2 %, neither, exact
    est[:2, 3] = np.nan  # two pixels without an estimate
    s = depth_stats(est, truth, np.ones((4, 4), bool), (0.005, 0.02), relative=True,
                    estimated=np.isfinite(est))
    assert (s.pixels, s.missing, s.missing_share) == (16, 2, 2 / 16)
    assert s.share_under(0.005) == 6 / 16 and s.share_under(0.02) == 10 / 16
    assert s.mean_abs_error == pytest.approx((4 * 0.5 + 4 * 5 + 4 * 15) / 14)
    assert (s.cells.cells, s.cells.one_sided, s.cells.saddle) == (7, 6, 0)  # no cell holds a missing pixel
    merged = s.merge(s)
    assert (merged.pixels, merged.missing, merged.relative) == (32, 4, True)
    assert merged.share_under(0.02) == s.share_under(0.02)
    with pytest.raises(ValueError):
        s.merge(depth_stats(truth, truth, np.ones((4, 4), bool), (0.005, 0.02)))  # absolute with relative
    with pytest.raises(DMVSNetError, match="non-finite"):
        depth_stats(est, truth, np.ones((4, 4), bool), (0.02,), relative=True)  # no estimate mask given
    with pytest.raises(DMVSNetError, match="positive true depth"):
        depth_stats(truth, truth * 0, np.ones((4, 4), bool), (0.02,), relative=True)
