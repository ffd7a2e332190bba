"""Parameter subsets: each names what it says, and an adaptation changes those parameters only."""
import copy

import pytest
import torch
import torch.nn as nn

from dmvsnet.adaptation import AdaptOptions, adapt_to_views
from dmvsnet.adaptation.subsets import adapted_parameters, trained_stages
from dmvsnet.errors import DMVSNetError


def _names(model, params):
    ids = {id(p) for p in params}
    return {k for k, p in model.named_parameters() if id(p) in ids}


def test_each_subset_names_its_parameters(scene_and_model):
    _, model = scene_and_model
    everything = set(dict(model.named_parameters()))
    assert _names(model, adapted_parameters(model, "all")) == everything
    bn = _names(model, adapted_parameters(model, "batchnorm"))
    kinds = (nn.BatchNorm2d, nn.BatchNorm3d)
    norms = {f"{m}.{p}" for m, mod in model.named_modules() if isinstance(mod, kinds)
             for p in ("weight", "bias")}
    assert bn == norms and bn < everything
    last = _names(model, adapted_parameters(model, "last-stage"))
    prefixes = ("cost_regularization.2.", "cost_regularization_refine.2.")
    assert last and all(k.startswith(prefixes) for k in last)
    assert {k for k in everything if k.startswith("cost_regularization_refine.2.")} <= last
    with pytest.raises(DMVSNetError, match="unknown parameter subset"):
        adapted_parameters(model, "some")
    assert trained_stages("last-stage", 3) == [False, False, True] and trained_stages("all", 3) == [True] * 3


@pytest.mark.parametrize("subset", ["batchnorm", "last-stage"])
def test_an_adaptation_moves_only_its_subset(scene_and_model, subset):
    samples, base = scene_and_model
    model = copy.deepcopy(base)
    adapt_to_views(model, samples[:2], AdaptOptions(steps=2, lr=1e-3, params=subset), torch.device("cpu"),
                   progress=False)
    chosen = _names(base, adapted_parameters(base, subset))
    after, before = dict(model.named_parameters()), dict(base.named_parameters())
    moved = {k for k in after if not torch.equal(after[k], before[k])}
    assert moved and moved <= chosen
    assert not any(p.requires_grad for p in model.parameters())


def test_a_subset_the_stage_weights_leave_out_is_refused(scene_and_model):
    samples, base = scene_and_model
    options = AdaptOptions(steps=1, params="last-stage", stage_weights=(1.0, 1.0, 0.0))
    with pytest.raises(DMVSNetError, match="give no weight to the stages"):
        adapt_to_views(copy.deepcopy(base), samples[:1], options, torch.device("cpu"), progress=False)
