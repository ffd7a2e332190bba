"""Training's logged depth metrics: the released names, computed from the evaluation's one convention."""
import numpy as np
import pytest
import torch

from dmvsnet.evaluation.depth_metrics import depth_stats
from dmvsnet.training.metrics import MetricSum, depth_metric_sums


def test_logged_error_shares_are_one_minus_the_share_within():
    gt = torch.full((2, 4, 4), 500.0)
    depth = gt + torch.tensor([1.0, -3.0, 5.0, -9.0])  # per column
    valid = torch.ones(2, 4, 4, dtype=torch.bool)
    valid[1] = False  # an image without valid pixels counts 0, as the release counts it
    sums = depth_metric_sums(depth, gt, valid)
    stats = depth_stats(depth[0].numpy(), gt[0].numpy(), valid[0].numpy())
    assert float(sums["images"]) == 2 and float(sums["abs_depth_error"]) == pytest.approx(4.5)
    for t in (2, 4, 8):
        assert float(sums[f"thres{t}mm_error"]) == 1 - stats.share_under(t)
    means = MetricSum()
    means.add(sums)
    assert means.means()["thres2mm_error"] == 0.75 / 2


def test_an_error_on_the_threshold_is_not_within_it():
    gt = torch.full((1, 2, 2), 500.0)
    sums = depth_metric_sums(gt + 2.0, gt, torch.ones(1, 2, 2, dtype=torch.bool))
    assert float(sums["thres2mm_error"]) == 1.0 and float(sums["thres4mm_error"]) == 0.0
    stats = depth_stats(np.full((2, 2), 502.0), np.full((2, 2), 500.0), np.ones((2, 2), bool))
    assert stats.share_under(2.0) == 0.0 and stats.share_under(4.0) == 1.0  # the same convention
