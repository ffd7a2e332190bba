"""The adaptation loop on a real scene (the parity fixture's scan1, shrunk): it lowers the photometric
loss, leaves BatchNorm's statistics alone and visits every view."""
import copy

import pytest
import torch

from dmvsnet.adaptation import AdaptOptions, adapt_to_views
from dmvsnet.adaptation.loop import sample_loss, step_order
from dmvsnet.errors import DMVSNetError
from dmvsnet.model.inference_rewrite import prepare_for_inference


def _mean_loss(model, samples, options):
    with torch.no_grad():
        return sum(float(sample_loss(model, s, options, torch.device("cpu"))) for s in samples) / len(samples)


def test_step_order_uses_every_view_before_repeating_one():
    order = step_order(4, 10, seed=3)
    assert len(order) == 10 and sorted(order[:4]) == [0, 1, 2, 3] and sorted(order[4:8]) == [0, 1, 2, 3]
    assert order == step_order(4, 10, seed=3) and order != step_order(4, 10, seed=4)


def test_adaptation_lowers_the_photometric_loss_and_keeps_batchnorm_statistics(scene_and_model):
    samples, base = scene_and_model
    options = AdaptOptions(steps=5, lr=1e-4)
    model = copy.deepcopy(base)
    buffers = {k: v.clone() for k, v in model.named_buffers()}
    before = _mean_loss(model, samples, options)
    result = adapt_to_views(model, samples, options, torch.device("cpu"), progress=False)
    assert len(result.losses) == 5 and result.skipped == 0
    assert _mean_loss(model, samples, options) < before
    assert all(torch.equal(v, buffers[k]) for k, v in model.named_buffers())
    assert not any(p.requires_grad for p in model.parameters())
    changed = [k for k, v in model.state_dict().items() if not torch.equal(v, base.state_dict()[k])]
    assert changed  # the weights moved ...
    again = copy.deepcopy(base)
    adapt_to_views(again, samples, options, torch.device("cpu"), progress=False)
    assert all(torch.equal(v, again.state_dict()[k]) for k, v in model.state_dict().items())  # ... alike


def test_off_changes_nothing_and_a_prepared_network_is_refused(scene_and_model):
    samples, base = scene_and_model
    model = copy.deepcopy(base)
    assert adapt_to_views(model, samples, AdaptOptions.off(), torch.device("cpu")).losses == []
    assert all(torch.equal(v, base.state_dict()[k]) for k, v in model.state_dict().items())
    with pytest.raises(ValueError, match="adapt the plain network, before"):
        adapt_to_views(prepare_for_inference(base), samples, AdaptOptions(steps=1), torch.device("cpu"))
    with pytest.raises(DMVSNetError, match="no views"):
        adapt_to_views(model, [], AdaptOptions(steps=1), torch.device("cpu"))
    with pytest.raises(DMVSNetError, match="2 stage weights for a network of 3 stages"):
        adapt_to_views(model, samples, AdaptOptions(steps=1, stage_weights=(1.0, 1.0)), torch.device("cpu"))


def test_crops_early_stop_and_the_other_views_depths(scene_and_model, monkeypatch):
    import dmvsnet.adaptation.loop as loop

    samples, base = scene_and_model
    seen, real = [], loop.step_loss

    def spy(model, sample, options, device, memory=None):
        seen.append(tuple(sample.images.shape[-2:]))
        return real(model, sample, options, device, memory)

    monkeypatch.setattr(loop, "step_loss", spy)
    cropped = AdaptOptions(steps=2, crop_h=32, crop_w=32)
    result = adapt_to_views(copy.deepcopy(base), samples[:2], cropped, torch.device("cpu"), progress=False)
    assert seen == [(32, 32)] * 2 and len(result.step_seconds) == 2 and not result.stopped_early
    seen.clear()
    adapt_to_views(copy.deepcopy(base), samples[:2], cropped.with_(crop_h=96, crop_w=96), torch.device("cpu"),
                   progress=False)
    assert seen == [(32, 64)] * 2  # (views smaller than the crop, 64x32 here, are taken whole)
    # min_delta 1: any loss counts as a plateau once two windows of `patience` steps are seen
    flat = AdaptOptions(steps=6, patience=1, min_delta=1.0)
    stopped = adapt_to_views(copy.deepcopy(base), samples[:2], flat, torch.device("cpu"), progress=False)
    assert stopped.stopped_early and len(stopped.losses) == 2
    # the second step's reference has the first's among its sources: only then is there a term to add
    plain = adapt_to_views(copy.deepcopy(base), samples[:2], AdaptOptions(steps=2), torch.device("cpu"),
                           progress=False)
    joint = adapt_to_views(copy.deepcopy(base), samples[:2], AdaptOptions(steps=2, consistency_weight=10.0),
                           torch.device("cpu"), progress=False)
    assert joint.losses[0] == plain.losses[0] and joint.losses[1] > plain.losses[1]


def test_the_interval_term_adds_to_the_loss_of_the_last_stage(scene_and_model):
    from dmvsnet.adaptation.loop import interval_term

    samples, model = scene_and_model
    with torch.no_grad():
        plain = float(sample_loss(model, samples[0], AdaptOptions(steps=1), torch.device("cpu")))
        joint = float(sample_loss(model, samples[0], AdaptOptions(steps=1, bracket_weight=0.01),
                                  torch.device("cpu")))
        images, intrinsics, extrinsics, planes = (torch.from_numpy(a)[None] for a in (
            samples[0].images, samples[0].intrinsics, samples[0].extrinsics, samples[0].planes))
        last = model(images, intrinsics, extrinsics, planes).stages[-1]
        matrices = model.source_from_reference(intrinsics, extrinsics, 1)
        term = float(interval_term(last, images, matrices, 0.85))
    assert term > 0 and joint == pytest.approx(plain + 0.01 * term, rel=1e-5)


def test_the_centre_of_the_interval_is_what_the_photometric_loss_reads_when_asked(scene_and_model):
    from dmvsnet.adaptation.loop import photometric_depths
    from dmvsnet.model.dual_depth import branch_interval, interval_centre

    samples, base = scene_and_model
    dual = torch.tensor([1.0, 3.0, 10.0, 14.0]).view(1, 4, 1, 1).expand(1, 4, 2, 1).contiguous()
    lo, hi = branch_interval(dual)
    assert torch.equal(interval_centre(dual), (lo + hi) / 2)  # row 0 reads branch 1, row 1 branch 2
    assert interval_centre(dual).flatten().tolist() == [2.0, 12.0]
    assert interval_centre(dual[:, :2]).flatten().tolist() == [2.0, 2.0]
    model = copy.deepcopy(base)
    s0 = samples[0]
    arrays = (s0.images, s0.intrinsics, s0.extrinsics, s0.planes)
    images, k, e, planes = (torch.from_numpy(a).unsqueeze(0) for a in arrays)
    with torch.no_grad():
        stages = model(images, k, e, planes).stages
    assert all(torch.equal(a, s.depth) for a, s in zip(photometric_depths(stages, "output"), stages))
    centres = photometric_depths(stages, "centre")
    last = stages[-1]
    assert torch.equal(centres[-1], interval_centre(last.dual_refined))
    assert not torch.equal(centres[-1], last.depth)
    # read at the centre, the loss moves each branch's two depths alike: its width gets no gradient
    dual = last.dual_refined.clone().requires_grad_(True)
    (interval_centre(dual) ** 2).sum().backward()
    first, second = dual.grad[:, 0:2], dual.grad[:, 2:4]  # (each branch's two depths)
    assert torch.equal(first[:, 0], first[:, 1]) and torch.equal(second[:, 0], second[:, 1])
    assert first.abs().sum() > 0 and second.abs().sum() > 0
    with pytest.raises(DMVSNetError, match="photometric_depth"):
        AdaptOptions(photometric_depth="median")
