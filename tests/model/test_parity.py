"""The network reproduces the reference outputs of the released code on the parity fixture."""
import numpy as np
import pytest
import torch

from dmvsnet.data.mvs_folder import MVSFolderScene
from dmvsnet.io import read_cam, read_pfm
from dmvsnet.model import DMVSNet, count_parameters, load_network
from dmvsnet.model.inference_rewrite import prepare_for_inference


@pytest.fixture(scope="module")
def nets(parity_dir):
    plain, _ = load_network(parity_dir / "checkpoint.ckpt")
    plain.eval()
    fast, _ = load_network(parity_dir / "checkpoint.ckpt")
    keys = list(fast.state_dict())
    fast_net = prepare_for_inference(fast)
    assert list(fast.state_dict()) == keys and not fast.fast_inference  # the trained module untouched
    return plain, fast_net


def test_parameter_count_matches_paper():
    assert count_parameters(DMVSNet()) == 2_673_048


@pytest.mark.parametrize("which", ["plain", "fast"])
def test_depth_and_confidence_match_release(parity_dir, nets, which):
    net = nets[0] if which == "plain" else nets[1]
    scene = MVSFolderScene(parity_dir / "data/scan1", num_views=4, max_h=128, max_w=160)
    assert len(scene.pairs) == 4
    for pair in scene.pairs:
        s = scene.load(pair)
        t = lambda a: torch.from_numpy(a)[None]  # noqa: E731
        with torch.no_grad():
            out = net(t(s.images), t(s.intrinsics), t(s.extrinsics), t(s.planes))
        exp_d = read_pfm(parity_dir / f"expected/scan1/depth_est/{pair.ref:08d}.pfm")
        exp_c = read_pfm(parity_dir / f"expected/scan1/confidence/{pair.ref:08d}.pfm")
        depth, conf = out.depth[0].numpy(), out.confidence[0].numpy()
        rel = np.abs(depth - exp_d) / np.abs(exp_d)
        assert (rel > 1e-4).mean() < 1e-4, f"view {pair.ref}: {(rel > 1e-4).mean():.2e} of pixels differ"
        assert np.abs(conf - exp_c).max() < 1e-4
        # the stage-3 camera the release writes: intrinsics at the inference resolution
        exp_cam = read_cam(parity_dir / f"expected/scan1/cams/{pair.ref:08d}_cam.txt")
        np.testing.assert_allclose(s.intrinsics[0], exp_cam.intrinsic, rtol=1e-6)
        np.testing.assert_allclose(s.extrinsics[0], exp_cam.extrinsic, rtol=1e-6, atol=1e-6)


def test_fast_matches_plain_on_other_size_and_views(parity_dir, nets):
    """Different size (resized to 96x96) and view count than the fixture: both paths agree."""
    plain, fast = nets
    scene = MVSFolderScene(parity_dir / "data/scan1", num_views=3, max_h=100, max_w=120)
    assert scene.size == (96, 96)
    s = scene.load(scene.pairs[1])
    t = lambda a: torch.from_numpy(a)[None]  # noqa: E731
    with torch.no_grad():
        a = plain(t(s.images), t(s.intrinsics), t(s.extrinsics), t(s.planes))
        b = fast(t(s.images), t(s.intrinsics), t(s.extrinsics), t(s.planes))
    rel = ((a.depth - b.depth).abs() / a.depth).max().item()
    assert rel < 1e-4
    assert (a.confidence - b.confidence).abs().max().item() < 1e-4


def test_bf16_cnns_stay_close_to_fp32_and_leave_the_rest_in_fp32(parity_dir, nets):
    """The opt-in bfloat16 feature and 3-D CNNs: weights in bfloat16, outputs float32, depth near the
    exact path's (not equal: bfloat16 keeps 8 bits of mantissa)."""
    _, fast = nets
    plain, _ = load_network(parity_dir / "checkpoint.ckpt")
    bf16 = prepare_for_inference(plain, torch.bfloat16)
    regnets = list(bf16.cost_regularization) + list(bf16.cost_regularization_refine)
    assert all(p.dtype == torch.bfloat16 for n in regnets for p in n.parameters())
    assert all(p.dtype == torch.bfloat16 for p in bf16.feature.parameters())
    scene = MVSFolderScene(parity_dir / "data/scan1", num_views=4, max_h=128, max_w=160)
    s = scene.load(scene.pairs[0])
    t = lambda a: torch.from_numpy(a)[None]  # noqa: E731
    with torch.no_grad():
        a = fast(t(s.images), t(s.intrinsics), t(s.extrinsics), t(s.planes))
        b = bf16(t(s.images), t(s.intrinsics), t(s.extrinsics), t(s.planes))
    assert b.depth.dtype == b.confidence.dtype == torch.float32
    rel = ((a.depth - b.depth).abs() / a.depth)
    assert torch.isfinite(b.depth).all()
    assert rel.median().item() < 5e-3 and (rel > 5e-2).float().mean().item() < 0.02
    assert rel.max().item() > 0  # it really ran in reduced precision
