"""Ablation variants: construction, forward/backward, parameter counts, detection from weights."""
import pytest
import torch
from support.tiny_model import TINY, tiny_inputs

from dmvsnet.errors import FormatError
from dmvsnet.losses import LossOptions, dmvsnet_loss
from dmvsnet.model import DMVSNet, ModelOptions, count_parameters, save_checkpoint
from dmvsnet.model.checkpoint import infer_options, load_network
from dmvsnet.model.options import VARIANTS
from dmvsnet.model.variants import select_depth

PAPER_MILLIONS = {"single-depth": 0.94, "no-cascade": 1.80, "full": 2.67}  # Table in the supplement


@pytest.mark.parametrize("variant", VARIANTS)
def test_variant_trains_every_parameter(variant):
    model = DMVSNet(TINY.with_(variant=variant)).train()
    out = model(*tiny_inputs())
    gts = [torch.full(s.depth.shape, 600.0) for s in out.stages]
    loss = dmvsnet_loss(out.stages, gts, [torch.ones_like(g) for g in gts],
                        options=LossOptions(geometry=model.options.spec.geometry_loss))
    loss.total.backward()
    assert torch.isfinite(loss.total)
    unused = [n for n, p in model.named_parameters() if p.grad is None or not torch.any(p.grad != 0)]
    assert not unused  # DDP needs every parameter in the graph
    spec = model.options.spec
    assert out.stages[-1].dual.shape[1] == (4 if spec.dual_branch else 2 if spec.dual_depth else 1)
    assert (out.stages[-1].dual_refined is not None) == spec.cascade
    assert (loss.int.item() > 0) == spec.geometry_loss


def test_parameter_counts_against_the_paper():
    counts = {v: count_parameters(DMVSNet(ModelOptions(variant=v))) for v in VARIANTS}
    assert counts["full"] == 2_673_048 and counts["no-geometry-loss"] == counts["full"]
    for variant, millions in PAPER_MILLIONS.items():
        assert abs(counts[variant] / 1e6 - millions) < 0.02, (variant, counts[variant])
    assert counts["single-depth"] < counts["single-branch"] < counts["no-cascade"] < counts["full"]


def test_full_model_still_loads_the_released_layout(parity_dir):
    model, _ = load_network(parity_dir / "checkpoint.ckpt")  # strict: same keys and shapes as the release
    assert model.options == ModelOptions.dtu() and infer_options(model.state_dict()).variant == "full"


@pytest.mark.parametrize("variant", VARIANTS)
def test_infer_options_and_load_network_recover_the_variant(tmp_path, variant):
    model = DMVSNet(ModelOptions(variant=variant, base_channels=8))
    hint = variant if variant == "no-geometry-loss" else None
    assert infer_options(model.state_dict(), variant=hint).variant == variant
    path = tmp_path / "v.ckpt"
    save_checkpoint(path, model, 0, extra={"variant": variant})
    loaded, _ = load_network(path, TINY)
    assert loaded.variant == variant and loaded.options.ndepths == TINY.ndepths
    model.eval()
    loaded.eval()
    model.options = loaded.options  # same sampling settings: same output
    with torch.no_grad():
        assert torch.equal(model(*tiny_inputs()).depth, loaded(*tiny_inputs()).depth)


def test_contradicting_variant_name_is_rejected():
    sd = DMVSNet(ModelOptions(variant="single-depth")).state_dict()
    with pytest.raises(FormatError, match="'single-depth' network"):
        infer_options(sd, variant="full")


def test_selection_strategies():
    dual = torch.stack([torch.full((1, 2, 2), 1.0), torch.full((1, 2, 2), 3.0)], 1)
    assert select_depth(dual, "checkerboard")[0].tolist() == [[1.0, 3.0], [3.0, 1.0]]
    assert select_depth(dual, "min")[0].tolist() == [[1.0, 1.0], [1.0, 1.0]]
    four = torch.cat([dual, dual + 10], 1)
    assert select_depth(four, "checkerboard")[0].tolist() == [[1.0, 3.0], [13.0, 11.0]]
    model = DMVSNet(TINY.with_(selection="min")).eval()
    with torch.no_grad():
        out = model(*tiny_inputs())
    refined = out.stages[-1].dual_refined
    assert torch.equal(out.depth[:, 0::2], refined[:, 0:2].min(1)[0][:, 0::2])


@pytest.mark.parametrize("variant", VARIANTS)
def test_fast_inference_path_handles_every_variant(variant):
    from dmvsnet.model.inference_rewrite import prepare_for_inference

    model = DMVSNet(TINY.with_(variant=variant)).eval()
    with torch.no_grad():
        plain = model(*tiny_inputs()).depth
        fast = prepare_for_inference(model)(*tiny_inputs()).depth
    assert torch.allclose(plain, fast, rtol=1e-5)


@pytest.mark.parametrize("groups", [4, 8])
def test_fast_path_with_other_group_counts_matches_plain(groups):
    """The merged first layer reads max(2, G) channels per group: checkpoints of 4 or 8 correlation
    groups run on the fast path as well, with the plain network's results."""
    from dmvsnet.model.inference_rewrite import FastDualRegNet, prepare_for_inference

    torch.manual_seed(groups)
    plain = DMVSNet(TINY.with_(groups=groups)).eval()
    fast = prepare_for_inference(plain)
    assert all(isinstance(n, FastDualRegNet) for n in fast.cost_regularization)
    assert all(n.tile * n.groups == 2 * groups for n in fast.cost_regularization)
    with torch.no_grad():
        a, b = plain(*tiny_inputs()), fast(*tiny_inputs())
    assert ((a.depth - b.depth).abs() / a.depth).max().item() < 1e-4
