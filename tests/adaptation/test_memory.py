"""The adaptation's memory: regularisers recomputed in the backward pass give the same gradients from
a fraction of the stored activations, and freed heap pages go back to the system."""
import copy

import pytest
import torch

from dmvsnet.adaptation import AdaptOptions
from dmvsnet.adaptation.loop import sample_loss
from dmvsnet.adaptation.memory import recomputed_regularisers, release_freed_memory, resident_mb


def _gradients_and_saved_bytes(model, sample, recompute):
    model = copy.deepcopy(model)
    for p in model.parameters():
        p.requires_grad_(True)
    saved = []

    def pack(t):
        saved.append(t.untyped_storage().nbytes())
        return t

    with recomputed_regularisers(model, recompute):
        with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
            loss = sample_loss(model, sample, AdaptOptions(steps=1), torch.device("cpu"))
        loss.backward()
    return {k: p.grad.clone() for k, p in model.named_parameters()}, sum(saved), model


def test_recomputed_regularisers_give_the_same_gradients_from_far_fewer_stored_bytes(scene_and_model):
    samples, model = scene_and_model
    sample = samples[0]
    plain, plain_bytes, _ = _gradients_and_saved_bytes(model, sample, recompute=False)
    recomputed, recomputed_bytes, after = _gradients_and_saved_bytes(model, sample, recompute=True)
    assert recomputed_bytes < 0.4 * plain_bytes
    assert plain.keys() == recomputed.keys()
    for k in plain:
        torch.testing.assert_close(recomputed[k], plain[k], rtol=1e-4, atol=1e-7, msg=k)
    # the modules are left with their class's forward (nothing of the patch stays behind)
    assert not any("forward" in vars(m) for m in after.modules())


def test_freed_heap_pages_are_returned():
    release_freed_memory()  # (what earlier tests freed would be reused by the blocks below)
    before = resident_mb()
    blocks = [torch.empty(16 * 1024, dtype=torch.uint8).fill_(1) for _ in range(8000)]  # 128 MB
    keep = torch.empty(16 * 1024, dtype=torch.uint8).fill_(1)  # (above them: the heap cannot just shrink)
    del blocks
    held = resident_mb()
    if held - before < 64:
        pytest.skip("this allocator returned the pages itself")
    release_freed_memory()
    assert resident_mb() < held - 64
    del keep
